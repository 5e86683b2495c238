"""rosbag2 (Jazzy, metadata version 9) compatible MCAP bags: a fast writer and reader.

A bag is a directory holding ``metadata.yaml`` and ``<dirname>_0.mcap``. The MCAP file uses
profile ``ros2``, CDR message encoding, ``ros2msg`` schemas (the full message definitions),
channel metadata ``offered_qos_profiles`` (the YAML Jazzy's rosbag2 writes) and
``topic_type_hash``, chunk compression only (zstd or lz4), message indexes, a summary section
(schemas, channels, statistics, chunk indexes, the ``rosbag2``/``serialized_metadata``
metadata record) and summary offsets, i.e. what ``ros2 bag record -s mcap`` writes.

Writer and reader are written against the MCAP record format directly (with :mod:`struct`):
the ``mcap`` package writes ~110 k and reads ~60 k messages/s, the replay needs several hundred
thousand. Every complete chunk is flushed to the OS when written, so a recorder killed with
SIGKILL leaves a file whose complete chunks :class:`BagReader` reads (with a warning) even
without the summary section and without ``metadata.yaml``.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
import zlib
from collections.abc import Iterable, Iterator, Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

__all__ = [
    "BagError",
    "BagReader",
    "BagWarning",
    "BagWriter",
    "offered_qos_profiles",
    "offered_qos_yaml",
    "qos_profile_from_offered",
]

MAGIC = b"\x89MCAP0\r\n"
METADATA_FILE = "metadata.yaml"
ROS_DISTRO = "jazzy"
LIBRARY = "hawt_bag.bag (rosbag2_storage_mcap compatible)"
DEFAULT_CHUNK_SIZE = 768 * 1024  # rosbag2_storage_mcap's default

# MCAP opcodes
(
    OP_HEADER,
    OP_FOOTER,
    OP_SCHEMA,
    OP_CHANNEL,
    OP_MESSAGE,
    OP_CHUNK,
    OP_MESSAGE_INDEX,
    OP_CHUNK_INDEX,
) = 1, 2, 3, 4, 5, 6, 7, 8
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = (
    0x0B,
    0x0C,
    0x0D,
    0x0E,
    0x0F,
)

_rec = struct.Struct("<BQ")
_msg = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log_time, publish_time
_u16 = struct.Struct("<H")
_u32 = struct.Struct("<I")
_u64 = struct.Struct("<Q")
_qq = struct.Struct("<QQ")
_chunk_head = struct.Struct("<QQQI")
_hiqq = struct.Struct("<HIQQ")


_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: ~10x faster on metadata.yaml
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _load(text: str):
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a safe loader


def _dump(data, **kwargs) -> str:
    return yaml.dump(data, Dumper=_Dumper, **kwargs)


class BagError(Exception):
    """A bag that cannot be written or read; the message says what was expected and found."""


class BagWarning(UserWarning):
    """A bag that is readable but incomplete (writer killed, summary or metadata.yaml missing)."""


# --- QoS -------------------------------------------------------------------------------------

_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it

_QOS_CLASSES = {
    # class: (history, depth, reliability, durability)
    "stream": ("keep_all", 0, "reliable", "volatile"),
    "clock": ("keep_all", 0, "reliable", "volatile"),
    "state": ("keep_last", 1, "reliable", "transient_local"),
    "diagnostics": ("keep_last", 100, "reliable", "volatile"),
}


def offered_qos_profiles(qos_class: str) -> list[dict]:
    """The rosbag2 (metadata v9) ``offered_qos_profiles`` list for a QoS class of the topic contract."""
    try:
        history, depth, reliability, durability = _QOS_CLASSES[qos_class]
    except KeyError:
        raise BagError(
            f"unknown QoS class {qos_class!r}: expected one of {', '.join(_QOS_CLASSES)}"
        ) from None
    return [
        {
            "history": history,
            "depth": depth,
            "reliability": reliability,
            "durability": durability,
            "deadline": dict(_INFINITE),
            "lifespan": dict(_INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE),
            "avoid_ros_namespace_conventions": False,
        }
    ]


def offered_qos_yaml(qos_class: str) -> str:
    """``offered_qos_profiles`` as the YAML string stored in the MCAP channel metadata."""
    return _dump(offered_qos_profiles(qos_class), default_flow_style=False, sort_keys=False).strip()


def _parse_qos(value) -> list[dict]:
    if not value:
        return []
    if isinstance(value, str):
        try:
            value = _load(value)
        except yaml.YAMLError as exc:
            raise BagError(
                f"offered_qos_profiles: expected YAML, found unparsable text ({exc})"
            ) from None
    if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
        raise BagError(
            f"offered_qos_profiles: expected a list of QoS mappings, found {type(value).__name__}"
        )
    return value


_HISTORY_INT = {1: "keep_last", 2: "keep_all"}
_RELIABILITY_INT = {1: "reliable", 2: "best_effort"}
_DURABILITY_INT = {1: "transient_local", 2: "volatile"}


def qos_profile_from_offered(profiles: list[dict]):
    """An rclpy ``QoSProfile`` for publishing a topic as it was offered when recorded."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if not profiles:
        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
    p = profiles[0]

    def name(value, table):
        return table.get(value, "") if isinstance(value, int) else str(value).lower()

    history = name(p.get("history"), _HISTORY_INT)
    reliability = name(p.get("reliability"), _RELIABILITY_INT)
    durability = name(p.get("durability"), _DURABILITY_INT)
    depth = int(p.get("depth") or 0)
    kwargs = {
        "reliability": ReliabilityPolicy.BEST_EFFORT
        if reliability == "best_effort"
        else ReliabilityPolicy.RELIABLE,
        "durability": DurabilityPolicy.TRANSIENT_LOCAL
        if durability == "transient_local"
        else DurabilityPolicy.VOLATILE,
    }
    if history == "keep_last":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(depth, 1), **kwargs)
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, **kwargs)


# --- message definitions ---------------------------------------------------------------------


@lru_cache(maxsize=1)
def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


# (definition, RIHS01 hash) of the types of the topic contract, as rosbags' Jazzy typestore generates them
# (test_bag.py checks them): importing the typestore costs ~0.2 s, more than replaying minutes of data
_KNOWN_DEFINITIONS: dict[str, tuple[str, str]] = {
    "std_msgs/msg/Float64": (
        "float64 data\n",
        "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
    ),
    "std_msgs/msg/Float64MultiArray": (
        "std_msgs/MultiArrayLayout layout\n"
        "float64[] data\n"
        "================================================================================\n"
        "MSG: std_msgs/MultiArrayLayout\n"
        "std_msgs/MultiArrayDimension[] dim\n"
        "uint32 data_offset\n"
        "================================================================================\n"
        "MSG: std_msgs/MultiArrayDimension\n"
        "string label\n"
        "uint32 size\n"
        "uint32 stride\n",
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
    ),
    "diagnostic_msgs/msg/DiagnosticArray": (
        "std_msgs/Header header\n"
        "diagnostic_msgs/DiagnosticStatus[] status\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\n"
        "builtin_interfaces/Time stamp\n"
        "string frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n"
        "================================================================================\n"
        "MSG: diagnostic_msgs/DiagnosticStatus\n"
        "byte OK=0\n"
        "byte WARN=1\n"
        "byte ERROR=2\n"
        "byte STALE=3\n"
        "byte level\n"
        "string name\n"
        "string message\n"
        "string hardware_id\n"
        "diagnostic_msgs/KeyValue[] values\n"
        "================================================================================\n"
        "MSG: diagnostic_msgs/KeyValue\n"
        "string key\n"
        "string value\n",
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    ),
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\n"
        "string[] name\n"
        "float64[] position\n"
        "float64[] velocity\n"
        "float64[] effort\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\n"
        "builtin_interfaces/Time stamp\n"
        "string frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n",
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    ),
    "sensor_msgs/msg/Imu": (
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion orientation\n"
        "float64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\n"
        "float64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\n"
        "float64[9] linear_acceleration_covariance\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\n"
        "builtin_interfaces/Time stamp\n"
        "string frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n"
        "================================================================================\n"
        "MSG: geometry_msgs/Quaternion\n"
        "float64 x\n"
        "float64 y\n"
        "float64 z\n"
        "float64 w\n"
        "================================================================================\n"
        "MSG: geometry_msgs/Vector3\n"
        "float64 x\n"
        "float64 y\n"
        "float64 z\n",
        "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b",
    ),
    "rosgraph_msgs/msg/Clock": (
        "builtin_interfaces/Time clock\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n",
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    ),
}


@lru_cache(maxsize=64)
def message_definition(msgtype: str) -> tuple[str, str]:
    """(ros2msg definition text, RIHS01 type hash) of a ROS 2 message type."""
    known = _KNOWN_DEFINITIONS.get(msgtype)
    if known is not None:
        return known
    store = _typestore()
    if msgtype not in store.types:
        raise BagError(
            f"unknown message type {msgtype!r}: expected a ROS 2 Jazzy type such as 'std_msgs/msg/Float64'"
        )
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)


# --- MCAP primitives -------------------------------------------------------------------------


def _str(s: str) -> bytes:
    b = s.encode()
    return _u32.pack(len(b)) + b


def _map_ss(d: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in d.items())
    return _u32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _rec.pack(op, len(body)) + body


class _Compressor:
    def __init__(self, compression: str | None) -> None:
        self.name = compression or ""
        if self.name == "zstd":
            import zstandard

            self.compress = zstandard.ZstdCompressor(level=1).compress
        elif self.name == "lz4":
            import lz4.frame

            self.compress = lz4.frame.compress
        elif self.name == "":
            self.compress = bytes
        else:
            raise BagError(
                f"unsupported compression {compression!r}: expected 'zstd', 'lz4' or None"
            )


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise BagError(f"unsupported chunk compression {compression!r}: expected '', 'zstd' or 'lz4'")


# --- writer ----------------------------------------------------------------------------------


class BagWriter:
    """Write a rosbag2 (Jazzy) MCAP bag directory.

    ``BagWriter(path_dir, compression="zstd")``; ``add_topic(name, msgtype, qos_class)``;
    ``write(name, log_time_ns, data)``. Used as a context manager it closes the bag (summary,
    index, metadata.yaml) on exit, also when the block raises.
    """

    def __init__(
        self,
        path_dir: str | os.PathLike,
        compression: str | None = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
    ) -> None:
        self.path = Path(path_dir)
        self._compressor = _Compressor(compression)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            found = "directory with files" if self.path.is_dir() else "file"
            raise BagError(
                f"bag directory {self.path}: expected a new or empty directory, found an existing {found}"
            )
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"cannot create bag directory {self.path}: {exc.strerror}") from None
        self.file_name = f"{self.path.name}_0.mcap"
        self._fh = open(self.path / self.file_name, "wb")  # noqa: SIM115 - closed in close()
        self._chunk_size = chunk_size
        self._closed = False
        self._topics: dict[
            str, tuple[int, str, str, list[dict]]
        ] = {}  # name -> (channel id, msgtype, hash, qos)
        self._schemas: dict[str, int] = {}
        self._schema_records: list[bytes] = []
        self._channel_records: list[bytes] = []
        self._counts: list[int] = [
            0
        ]  # per channel id (index 0 unused): message count == last sequence number
        self._start = None
        self._end = None
        self._chunk_indexes: list[bytes] = []
        self._new_chunk()
        self._out(MAGIC + _record(OP_HEADER, _str("ros2") + _str(LIBRARY)))
        self._fh.flush()

    # chunk state
    def _new_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._size = 0
        self._index: list[list[int]] = [
            [] for _ in self._counts
        ]  # per channel id: log time, offset, ...
        self._cstart = None
        self._cend = None

    def _out(self, b: bytes) -> None:
        self._fh.write(b)
        self._pos = self._fh.tell()

    def add_topic(self, name: str, msgtype: str, qos_class: str = "stream") -> None:
        self._check_open()
        if name in self._topics:
            if self._topics[name][1] != msgtype:
                raise BagError(
                    f"topic {name}: already added with type {self._topics[name][1]}, found a second type {msgtype}"
                )
            return
        qos = offered_qos_profiles(qos_class)
        text, rihs = message_definition(msgtype)
        self._flush_chunk()  # channel records are written between chunks, before their first message
        records = b""
        if msgtype not in self._schemas:
            sid = len(self._schemas) + 1
            self._schemas[msgtype] = sid
            rec = _record(
                OP_SCHEMA,
                _u16.pack(sid)
                + _str(msgtype)
                + _str("ros2msg")
                + _u32.pack(len(text.encode()))
                + text.encode(),
            )
            self._schema_records.append(rec)
            records += rec
        cid = len(self._topics) + 1
        meta = {
            "offered_qos_profiles": _dump(qos, default_flow_style=False, sort_keys=False).strip(),
            "topic_type_hash": rihs,
        }
        rec = _record(
            OP_CHANNEL,
            _u16.pack(cid)
            + _u16.pack(self._schemas[msgtype])
            + _str(name)
            + _str("cdr")
            + _map_ss(meta),
        )
        self._channel_records.append(rec)
        records += rec
        self._out(records)
        self._fh.flush()
        self._topics[name] = (cid, msgtype, rihs, qos)
        self._counts.append(0)
        self._index.append([])

    def _cid(self, name: str) -> int:
        try:
            return self._topics[name][0]
        except KeyError:
            self._check_open()
            raise BagError(
                f"write to topic {name}: expected one of the added topics ({', '.join(self._topics) or 'none'}), found an unknown topic"
            ) from None

    def write(self, name: str, log_time_ns: int, data: bytes) -> None:
        self._write_records(int(log_time_ns), ((self._cid(name), data),), name)

    def write_many(self, name: str, log_times_ns: Iterable[int], payloads: Iterable[bytes]) -> None:
        """``write(name, t, data)`` for each pair of ``log_times_ns`` and ``payloads``, in that order."""
        cid = self._cid(name)
        for t, data in zip(log_times_ns, payloads, strict=True):
            self._write_records(int(t), ((cid, data),), name)

    def group_writer(self, names: Iterable[str]):
        """A function ``write(log_time_ns, payloads)`` that writes ``payloads[k]`` to ``names[k]``
        for every k, in that order, all at the same log time: exactly what as many ``write`` calls
        do (same records, chunks and indexes), with the per-call overhead paid once."""
        names = tuple(names)
        cids = tuple(self._cid(n) for n in names)
        records = self._write_records

        def write(log_time_ns: int, payloads) -> None:
            if len(payloads) != len(cids):
                raise BagError(
                    f"group write to {', '.join(names)}: expected {len(cids)} payloads, found {len(payloads)}"
                )
            records(
                log_time_ns if type(log_time_ns) is int else int(log_time_ns),
                zip(cids, payloads),
                names[0] if names else "",
            )

        return write

    def write_rows(
        self,
        names: Sequence[str],
        log_times_ns: np.ndarray,
        payloads: Sequence[np.ndarray],
        inserts: Sequence[tuple[int, Sequence[tuple[str, bytes]]]] = (),
    ) -> None:
        """Fixed-size messages of several topics, a row per log time, built with numpy.

        For each row i in order: ``payloads[k][i]`` (row i of a 2-D uint8 array, one payload per
        row) to ``names[k]`` for every k, at log time ``log_times_ns[i]``; then, if ``inserts``
        has an entry ``(i, [(name, data), ...])`` (rows increasing), those records at the same log
        time. Exactly what a :meth:`group_writer` call per row and one per insert write: the same
        bytes, chunk boundaries, sequence numbers and indexes (tested), without a Python loop
        over the rows.
        """
        names = tuple(names)
        if len(payloads) != len(names):
            raise BagError(
                f"write rows to {', '.join(names)}: expected {len(names)} payload columns, found {len(payloads)}"
            )
        times = np.asarray(log_times_ns, dtype=np.int64).reshape(-1)
        n_rows = len(times)
        cids = [self._cid(n) for n in names]
        for name, col in zip(names, payloads):
            if col.ndim != 2 or col.dtype != np.uint8 or col.shape[0] != n_rows:
                raise BagError(
                    f"write rows to {name}: expected a ({n_rows}, size) uint8 array, found {col.dtype} {col.shape}"
                )
        if n_rows == 0:
            if inserts:
                raise BagError(
                    f"write rows: insert after row {inserts[0][0]}, but there are no rows"
                )
            return
        if int(times.min()) < 0:
            raise BagError(
                f"write to topic {names[0] if names else ''}: expected a log time >= 0 ns, found {int(times.min())}"
            )
        if self._closed:
            self._check_open()
        if not names:
            raise BagError("write rows: expected at least one topic, found none")
        row_cids = set(cids)
        checked = []
        last = -1
        for i, recs in inserts:
            if not last < i < n_rows:
                raise BagError(
                    f"write rows: expected insert rows increasing within [0, {n_rows}), found {i} after {last}"
                )
            last = i
            for name, _data in recs:
                if self._cid(name) in row_cids:
                    raise BagError(
                        f"write rows: insert to {name}, a topic of the rows; expected another topic"
                    )
            checked.append((i, [(self._cid(name), data) for name, data in recs]))
        # one structured row: K message records (opcode, length, channel, sequence, log and publish time, data)
        K = len(cids)
        fields = []
        for k, col in enumerate(payloads):
            fields += [
                (f"o{k}", "u1"),
                (f"l{k}", "<u8"),
                (f"c{k}", "<u2"),
                (f"s{k}", "<u4"),
                (f"t{k}", "<u8"),
                (f"p{k}", "<u8"),
                (f"d{k}", "u1", (col.shape[1],)),
            ]
        rows = np.empty(n_rows, np.dtype(fields))
        ar = np.arange(1, n_rows + 1, dtype=np.int64)
        counts = self._counts
        for k, (cid, col) in enumerate(zip(cids, payloads)):
            rows[f"o{k}"] = OP_MESSAGE
            rows[f"l{k}"] = 22 + col.shape[1]
            rows[f"c{k}"] = cid
            rows[f"s{k}"] = (counts[cid] + ar) & 0xFFFFFFFF
            rows[f"t{k}"] = times
            rows[f"p{k}"] = times
            rows[f"d{k}"] = col
            counts[cid] += n_rows
        blob = rows.tobytes()
        rec_sizes = np.array([31 + col.shape[1] for col in payloads], np.int64)
        row_size = int(rec_sizes.sum())
        starts = np.concatenate([[0], np.cumsum(rec_sizes)[:-1]])  # record offsets within a row
        # the inserted records, at their stream positions: after their row and what was inserted before
        ins_rows, ins_cids, ins_t, ins_bytes, ins_pos = [], [], [], [], []
        group_rows, group_end = (
            [],
            [],
        )  # per insert group: its row, the inserted bytes up to its end
        acc = 0
        for i, recs in checked:
            t = int(times[i])
            for cid, data in recs:
                seq = counts[cid] = counts[cid] + 1
                rec = _msg.pack(OP_MESSAGE, 22 + len(data), cid, seq & 0xFFFFFFFF, t, t) + data
                ins_rows.append(i)
                ins_cids.append(cid)
                ins_t.append(t)
                ins_bytes.append(rec)
                ins_pos.append((i + 1) * row_size + acc)
                acc += len(rec)
            group_rows.append(i)
            group_end.append(acc)
        ins_size = np.array([len(r) for r in ins_bytes], np.int64)
        # stream position of every row record: its row-major place plus the bytes inserted before its row
        before = np.concatenate([[0], np.array(group_end, np.int64)])[
            np.searchsorted(np.array(group_rows, np.int64), np.arange(n_rows), side="left")
        ]
        row_pos = (np.arange(n_rows, dtype=np.int64) * row_size + before)[:, None] + starts[None, :]
        rec_start = np.concatenate([row_pos.ravel(), np.array(ins_pos, np.int64)])
        rec_end = rec_start + np.concatenate(
            [np.broadcast_to(rec_sizes, (n_rows, K)).ravel(), ins_size]
        )
        rec_cid = np.concatenate(
            [
                np.broadcast_to(np.array(cids, np.int64), (n_rows, K)).ravel(),
                np.array(ins_cids, np.int64),
            ]
        )
        rec_t = np.concatenate([np.repeat(times, K), np.array(ins_t, np.int64)])
        order = np.argsort(rec_start, kind="stable")
        rec_start, rec_end, rec_cid, rec_t = (
            rec_start[order],
            rec_end[order],
            rec_cid[order],
            rec_t[order],
        )
        pieces, at = [], 0
        for i, b in zip(ins_rows, ins_bytes):
            cut = (i + 1) * row_size
            if cut > at:
                pieces.append(blob[at:cut])
                at = cut
            pieces.append(b)
        pieces.append(blob[at:])
        stream = b"".join(pieces)
        # chunks: flushed after the first record that brings the chunk to the size limit (as _write_records)
        n_rec, a, base = len(rec_start), 0, 0
        limit = self._chunk_size
        while a < n_rec:
            j = int(np.searchsorted(rec_end, base + max(limit - self._size, 1), side="left"))
            full = j < n_rec
            b = j + 1 if full else n_rec  # records [a, b) go to this chunk
            off = self._size - base
            for cid in np.unique(rec_cid[a:b]).tolist():
                sel = np.flatnonzero(rec_cid[a:b] == cid) + a
                idx = np.empty((len(sel), 2), np.int64)
                idx[:, 0] = rec_t[sel]
                idx[:, 1] = rec_start[sel] + off
                self._index[cid].extend(idx.ravel().tolist())
            lo, hi = int(rec_t[a:b].min()), int(rec_t[a:b].max())
            self._cstart = lo if self._cstart is None else min(self._cstart, lo)
            self._cend = hi if self._cend is None else max(self._cend, hi)
            end = int(rec_end[b - 1])
            self._parts.append(stream[base:end])
            self._size += end - base
            base, a = end, b
            if full:
                self._flush_chunk()

    def _write_records(self, t: int, records, name: str) -> None:
        """Append (channel id, data) records, all with log (and publish) time ``t``, to the chunk."""
        if t < 0:
            raise BagError(f"write to topic {name}: expected a log time >= 0 ns, found {t}")
        if self._closed:
            self._check_open()
        parts, index, counts = self._parts, self._index, self._counts
        append = parts.append
        pack = _msg.pack
        size, limit = self._size, self._chunk_size
        if self._cstart is None:
            self._cstart = self._cend = t
        elif t < self._cstart:
            self._cstart = t
        elif t > self._cend:
            self._cend = t
        for cid, data in records:
            seq = counts[cid] = counts[cid] + 1
            idx = index[cid]
            idx.append(t)
            idx.append(size)
            n = len(data)
            append(pack(OP_MESSAGE, 22 + n, cid, seq & 0xFFFFFFFF, t, t))
            append(data)
            size += 31 + n
            if size >= limit:
                self._size = size
                self._flush_chunk()
                parts, index, size = self._parts, self._index, 0
                append = parts.append
                self._cstart = self._cend = t  # the next record (if any) opens the new chunk at t
        self._size = size
        if not parts:
            self._cstart = self._cend = None

    def flush(self) -> None:
        """Write the current chunk (if any) and flush the file: everything so far survives a kill."""
        self._check_open()
        self._flush_chunk()

    def _flush_chunk(self) -> None:
        if not self._parts:
            return
        raw = b"".join(self._parts)
        comp = self._compressor.compress(raw)
        body = (
            _chunk_head.pack(self._cstart, self._cend, len(raw), zlib.crc32(raw))
            + _str(self._compressor.name)
            + _u64.pack(len(comp))
        )
        chunk_start = self._pos
        self._fh.write(_rec.pack(OP_CHUNK, len(body) + len(comp)))
        self._fh.write(body)
        self._fh.write(comp)
        chunk_len = 9 + len(body) + len(comp)
        pos = chunk_start + chunk_len
        index_offsets = []
        index_records = []
        for cid, flat in enumerate(self._index):
            if not flat:
                continue
            recs = struct.pack(f"<{len(flat)}Q", *flat)
            rec = _record(OP_MESSAGE_INDEX, _u16.pack(cid) + _u32.pack(len(recs)) + recs)
            index_offsets.append(_u16.pack(cid) + _u64.pack(pos))
            pos += len(rec)
            index_records.append(rec)
        idx_blob = b"".join(index_records)
        self._out(idx_blob)
        self._fh.flush()
        offsets = b"".join(index_offsets)
        if self._start is None or self._cstart < self._start:
            self._start = self._cstart
        if self._end is None or self._cend > self._end:
            self._end = self._cend
        self._chunk_indexes.append(
            _record(
                OP_CHUNK_INDEX,
                _qq.pack(self._cstart, self._cend)
                + _qq.pack(chunk_start, chunk_len)
                + _u32.pack(len(offsets))
                + offsets
                + _u64.pack(len(idx_blob))
                + _str(self._compressor.name)
                + _qq.pack(len(comp), len(raw)),
            )
        )
        self._new_chunk()

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path}: expected an open writer, found it closed")

    @property
    def counts(self) -> dict[str, int]:
        return {name: self._counts[cid] for name, (cid, *_rest) in self._topics.items()}

    def metadata(self) -> dict:
        start = self._start or 0
        duration = (self._end - self._start) if self._start is not None else 0
        total = sum(self._counts)
        return {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": name,
                        "type": msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": qos,
                        "type_description_hash": rihs,
                    },
                    "message_count": self._counts[cid],
                }
                for name, (cid, msgtype, rihs, qos) in self._topics.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [
                {
                    "path": self.file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": total,
                }
            ],
            "custom_data": None,
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._flush_chunk()
            info = self.metadata()
            info_yaml = _dump(info, default_flow_style=False, sort_keys=False)
            meta_offset = self._pos
            meta_rec = _record(
                OP_METADATA, _str("rosbag2") + _map_ss({"serialized_metadata": info_yaml})
            )
            self._out(meta_rec)
            self._out(_record(OP_DATA_END, _u32.pack(0)))
            summary_start = self._pos
            groups: list[tuple[int, bytes]] = []
            groups.append((OP_SCHEMA, b"".join(self._schema_records)))
            groups.append((OP_CHANNEL, b"".join(self._channel_records)))
            counts = b"".join(
                _u16.pack(cid) + _u64.pack(n) for cid, n in enumerate(self._counts) if cid
            )
            stats = (
                _u64.pack(sum(self._counts))
                + _u16.pack(len(self._schemas))
                + _u32.pack(len(self._topics))
                + _u32.pack(0)
                + _u32.pack(1)
                + _u32.pack(len(self._chunk_indexes))
                + _qq.pack(self._start or 0, self._end or 0)
                + _u32.pack(len(counts))
                + counts
            )
            groups.append((OP_STATISTICS, _record(OP_STATISTICS, stats)))
            groups.append((OP_CHUNK_INDEX, b"".join(self._chunk_indexes)))
            groups.append(
                (
                    OP_METADATA_INDEX,
                    _record(
                        OP_METADATA_INDEX, _qq.pack(meta_offset, len(meta_rec)) + _str("rosbag2")
                    ),
                )
            )
            summary = io.BytesIO()
            offsets = []
            for op, blob in groups:
                if blob:
                    offsets.append(
                        _record(
                            OP_SUMMARY_OFFSET,
                            struct.pack("<BQQ", op, summary_start + summary.tell(), len(blob)),
                        )
                    )
                    summary.write(blob)
            summary_offset_start = summary_start + summary.tell()
            summary.write(b"".join(offsets))
            footer_head = _rec.pack(OP_FOOTER, 20) + _qq.pack(summary_start, summary_offset_start)
            crc = zlib.crc32(footer_head, zlib.crc32(summary.getvalue()))
            self._out(summary.getvalue() + footer_head + _u32.pack(crc) + MAGIC)
            self._fh.flush()
            os.fsync(self._fh.fileno())
        finally:
            self._fh.close()
        tmp = self.path / (METADATA_FILE + ".tmp")
        tmp.write_text(
            _dump({"rosbag2_bagfile_information": info}, default_flow_style=False, sort_keys=False)
        )
        tmp.replace(self.path / METADATA_FILE)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --- reader ----------------------------------------------------------------------------------


class _Chunk:
    __slots__ = ("start", "end", "offset", "length", "order", "index_offsets", "index_length")

    def __init__(
        self,
        start: int,
        end: int,
        offset: int,
        length: int,
        order: int,
        index_offsets: dict[int, int] | None = None,
        index_length: int = 0,
    ) -> None:
        self.start, self.end, self.offset, self.length, self.order = (
            start,
            end,
            offset,
            length,
            order,
        )
        self.index_offsets = (
            index_offsets or {}
        )  # channel id -> file offset of its message index record
        self.index_length = index_length


_msg_index_head = struct.Struct("<BQHI")  # opcode, length, channel, records length
_msg_head = struct.Struct("<BQHIQ")  # opcode, length, channel, sequence, log_time


def _parse_map_ss(buf: bytes, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _u32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        (kl,) = _u32.unpack_from(buf, pos)
        k = buf[pos + 4 : pos + 4 + kl].decode()
        pos += 4 + kl
        (vl,) = _u32.unpack_from(buf, pos)
        v = buf[pos + 4 : pos + 4 + vl].decode()
        pos += 4 + vl
        out[k] = v
    return out, end


def _parse_str(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = _u32.unpack_from(buf, pos)
    if pos + 4 + n > len(buf):
        raise struct.error("string beyond record end")
    return buf[pos + 4 : pos + 4 + n].decode(), pos + 4 + n


class BagReader:
    """Read a bag directory (or a single ``.mcap`` file) written by :class:`BagWriter` or rosbag2.

    ``topics()`` -> {name: msgtype}; ``messages(topics=None)`` yields
    ``(topic, msgtype, log_time_ns, data)`` in log-time order; ``qos(name)`` -> the recorded
    ``offered_qos_profiles`` (list of dicts); ``counts()`` -> {name: message count}.
    A file without summary (writer killed) is read by a linear scan of its complete chunks,
    with a :class:`BagWarning`; a corrupt or truncated tail is reported the same way.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.warnings: list[str] = []
        self.metadata: dict | None = None
        self._channels: dict[int, tuple[str, str]] = {}  # id -> (topic, msgtype)
        self._channel_meta: dict[int, dict[str, str]] = {}
        self._schemas: dict[int, str] = {}
        self._chunks: list[_Chunk] = []
        self.complete = False
        self._fh = None
        self._open()

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        warnings.warn(f"bag {self.path}: {text}", BagWarning, stacklevel=3)

    def _open(self) -> None:
        if not self.path.exists():
            raise BagError(
                f"bag {self.path}: expected a bag directory or .mcap file, found nothing at that path"
            )
        if self.path.is_dir():
            meta_path = self.path / METADATA_FILE
            files: list[Path] = []
            if meta_path.exists():
                self.metadata = self._load_metadata(meta_path)
                if self.metadata is not None:
                    files = [self.path / p for p in self.metadata.get("relative_file_paths") or []]
                    files = [f for f in files if f.exists()]
            if not files:
                files = sorted(self.path.glob("*.mcap"))
            if not files:
                found = (
                    ", ".join(sorted(p.name for p in self.path.iterdir())) or "an empty directory"
                )
                raise BagError(
                    f"bag {self.path}: expected an .mcap file in the directory, found {found}"
                )
            if not meta_path.exists():
                self._warn(
                    "metadata.yaml missing (recorder killed?), reading the MCAP file directly"
                )
            if len(files) > 1:
                raise BagError(
                    f"bag {self.path}: expected one .mcap file (split bags are not supported), found {len(files)}"
                )
            self.file = files[0]
        else:
            self.file = self.path
        try:
            self._fh = open(self.file, "rb")  # noqa: SIM115 - closed in close()
            self._size = os.fstat(self._fh.fileno()).st_size
        except OSError as exc:
            raise BagError(f"bag file {self.file}: cannot open ({exc.strerror})") from None
        try:
            head = self._fh.read(8)
            if head != MAGIC:
                self.close()
                raise BagError(
                    f"bag file {self.file}: expected the MCAP magic {MAGIC!r}, found {head!r} ({self._size} bytes): not an MCAP file or truncated"
                )
            if not self._read_summary():
                self._scan()
        except BagError:
            self.close()
            raise
        except (struct.error, UnicodeDecodeError, OSError) as exc:
            self.close()
            raise BagError(f"bag file {self.file}: corrupt MCAP structure ({exc})") from None

    def _load_metadata(self, meta_path: Path) -> dict | None:
        try:
            doc = _load(meta_path.read_text())
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            self._warn(f"metadata.yaml is not valid YAML ({exc.__class__.__name__}); ignoring it")
            return None
        info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
        if not isinstance(info, dict):
            self._warn(
                "metadata.yaml: expected a 'rosbag2_bagfile_information' mapping, found none; ignoring it"
            )
            return None
        if info.get("storage_identifier") not in ("mcap", None):
            raise BagError(
                f"bag {self.path}: expected storage_identifier 'mcap', found {info.get('storage_identifier')!r}"
            )
        if info.get("compression_mode") not in ("", None):
            raise BagError(
                f"bag {self.path}: expected no file/message compression, found compression_mode {info.get('compression_mode')!r}"
            )
        return info

    # summary path
    def _read_summary(self) -> bool:
        fh, size = self._fh, self._size
        if size < 8 + 9 + 8 + 29 + 8:
            self._warn(
                f"MCAP file {self.file.name} has {size} bytes, too short for a summary: writer killed? reading the complete chunks"
            )
            return False
        fh.seek(size - 37)
        tail = fh.read(37)
        if tail[-8:] != MAGIC or tail[0] != OP_FOOTER:
            self._warn(
                f"MCAP file {self.file.name} has no footer (writer killed?): reading the complete chunks"
            )
            return False
        summary_start, _summary_offset_start = _qq.unpack_from(tail, 9)
        if summary_start == 0:
            return False
        if not 8 <= summary_start <= size - 37:
            raise BagError(
                f"bag file {self.file}: footer points at summary offset {summary_start}, expected a value in 8..{size - 37}"
            )
        fh.seek(summary_start)
        buf = fh.read(size - 37 - summary_start)
        pos = 0
        order = 0
        while pos < len(buf):
            op, ln = _rec.unpack_from(buf, pos)
            body = pos + 9
            if body + ln > len(buf):
                raise BagError(
                    f"bag file {self.file}: summary record at {summary_start + pos} has length {ln}, beyond the summary end"
                )
            if op == OP_SCHEMA:
                self._schema(buf, body)
            elif op == OP_CHANNEL:
                self._channel(buf, body)
            elif op == OP_CHUNK_INDEX:
                start, end, offset, length, n_off = struct.unpack_from("<QQQQI", buf, body)
                p = body + 36
                offs = (
                    dict(struct.unpack_from("<HQ", buf, p + 10 * k) for k in range(n_off // 10))
                    if n_off % 10 == 0
                    else {}
                )
                (index_length,) = _u64.unpack_from(buf, p + n_off)
                self._chunks.append(_Chunk(start, end, offset, length, order, offs, index_length))
                order += 1
            pos = body + ln
        self.complete = True
        return True

    def _schema(self, buf: bytes, pos: int) -> None:
        (sid,) = _u16.unpack_from(buf, pos)
        name, _ = _parse_str(buf, pos + 2)
        self._schemas[sid] = name

    def _channel(self, buf: bytes, pos: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, pos)
        topic, p = _parse_str(buf, pos + 4)
        encoding, p = _parse_str(buf, p)
        meta, _ = _parse_map_ss(buf, p)
        if encoding != "cdr":
            raise BagError(
                f"bag file {self.file}: topic {topic}: expected message encoding 'cdr', found {encoding!r}"
            )
        if sid not in self._schemas:
            raise BagError(
                f"bag file {self.file}: topic {topic}: expected schema {sid} before the channel, found none"
            )
        self._channels[cid] = (topic, self._schemas[sid])
        self._channel_meta[cid] = meta

    # fallback: linear scan
    def _scan(self) -> None:
        fh, size = self._fh, self._size
        pos = 8
        order = 0
        fh.seek(pos)
        while True:
            if pos == size:
                self._warn(
                    f"MCAP file {self.file.name} ends after {order} complete chunks without summary (writer killed?)"
                )
                break
            head = fh.read(9)
            if len(head) < 9:
                self._warn(
                    f"MCAP file {self.file.name} truncated at offset {pos} inside a record header; read {order} complete chunks"
                )
                break
            op, ln = _rec.unpack(head)
            if pos + 9 + ln > size:
                have = size - pos - 9
                self._warn(
                    f"MCAP file {self.file.name} truncated: record at offset {pos} needs {ln} bytes, found {have}; read {order} complete chunks"
                )
                break
            if op in (OP_SCHEMA, OP_CHANNEL, OP_CHUNK):
                body = fh.read(ln)
                if op == OP_SCHEMA:
                    self._schema(body, 0)
                elif op == OP_CHANNEL:
                    self._channel(body, 0)
                else:
                    start, end = _qq.unpack_from(body, 0)
                    try:
                        records = self._chunk_records(body)
                    except BagError as exc:
                        self._warn(
                            f"chunk at offset {pos} is corrupt ({exc}); read {order} complete chunks"
                        )
                        break
                    self._scan_chunk_defs(records)
                    self._chunks.append(_Chunk(start, end, pos, 9 + ln, order))
                    order += 1
            elif op in (OP_DATA_END, OP_FOOTER):
                break
            else:
                fh.seek(ln, 1)
            pos += 9 + ln

    def _scan_chunk_defs(self, records: bytes) -> None:
        pos, n = 0, len(records)
        while pos < n:
            op, ln = _rec.unpack_from(records, pos)
            if op == OP_SCHEMA:
                self._schema(records, pos + 9)
            elif op == OP_CHANNEL:
                self._channel(records, pos + 9)
            pos += 9 + ln

    def _chunk_records(self, body: bytes) -> bytes:
        try:
            _, _, usize, crc = _chunk_head.unpack_from(body, 0)
            comp, p = _parse_str(body, 28)
            (csize,) = _u64.unpack_from(body, p)
        except (struct.error, UnicodeDecodeError) as exc:
            raise BagError(f"bad chunk header ({exc})") from None
        data = body[p + 8 : p + 8 + csize]
        if len(data) != csize:
            raise BagError(f"chunk data: expected {csize} bytes, found {len(data)}")
        try:
            raw = _decompress(data, comp, usize)
        except BagError:
            raise
        except Exception as exc:  # zstd/lz4 errors have library-specific types
            raise BagError(f"chunk does not decompress with {comp} ({exc})") from None
        if len(raw) != usize:
            raise BagError(f"chunk: expected {usize} uncompressed bytes, found {len(raw)}")
        if crc and zlib.crc32(raw) != crc:
            raise BagError("chunk CRC mismatch")
        return raw

    # public API
    def topics(self) -> dict[str, str]:
        return {topic: msgtype for topic, msgtype in self._channels.values()}

    def counts(self) -> dict[str, int] | None:
        """Per-topic message counts from metadata.yaml (None without metadata)."""
        if not self.metadata:
            return None
        return {
            t["topic_metadata"]["name"]: t["message_count"]
            for t in self.metadata.get("topics_with_message_count") or []
        }

    def qos(self, name: str) -> list[dict]:
        if self.metadata:
            for t in self.metadata.get("topics_with_message_count") or []:
                if t["topic_metadata"]["name"] == name:
                    return _parse_qos(t["topic_metadata"].get("offered_qos_profiles"))
        for cid, (topic, _) in self._channels.items():
            if topic == name:
                return _parse_qos(self._channel_meta[cid].get("offered_qos_profiles"))
        raise BagError(
            f"bag {self.path}: expected topic {name} in the bag, found only {', '.join(sorted(self.topics())) or 'no topics'}"
        )

    def qos_profile(self, name: str):
        return qos_profile_from_offered(self.qos(name))

    def _read_chunk(self, ck: _Chunk, with_index: bool) -> tuple[bytes, bytes]:
        """(the chunk record, followed by its message indexes if ``with_index``; its records,
        decompressed and checked)."""
        self._fh.seek(ck.offset)
        rec = self._fh.read(ck.length + (ck.index_length if with_index else 0))
        if len(rec) < ck.length or rec[0] != OP_CHUNK:
            found = f"{len(rec)} bytes (opcode {rec[:1].hex()})"
            raise BagError(
                f"bag file {self.file}: expected a chunk record of {ck.length} bytes at offset {ck.offset}, found {found}"
            )
        return rec, self._chunk_records(memoryview(rec)[9 : ck.length].tobytes())

    def _load_chunk(
        self, ck: _Chunk, wanted: dict[int, tuple[str, str]]
    ) -> list[tuple[int, int, str, str, bytes]]:
        """The wanted messages of a chunk as (log time, offset in the chunk, topic, msgtype, data), in
        log-time order (file order for equal times). With the chunk's message indexes (summary)
        only the wanted channels' records are visited; else every record of the chunk."""
        use_index = _has_index(ck)
        if use_index and not any(cid in ck.index_offsets for cid in wanted):
            return []  # the chunk holds none of the wanted channels
        rec, buf = self._read_chunk(ck, use_index)
        if use_index:
            out = self._indexed_messages(ck, rec, buf, wanted)
            if out is not None:
                return out
        out = []
        append = out.append
        unpack = _hiqq.unpack_from
        rec_unpack = _rec.unpack_from
        pos, n = 0, len(buf)
        while pos < n:
            op, ln = rec_unpack(buf, pos)
            if op == OP_MESSAGE:
                cid, _seq, t, _pub = unpack(buf, pos + 9)
                w = wanted.get(cid)
                if w is not None:
                    append((t, pos, w[0], w[1], buf[pos + 31 : pos + 9 + ln]))
            pos += 9 + ln
        if pos != n:
            raise BagError(
                f"bag file {self.file}: chunk at offset {ck.offset}: last record overruns the chunk by {pos - n} bytes"
            )
        out.sort()  # (log time, offset) are unique: the sort never compares further
        return out

    def _indexed_messages(
        self, ck: _Chunk, rec: bytes, buf: bytes, wanted: dict[int, tuple[str, str]]
    ) -> list | None:
        """Messages of the wanted channels read through their message indexes; None if an index
        does not match the chunk (then the caller scans the chunk)."""
        out = []
        append = out.append
        head = _msg_head.unpack_from
        n = len(buf)
        spans = _index_spans(ck, rec, wanted)
        if spans is None:
            return None
        for cid, topic, msgtype, start, rlen in spans:
            flat = struct.unpack_from(f"<{rlen // 8}Q", rec, start)
            for pos in flat[1::2]:
                if pos + 31 > n:
                    return None
                op, ln, mcid, _seq, t = head(buf, pos)
                end = pos + 9 + ln
                if op != OP_MESSAGE or mcid != cid or end > n:
                    return None
                append((t, pos, topic, msgtype, buf[pos + 31 : end]))
        out.sort()  # (log time, offset) are unique: the sort never compares further
        return out

    def messages(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        for batch in self.message_batches(topics):
            for t, _pos, topic, msgtype, data in batch:
                yield topic, msgtype, t, data

    def message_batches(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[list[tuple[int, int, str, str, bytes]]]:
        """What :meth:`messages` yields, a chunk (or a cluster of chunks with overlapping time
        ranges) at a time: non-empty lists of ``(log_time_ns, offset, topic, msgtype, data)`` in
        log-time order (``offset``: of the record in its chunk)."""
        wanted = self._wanted(topics)
        try:
            for cluster in self._clusters():
                msgs = self._cluster_messages(cluster, wanted)
                if msgs:
                    yield msgs
        except (struct.error, UnicodeDecodeError) as exc:
            raise BagError(f"bag file {self.file}: corrupt chunk data ({exc})") from None

    def column_batches(
        self, topics: Sequence[str]
    ) -> Iterator[tuple[list[tuple[np.ndarray, list[bytes]]], np.ndarray]]:
        """What :meth:`message_batches` yields for ``topics``, by topic: for each batch,
        ``(columns, order)`` with ``columns[i] = (log times int64, payloads)`` of ``topics[i]``'s
        messages and ``order`` the indices into their concatenation in the batch's log-time order
        (the order :meth:`message_batches` gives). A chunk whose message indexes are sound is read
        with numpy, a record header check per message instead of a Python step; other chunks and
        clusters of overlapping chunks go through :meth:`message_batches`' path."""
        topics = list(topics)
        wanted = self._wanted(topics)
        col_of = {name: k for k, name in enumerate(topics)}
        try:
            for cluster in self._clusters():
                got = (
                    self._indexed_columns(cluster[0], wanted, col_of, len(topics))
                    if len(cluster) == 1
                    else None
                )
                if got is None:  # the general path, regrouped by topic
                    got = _regroup(self._cluster_messages(cluster, wanted), col_of, len(topics))
                if len(got[1]):
                    yield got
        except (struct.error, UnicodeDecodeError) as exc:
            raise BagError(f"bag file {self.file}: corrupt chunk data ({exc})") from None

    def _wanted(self, topics: Iterable[str] | None) -> dict[int, tuple[str, str]]:
        """The channels of ``topics`` (None: all), id -> (topic, msgtype); refuses unknown topics."""
        if self._fh is None:
            raise BagError(f"bag {self.path}: expected an open reader, found it closed")
        if topics is None:
            return dict(self._channels)
        topics = set(topics)
        missing = topics - set(self.topics())
        if missing:
            raise BagError(
                f"bag {self.path}: expected topics {', '.join(sorted(missing))}, found only {', '.join(sorted(self.topics())) or 'no topics'}"
            )
        return {cid: v for cid, v in self._channels.items() if v[0] in topics}

    def _clusters(self) -> Iterator[list[_Chunk]]:
        """The chunks in time order: a cluster of chunks whose time ranges overlap together (they
        are merged), the others one by one (they stream)."""
        chunks = sorted(self._chunks, key=lambda c: (c.start, c.order))
        i = 0
        while i < len(chunks):
            j, end = i + 1, chunks[i].end
            while j < len(chunks) and chunks[j].start < end:
                end = max(end, chunks[j].end)
                j += 1
            yield chunks[i:j]
            i = j

    def _cluster_messages(
        self, cluster: list[_Chunk], wanted: dict[int, tuple[str, str]]
    ) -> list[tuple[int, int, str, str, bytes]]:
        if len(cluster) == 1:
            return self._load_chunk(cluster[0], wanted)
        msgs = []
        for ck in sorted(cluster, key=lambda c: c.order):
            msgs.extend(self._load_chunk(ck, wanted))
        msgs.sort(key=_first)  # stable: equal times keep chunk then file order
        return msgs

    def _indexed_columns(
        self, ck: _Chunk, wanted: dict[int, tuple[str, str]], col_of: dict[str, int], n_cols: int
    ):
        """:meth:`column_batches` of one chunk through its message indexes with numpy; None when
        the indexes are missing or do not match the records (the caller takes the general path)."""
        if not _has_index(ck):
            return None
        if not any(cid in ck.index_offsets for cid in wanted):
            return [(np.zeros(0, np.int64), []) for _ in range(n_cols)], np.zeros(0, np.int64)
        rec, buf = self._read_chunk(ck, True)
        raw = np.frombuffer(buf, np.uint8)
        n = len(buf)
        cols: list[tuple[np.ndarray, list[bytes]]] = [
            (np.zeros(0, np.int64), []) for _ in range(n_cols)
        ]
        keys = []
        spans = _index_spans(ck, rec, wanted)
        if spans is None:
            return None
        for cid, topic, _msgtype, start, rlen in spans:
            flat = np.frombuffer(rec, "<u8", rlen // 8, start).astype(np.int64).reshape(-1, 2)
            pos = flat[:, 1]
            if len(pos) and (pos.min() < 0 or pos.max() + 31 > n):
                return None
            # record heads: opcode, length, channel, log time (as _indexed_messages checks them)
            head = raw[pos[:, None] + np.arange(31)]
            length = head[:, 1:9].copy().view("<u8")[:, 0].astype(np.int64)
            ends = pos + 9 + length
            if len(pos) and (
                np.any(head[:, 0] != OP_MESSAGE)
                or np.any(head[:, 9:11].copy().view("<u2")[:, 0] != cid)
                or ends.max() > n
            ):
                return None
            t = head[:, 15:23].copy().view("<u8")[:, 0].astype(np.int64)
            k = np.lexsort((pos, t))  # log time, then offset (as message_batches)
            pos, ends, t = pos[k], ends[k], t[k]
            cols[col_of[topic]] = (
                t,
                [buf[a + 31 : b] for a, b in zip(pos.tolist(), ends.tolist())],
            )
            keys.append((col_of[topic], t, pos))
        keys.sort(key=lambda x: x[0])
        t_all = np.concatenate([cols[c][0] for c in range(n_cols)])
        pos_all = np.concatenate(
            [next((x[2] for x in keys if x[0] == c), np.zeros(0, np.int64)) for c in range(n_cols)]
        )
        return cols, np.lexsort((pos_all, t_all))

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _has_index(ck: _Chunk) -> bool:
    """The chunk's message index records (from the summary) lie right after it."""
    lo = ck.offset + ck.length
    return bool(ck.index_offsets) and all(
        lo <= o < lo + ck.index_length for o in ck.index_offsets.values()
    )


def _index_spans(
    ck: _Chunk, rec: bytes, wanted: dict[int, tuple[str, str]]
) -> list[tuple[int, str, str, int, int]] | None:
    """Where the wanted channels' message index entries lie in ``rec`` (a chunk record followed by
    its message indexes): (channel, topic, msgtype, start, length in bytes) for each channel the
    chunk indexes; None if an index record does not match (the caller then scans the chunk)."""
    out = []
    for cid, (topic, msgtype) in wanted.items():
        off = ck.index_offsets.get(cid)
        if off is None:
            continue
        p = off - ck.offset
        if p + 15 > len(rec):
            return None
        op, ln, icid, rlen = _msg_index_head.unpack_from(rec, p)
        if (
            op != OP_MESSAGE_INDEX
            or icid != cid
            or rlen % 16
            or p + 15 + rlen > len(rec)
            or ln != 6 + rlen
        ):
            return None
        out.append((cid, topic, msgtype, p + 15, rlen))
    return out


def _regroup(
    msgs: list, col_of: dict[str, int], n_cols: int
) -> tuple[list[tuple[np.ndarray, list[bytes]]], np.ndarray]:
    """message_batches' tuples, in their order, as column_batches' (columns, order)."""
    times: list[list[int]] = [[] for _ in range(n_cols)]
    datas: list[list[bytes]] = [[] for _ in range(n_cols)]
    which = []
    for t, _pos, topic, _typ, data in msgs:
        c = col_of[topic]
        times[c].append(t)
        datas[c].append(data)
        which.append(c)
    sizes = [len(x) for x in times]
    base = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    w = np.array(which, np.int64)
    order = np.empty(len(w), np.int64)
    for c in range(
        n_cols
    ):  # the k-th message of column c is entry base[c] + k of the concatenation
        sel = np.flatnonzero(w == c)
        order[sel] = base[c] + np.arange(len(sel))
    return [(np.array(times[c], np.int64), datas[c]) for c in range(n_cols)], order


def _first(item):
    return item[0]
