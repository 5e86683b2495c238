"""rosbag2 ``metadata.yaml`` (version 9, as Jazzy writes it; split bags list every file) and the
offered QoS YAML.

The QoS classes come from the topic contract's table :data:`hawt_common.topics.QOS_CLASSES`
(plain data, no rclpy); here they are spelled as rosbag2 records them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from hawt_common.topics import QOS_CLASSES

from hawt_bag.errors import BagError

__all__ = [
    "METADATA_FILE",
    "bag_info",
    "bag_info_files",
    "dump_yaml",
    "load_metadata",
    "load_yaml",
    "offered_qos_profiles",
    "offered_qos_yaml",
    "parse_qos",
    "topics_of_files",
    "write_metadata",
]

METADATA_FILE = "metadata.yaml"
ROS_DISTRO = "jazzy"

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: ~10x faster on metadata.yaml
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it


def load_yaml(text: str) -> Any:
    """YAML text parsed with the (C) safe loader."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a safe loader


def dump_yaml(data: Any) -> str:
    """Block-style YAML in insertion order, as rosbag2 writes it."""
    return yaml.dump(data, Dumper=_Dumper, default_flow_style=False, sort_keys=False)


def offered_qos_profiles(qos_class: str) -> list[dict[str, Any]]:
    """The rosbag2 (metadata v9) ``offered_qos_profiles`` list of a QoS class of the contract."""
    try:
        policies = QOS_CLASSES[qos_class]
    except KeyError:
        raise BagError(
            f"unknown QoS class {qos_class!r}: expected one of {', '.join(QOS_CLASSES)}"
        ) from None
    return [
        {
            "history": policies["history"],
            "depth": policies["depth"],
            "reliability": policies["reliability"],
            "durability": policies["durability"],
            "deadline": dict(_INFINITE),
            "lifespan": dict(_INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE),
            "avoid_ros_namespace_conventions": False,
        }
    ]


def offered_qos_yaml(qos_class: str) -> str:
    """``offered_qos_profiles`` as the YAML string stored in the MCAP channel metadata."""
    return dump_yaml(offered_qos_profiles(qos_class)).strip()


def parse_qos(value: Any) -> list[dict[str, Any]]:
    """Recorded ``offered_qos_profiles`` (a YAML string or the parsed list) as a list of dicts."""
    if not value:
        return []
    if isinstance(value, str):
        try:
            value = load_yaml(value)
        except yaml.YAMLError as exc:
            raise BagError(
                f"offered_qos_profiles: expected YAML, found unparsable text ({exc})"
            ) from None
    if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
        raise BagError(
            f"offered_qos_profiles: expected a list of QoS mappings, found {type(value).__name__}"
        )
    return value


def bag_info(
    file_name: str,
    start_ns: int | None,
    end_ns: int | None,
    topics: list[tuple[str, str, str, list[dict[str, Any]], int]],
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of a one-file MCAP bag; ``topics``: (name, type,
    RIHS01 hash, offered QoS, message count) in channel order."""
    from hawt_bag.recover import FileInfo

    counts = {t[0]: t[4] for t in topics}
    return bag_info_files([FileInfo(file_name, start_ns, end_ns, counts)], topics)


def _span(start_ns: int | None, end_ns: int | None) -> tuple[int, int]:
    """(starting time, duration) [ns] as metadata.yaml writes them (0, 0 when empty)."""
    if start_ns is None or end_ns is None:
        return start_ns or 0, 0
    return start_ns, end_ns - start_ns


def bag_info_files(
    files: list[Any], topics: list[tuple[str, str, str, list[dict[str, Any]], int]]
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of a bag of one or more (split) MCAP files, as
    ``ros2 bag record --max-bag-size`` writes it: ``files`` (:class:`~hawt_bag.recover.FileInfo`
    in order), ``topics``: (name, type, RIHS01 hash, offered QoS, count over all files)."""
    starts = [f.start for f in files if f.start is not None]
    ends = [f.end for f in files if f.end is not None]
    start, duration = _span(min(starts) if starts else None, max(ends) if ends else None)
    entries = []
    for f in files:
        f_start, f_duration = _span(f.start, f.end)
        entries.append(
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f_start},
                "duration": {"nanoseconds": f_duration},
                "message_count": f.message_count,
            }
        )
    return {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(t[4] for t in topics),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": name,
                    "type": msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos,
                    "type_description_hash": rihs,
                },
                "message_count": count,
            }
            for name, msgtype, rihs, qos, count in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": entries,
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }


def topics_of_files(
    paths: list[Path], infos: list[Any]
) -> list[tuple[str, str, str, list[dict[str, Any]], int]]:
    """The topics of MCAP files ``paths`` (their :class:`~hawt_bag.recover.FileInfo`
    ``infos``) in first-seen channel order: (name, type, RIHS01 hash, offered QoS, count)."""
    import warnings

    from hawt_bag.definitions import message_definition
    from hawt_bag.errors import BagWarning
    from hawt_bag.reader import BagReader

    out: dict[str, list[Any]] = {}
    for path, info in zip(paths, infos, strict=True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BagWarning)
            with BagReader(path) as reader:
                for name, msgtype in reader.topics().items():
                    if name not in out:
                        try:
                            rihs = message_definition(msgtype)[1]
                        except BagError:
                            rihs = ""
                        out[name] = [name, msgtype, rihs, reader.qos(name), 0]
        for name, n in info.counts.items():
            out[name][4] += n
    return [tuple(v) for v in out.values()]


def write_metadata(bag_dir: Path, info: dict[str, Any]) -> None:
    """Write ``metadata.yaml`` atomically (a temporary file, then a rename)."""
    tmp = bag_dir / (METADATA_FILE + ".tmp")
    tmp.write_text(dump_yaml({"rosbag2_bagfile_information": info}))
    tmp.replace(bag_dir / METADATA_FILE)


def load_metadata(bag_dir: Path, warn: Callable[[str], None]) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` of ``bag_dir/metadata.yaml``; None (after ``warn``)
    if it does not parse; :class:`BagError` for a storage or compression the reader lacks."""
    try:
        doc = load_yaml((bag_dir / METADATA_FILE).read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        warn(f"metadata.yaml is not valid YAML ({exc.__class__.__name__}); ignoring it")
        return None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        warn("metadata.yaml: expected a 'rosbag2_bagfile_information' mapping, found none; "
             "ignoring it")  # fmt: skip
        return None
    if info.get("storage_identifier") not in ("mcap", None):
        raise BagError(
            f"bag {bag_dir}: expected storage_identifier 'mcap', "
            f"found {info.get('storage_identifier')!r}"
        )
    if info.get("compression_mode") not in ("", None):
        raise BagError(
            f"bag {bag_dir}: expected no file/message compression, "
            f"found compression_mode {info.get('compression_mode')!r}"
        )
    return info


def metadata_problem(info: dict[str, Any]) -> str | None:
    """What is wrong with the metadata.yaml fields the reader uses (file names, topic names and
    counts), or None."""
    files = info.get("relative_file_paths")
    if files is not None and not (
        isinstance(files, list)
        and all(isinstance(f, str) and "\0" not in f and f and Path(f).name == f for f in files)
    ):
        return f"expected relative_file_paths as a list of file names, found {files!r:.80}"
    topics = info.get("topics_with_message_count")
    if topics is not None and not isinstance(topics, list):
        return f"expected topics_with_message_count as a list, found {topics!r:.80}"
    for t in topics or []:
        meta = t.get("topic_metadata") if isinstance(t, dict) else None
        count = t.get("message_count") if isinstance(t, dict) else None
        if not (
            isinstance(meta, dict)
            and isinstance(meta.get("name"), str)
            and isinstance(count, int)
            and not isinstance(count, bool)
        ):
            return (
                "expected topics_with_message_count entries with topic_metadata.name and "
                f"message_count, found {t!r:.80}"
            )
    return None


def qos_of(value: Any, where: str) -> list[dict[str, Any]]:
    """:func:`parse_qos` with every failure a :class:`BagError` naming ``where``."""
    try:
        return parse_qos(value)
    except BagError as exc:
        raise BagError(f"{where}: {exc}") from None
    except (ValueError, TypeError, RecursionError) as exc:  # e.g. a bad date in the YAML
        raise BagError(
            f"{where}: offered_qos_profiles: expected YAML QoS profiles, found text that does "
            f"not load ({exc.__class__.__name__}: {exc})"
        ) from None
