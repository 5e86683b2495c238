"""Reading scenario files: UTF-8 YAML with YAML 1.2 floats and no duplicate keys.

:func:`read_scenario_file` returns the raw mapping of a file (validated afterwards by
:func:`hawt_common.config.validate`); everything that can go wrong while reading it is a
:class:`ConfigError` whose message names the file and says what was expected and found.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from hawt_common.errors import HawtError


class ConfigError(HawtError, ValueError):
    """A scenario file or override does not match the schema."""


MAX_FILE_BYTES = 1 << 20  # a scenario file is a few kB; refuse anything above 1 MiB


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``2e-4`` (PyYAML 1.1 reads a string)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$"
        r"|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$"
    ),
    list("-+0123456789."),
)


def _construct_mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> Any:
    """A mapping that refuses duplicate keys (PyYAML silently keeps the last one)."""
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            first = seen.setdefault(key, key_node)
        except TypeError:
            continue  # unhashable: PyYAML's own error follows
        if first is not key_node:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                f"found duplicate key {key!r} (first at line {first.start_mark.line + 1})",
                key_node.start_mark,
            )
    return yaml.SafeLoader.construct_mapping(loader, node, deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def yaml_load(text: str) -> Any:
    """Parse YAML text with the scenario loader."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def _read_text(p: Path) -> str:
    """The UTF-8 text of the file ``p`` (at most MAX_FILE_BYTES), or ConfigError."""
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"scenario {str(p)!r}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(
            f"scenario {str(p)!r}: expected a YAML file of at most {MAX_FILE_BYTES} bytes, "
            "found a larger file"
        )
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"scenario {str(p)!r}: expected UTF-8 text, found byte {raw[exc.start]:#04x} at "
            f"offset {exc.start} (binary data or another encoding)"
        ) from None


def read_scenario_file(path: str | Path) -> dict[str, Any]:
    """The raw (not yet validated) mapping of a scenario file, or ConfigError."""
    p = Path(path)
    text = _read_text(p)
    try:
        data = yaml_load(text) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"scenario {str(p)!r}: not valid YAML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"scenario {str(p)!r}: not valid YAML: nested too deeply") from None
    if not isinstance(data, dict):
        raise ConfigError(
            f"scenario {str(p)!r}: expected a mapping at top level, "
            f"found {data!r} ({type(data).__name__})"
        )
    return data
