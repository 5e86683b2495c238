"""Small, fast CDR (XCDR1, little endian) codecs for the fixed-layout message types of the project.

rosbags' generic (de)serializer runs at ~60-80 k messages/s, too slow for the replay target
(~10 messages per sample at >= 20 k samples/s), so the types we use on the hot path are encoded
and decoded here with :mod:`struct`. ``test/test_bag.py`` checks every encoder byte for byte
against ``rosbags`` ``serialize_cdr`` and every decoder against its output.

Alignment is relative to the end of the 4-byte encapsulation header (as in Fast-CDR). A
decoder given truncated or malformed bytes raises :class:`CdrError` naming the type, the
expected and the found size, never an ``IndexError``/``struct.error`` traceback.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import lru_cache
from itertools import chain

from hawt_bag.errors import CdrError

__all__ = [
    "CdrError",
    "decode_clock",
    "decode_diagnostic_status",
    "decode_float64",
    "decode_float64_multi_array",
    "decode_imu",
    "decode_joint_state",
    "imu_doubles_offset",
    "joint_state_spans",
    "encode_clock",
    "encode_diagnostic_array",
    "encode_float64",
    "encode_float64_multi_array",
    "encode_imu",
    "encode_joint_state",
    "stamp_ns_of",
]

CDR_LE = b"\x00\x01\x00\x00"
_NS = 1_000_000_000


_u32 = struct.Struct("<I")
_stamp = struct.Struct("<iI")
_f64 = struct.Struct("<d")
_clock = struct.Struct("<4siI")
_float64_msg = struct.Struct("<4sd")
_37d = struct.Struct("<37d")
_stamp_len = struct.Struct("<iII")
_qq32 = struct.Struct("<II")


def _split(ns: int) -> tuple[int, int]:
    sec, nsec = divmod(int(ns), _NS)
    return sec, nsec


def _check_header(data: bytes, what: str, minimum: int) -> None:
    if len(data) < minimum:
        raise CdrError(f"truncated {what}: expected at least {minimum} bytes, found {len(data)}")
    if data[0:2] != b"\x00\x01":
        raise CdrError(
            f"{what}: expected CDR little-endian encapsulation 00 01, found {data[0:2].hex(' ')}"
        )


class _Enc:
    """Append-only CDR buffer (offsets relative to the encapsulation header end)."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE)

    def align(self, n: int) -> None:
        pad = -(len(self.buf) - 4) % n
        if pad:
            self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _u32.pack(v)

    def stamp(self, ns: int) -> None:
        self.align(4)
        self.buf += _stamp.pack(*_split(ns))

    def string(self, s: str) -> None:
        b = s.encode()
        self.align(4)
        self.buf += _u32.pack(len(b) + 1)
        self.buf += b
        self.buf += b"\x00"

    def strings(self, items: Sequence[str]) -> None:
        self.u32(len(items))
        for s in items:
            self.string(s)


# --- Header stamps ---------------------------------------------------------------------------


def stamp_ns_of(data: bytes) -> int:
    """Stamp (ns) of a message starting with a std_msgs/Header or a builtin_interfaces/Time."""
    _check_header(data, "Header stamp", 12)
    sec, nsec = _stamp.unpack_from(data, 4)
    if nsec >= _NS:
        raise CdrError(f"Header stamp: expected nanosec < 1e9, found {nsec}")
    return sec * _NS + nsec


# --- rosgraph_msgs/msg/Clock -----------------------------------------------------------------


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/msg/Clock."""
    return _clock.pack(CDR_LE, *_split(stamp_ns))


def decode_clock(data: bytes) -> int:
    """-> stamp_ns of a rosgraph_msgs/msg/Clock."""
    _check_header(data, "rosgraph_msgs/msg/Clock", 12)
    _, sec, nsec = _clock.unpack_from(data, 0)
    return sec * _NS + nsec


# --- std_msgs/msg/Float64 --------------------------------------------------------------------


def encode_float64(value: float) -> bytes:
    """std_msgs/msg/Float64."""
    return _float64_msg.pack(CDR_LE, value)


def decode_float64(data: bytes) -> float:
    """-> data of a std_msgs/msg/Float64."""
    _check_header(data, "std_msgs/msg/Float64", 12)
    return _float64_msg.unpack_from(data, 0)[1]


# --- sensor_msgs/msg/JointState --------------------------------------------------------------

_JS_LAYOUTS: dict[tuple, struct.Struct] = {}


class _Layout:
    __slots__ = ("struct", "consts")

    def __init__(self, st: struct.Struct, consts: list[bytes]) -> None:
        self.struct = st
        self.consts = consts


def _js_layout(frame_id: str, names: tuple[str, ...], np_: int, nv: int, ne: int) -> _Layout:
    key = (frame_id, names, np_, nv, ne)
    lay = _JS_LAYOUTS.get(key)
    if lay is None:
        e = _Enc()
        e.stamp(0)
        e.string(frame_id)
        e.strings(names)
        lay = _layout(e, (np_, nv, ne))
        if len(_JS_LAYOUTS) < 256:
            _JS_LAYOUTS[key] = lay
    return lay


def _layout(prefix: _Enc, counts: Sequence[int]) -> _Layout:
    e = prefix
    marks = []
    for n in counts:
        e.u32(n)
        if n:
            e.align(8)
            marks.append((len(e.buf), n))
            e.buf += bytes(8 * n)
    fmt = "<4siI"
    cur = 12
    consts = []
    for start, n in marks:
        fmt += f"{start - cur}s{n}d"
        consts.append(bytes(e.buf[cur:start]))
        cur = start + 8 * n
    fmt += f"{len(e.buf) - cur}s"
    consts.append(bytes(e.buf[cur:]))
    return _Layout(struct.Struct(fmt), consts)


def encode_joint_state(
    stamp_ns: int,
    frame_id: str,
    names: Sequence[str],
    position: Sequence[float] = (),
    velocity: Sequence[float] = (),
    effort: Sequence[float] = (),
) -> bytes:
    """sensor_msgs/msg/JointState (empty sequences for the fields not given)."""
    lay = _js_layout(frame_id, tuple(names), len(position), len(velocity), len(effort))
    c = lay.consts
    sec, nsec = divmod(int(stamp_ns), _NS)
    args = [CDR_LE, sec, nsec]
    i = 0
    for arr in (position, velocity, effort):
        if len(arr):
            args.append(c[i])
            args.extend(arr)
            i += 1
    args.append(c[i])
    return lay.struct.pack(*args)


def _trunc(what: str, need: int, have: int) -> CdrError:
    return CdrError(f"truncated {what}: expected at least {need} bytes, found {have}")


def _doubles_span(data: bytes, pos: int, what: str) -> tuple[int, int]:
    """(start, count) of the float64 sequence whose length field is at ``pos`` (before
    alignment); its doubles end at ``start + 8 * count``."""
    pos += -pos % 4
    if pos + 4 > len(data):
        raise _trunc(what, pos + 4, len(data))
    (n,) = _u32.unpack_from(data, pos)
    pos += 4
    if not n:
        return pos, 0
    pos += -(pos - 4) % 8
    if pos + 8 * n > len(data):
        raise _trunc(what, pos + 8 * n, len(data))
    return pos, n


def _read_doubles(data: bytes, pos: int, what: str) -> tuple[tuple[float, ...], int]:
    """(the float64 sequence at ``pos``, the offset after it) (see :func:`_doubles_span`)."""
    start, n = _doubles_span(data, pos, what)
    if n == 1:
        return _f64.unpack_from(data, start), start + 8
    return struct.unpack_from(f"<{n}d", data, start), start + 8 * n


def _read_string(data: bytes, pos: int, what: str) -> tuple[str, int]:
    pos += -pos % 4
    if pos + 4 > len(data):
        raise _trunc(what, pos + 4, len(data))
    (n,) = _u32.unpack_from(data, pos)
    end = pos + 4 + n
    if n == 0 or end > len(data):
        raise (
            _trunc(what, end, len(data))
            if n
            else CdrError(
                f"{what}: expected a string length >= 1 (with the NUL) at offset {pos}, found 0"
            )
        )
    try:
        return data[pos + 4 : end - 1].decode(), end
    except UnicodeDecodeError as exc:
        raise CdrError(
            f"{what}: expected a UTF-8 string at offset {pos}, found invalid bytes ({exc.reason})"
        ) from None


_JS = "sensor_msgs/msg/JointState"


def _joint_state_names(data: bytes) -> tuple[int, list[str], int]:
    """-> (stamp_ns, names, the offset after the names) of a JointState."""
    # positions are absolute: 4-alignment is the same as relative to the header end, 8 is not
    if len(data) < 32 or data[0:2] != b"\x00\x01":
        _check_header(data, _JS, 32)
    sec, nsec, flen = _stamp_len.unpack_from(data, 4)
    pos = 16 + flen
    if pos > len(data):
        raise _trunc(_JS, pos, len(data))
    pos += -pos % 4
    if pos + 4 > len(data):
        raise _trunc(_JS, pos + 4, len(data))
    (count,) = _u32.unpack_from(data, pos)
    pos += 4
    if pos + 4 * count > len(data):
        raise _trunc(_JS, pos + 4 * count, len(data))
    names = []
    for _ in range(count):
        name, pos = _read_string(data, pos, _JS)
        names.append(name)
    return sec * _NS + nsec, names, pos


def joint_state_spans(
    data: bytes,
) -> tuple[int, list[str], tuple[tuple[int, int], tuple[int, int], tuple[int, int]]]:
    """-> (stamp_ns, names, ((start, count) of position, of velocity, of effort)): where the
    JointState's double sequences lie in ``data`` (the walk :func:`decode_joint_state` reads)."""
    stamp, names, pos = _joint_state_names(data)
    position = _doubles_span(data, pos, _JS)
    velocity = _doubles_span(data, position[0] + 8 * position[1], _JS)
    effort = _doubles_span(data, velocity[0] + 8 * velocity[1], _JS)
    return stamp, names, (position, velocity, effort)


def decode_joint_state(
    data: bytes,
) -> tuple[int, list[str], tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """-> (stamp_ns, names, position, velocity, effort)"""
    stamp, names, pos = _joint_state_names(data)
    position, pos = _read_doubles(data, pos, _JS)
    velocity, pos = _read_doubles(data, pos, _JS)
    effort, pos = _read_doubles(data, pos, _JS)
    return stamp, names, position, velocity, effort


def decode_joint_state_frame(data: bytes) -> str:
    """-> header.frame_id of a JointState."""
    _check_header(data, _JS, 16)
    return _read_string(data, 12, _JS)[0]


# --- sensor_msgs/msg/Imu ---------------------------------------------------------------------

_ZERO9 = (0.0,) * 9
_IMU = "sensor_msgs/msg/Imu"
_IMU_LAYOUTS: dict[str, struct.Struct] = {}


def _imu_struct(frame_id: str) -> struct.Struct:
    st = _IMU_LAYOUTS.get(frame_id)
    if st is None:
        n = len(frame_id.encode()) + 1
        pad = -(16 + n - 4) % 8
        st = struct.Struct(f"<4siII{n - 1}s{1 + pad}x37d")
        if len(_IMU_LAYOUTS) < 256:
            _IMU_LAYOUTS[frame_id] = st
    return st


def encode_imu(
    stamp_ns: int,
    frame_id: str,
    linear_acceleration: Sequence[float],
    linear_acceleration_covariance: Sequence[float] = _ZERO9,
    orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
    orientation_covariance: Sequence[float] = _ZERO9,
    angular_velocity: Sequence[float] = (0.0, 0.0, 0.0),
    angular_velocity_covariance: Sequence[float] = _ZERO9,
) -> bytes:
    """Imu; orientation as (x, y, z, w). Covariances have 9 entries (row major)."""
    if len(linear_acceleration) != 3 or len(orientation) != 4 or len(angular_velocity) != 3:
        raise CdrError(
            f"{_IMU}: expected 3 linear_acceleration, 4 orientation and 3 angular_velocity "
            "values, found "
            f"{len(linear_acceleration)}, {len(orientation)}, {len(angular_velocity)}"
        )
    if (
        len(linear_acceleration_covariance) != 9
        or len(orientation_covariance) != 9
        or len(angular_velocity_covariance) != 9
    ):
        raise CdrError(
            f"{_IMU}: expected covariances of 9 values, found "
            f"{len(linear_acceleration_covariance)}, {len(orientation_covariance)}, "
            f"{len(angular_velocity_covariance)}"
        )
    fb = frame_id.encode()
    sec, nsec = divmod(int(stamp_ns), _NS)
    return _imu_struct(frame_id).pack(
        CDR_LE, sec, nsec, len(fb) + 1, fb,
        *orientation, *orientation_covariance,
        *angular_velocity, *angular_velocity_covariance,
        *linear_acceleration, *linear_acceleration_covariance,
    )  # fmt: skip


def imu_doubles_offset(data: bytes) -> tuple[int, str, int]:
    """-> (stamp_ns, frame_id, offset of the 37 doubles: orientation (4), its covariance (9),
    angular_velocity (3), its covariance (9), linear_acceleration (3), its covariance (9))."""
    if len(data) < 16 + 37 * 8 or data[0:2] != b"\x00\x01":
        _check_header(data, _IMU, 16 + 37 * 8)
    sec, nsec, flen = _stamp_len.unpack_from(data, 4)
    pos = 16 + flen
    if flen == 0:
        raise CdrError(f"{_IMU}: expected a frame_id length >= 1 (with the NUL), found 0")
    try:
        frame = data[16 : pos - 1].decode()
    except UnicodeDecodeError as exc:
        raise CdrError(
            f"{_IMU}: expected a UTF-8 frame_id, found invalid bytes ({exc.reason})"
        ) from None
    pos += -(pos - 4) % 8
    if pos + 37 * 8 > len(data):
        raise _trunc(_IMU, pos + 37 * 8, len(data))
    return sec * _NS + nsec, frame, pos


IMU_LINEAR_ACCELERATION = 25  # index of linear_acceleration.x among the 37 doubles


def decode_imu(data: bytes) -> dict:
    """-> dict(stamp_ns, frame_id, orientation, orientation_covariance, angular_velocity,
    angular_velocity_covariance, linear_acceleration, linear_acceleration_covariance)"""
    stamp, frame, pos = imu_doubles_offset(data)
    v = _37d.unpack_from(data, pos)
    return {
        "stamp_ns": stamp,
        "frame_id": frame,
        "orientation": v[0:4],
        "orientation_covariance": v[4:13],
        "angular_velocity": v[13:16],
        "angular_velocity_covariance": v[16:25],
        "linear_acceleration": v[25:28],
        "linear_acceleration_covariance": v[28:37],
    }


def decode_imu_linear_acceleration(data: bytes) -> tuple[int, tuple[float, ...]]:
    """Fast path: -> (stamp_ns, (ax, ay, az))."""
    stamp, _, pos = imu_doubles_offset(data)
    return stamp, _37d.unpack_from(data, pos)[25:28]


# --- std_msgs/msg/Float64MultiArray ----------------------------------------------------------

_FMA = "std_msgs/msg/Float64MultiArray"
_FMA_LAYOUTS: dict[tuple, _Layout] = {}


def encode_float64_multi_array(
    data: Sequence[float], dims: Sequence[tuple[str, int, int]] = (), data_offset: int = 0
) -> bytes:
    """dims: [(label, size, stride), ...]"""
    key = (tuple(tuple(d) for d in dims), data_offset, len(data))
    lay = _FMA_LAYOUTS.get(key)
    if lay is None:
        e = _Enc()
        e.u32(len(dims))
        for label, size, stride in dims:
            e.string(label)
            e.u32(size)
            e.u32(stride)
        e.u32(data_offset)
        n = len(data)
        e.u32(n)
        if n:
            e.align(8)
        head = bytes(e.buf[4:])
        st = struct.Struct(f"<4s{len(head)}s{n}d")
        lay = _Layout(st, [head])
        if len(_FMA_LAYOUTS) < 256:
            _FMA_LAYOUTS[key] = lay
    return lay.struct.pack(CDR_LE, lay.consts[0], *data)


def decode_float64_multi_array(
    data: bytes,
) -> tuple[tuple[float, ...], list[tuple[str, int, int]], int]:
    """-> (data, dims [(label, size, stride)], data_offset)"""
    if len(data) < 16 or data[0:2] != b"\x00\x01":
        _check_header(data, _FMA, 16)
    (ndim,) = _u32.unpack_from(data, 4)
    pos = 8
    if pos + 12 * ndim > len(data):
        raise _trunc(_FMA, pos + 12 * ndim, len(data))
    dims = []
    for _ in range(ndim):
        label, pos = _read_string(data, pos, _FMA)
        pos += -pos % 4
        if pos + 8 > len(data):
            raise _trunc(_FMA, pos + 8, len(data))
        size, stride = _qq32.unpack_from(data, pos)
        pos += 8
        dims.append((label, size, stride))
    pos += -pos % 4
    if pos + 4 > len(data):
        raise _trunc(_FMA, pos + 4, len(data))
    (offset,) = _u32.unpack_from(data, pos)
    values, _ = _read_doubles(data, pos + 4, _FMA)
    return values, dims, offset


# --- diagnostic_msgs/msg/DiagnosticArray -----------------------------------------------------


def encode_diagnostic_array(
    stamp_ns: int,
    level: int,
    name: str,
    message: str,
    values: dict[str, str],
    hardware_id: str = "",
    frame_id: str = "",
) -> bytes:
    """A DiagnosticArray of one DiagnosticStatus (``values``: its key-value pairs, in order).

    The strings are packed by one :class:`struct.Struct` per pattern of string lengths (cached:
    the lengths rarely change)."""
    texts = [frame_id, name, message, hardware_id]
    for kv in values.items():
        texts += kv
    encoded = [t.encode() for t in texts]
    sizes = [len(b) + 1 for b in encoded]  # CDR string lengths count the NUL
    sec, nsec = divmod(int(stamp_ns), _NS)
    return _diagnostic_struct(tuple(sizes)).pack(
        CDR_LE, sec, nsec, sizes[0], encoded[0], 1, level,
        *chain.from_iterable(zip(sizes[1:4], encoded[1:4])),
        len(values),
        *chain.from_iterable(zip(sizes[4:], encoded[4:])),
    )  # fmt: skip


@lru_cache(maxsize=256)
def _diagnostic_struct(sizes: tuple[int, ...]) -> struct.Struct:
    """The layout for these string sizes (with the NUL): encapsulation, stamp, frame_id, the
    status count, one status (level, name, message, hardware_id, the key-value count, the
    pairs). A CDR string (uint32 size, the bytes, NUL) is 4-aligned relative to the data after
    the 4-byte encapsulation header: so absolutely too."""
    fmt = ["<4siI"]
    pos = 12

    def field(code: str, size: int) -> None:
        nonlocal pos
        pad = -pos & 3
        fmt.append(f"{pad}x{code}")
        pos += pad + size

    for i, size in enumerate(sizes):
        field(f"I{size}s", 4 + size)  # 's' pads the bytes with the NUL
        if i == 0:  # after frame_id: the status count, then the level (a byte, unaligned)
            field("I", 4)
            fmt.append("B")
            pos += 1
        elif i == 3:  # after hardware_id: the key-value count
            field("I", 4)
    return struct.Struct("".join(fmt))


def _read_u32(data: bytes, pos: int, what: str) -> tuple[int, int]:
    """(the uint32 at ``pos`` after 4-alignment, the offset after it)."""
    pos += -pos % 4
    if pos + 4 > len(data):
        raise _trunc(what, pos + 4, len(data))
    return _u32.unpack_from(data, pos)[0], pos + 4


def decode_diagnostic_status(data: bytes) -> tuple[int, dict[str, str]]:
    """(level, key-values) of the first status of a DiagnosticArray; (0, {}) without a status."""
    what = "diagnostic_msgs/msg/DiagnosticArray"
    _check_header(data, what, 16)
    _frame_id, pos = _read_string(data, 12, what)
    count, pos = _read_u32(data, pos, what)
    if not count:
        return 0, {}
    if pos + 1 > len(data):
        raise _trunc(what, pos + 1, len(data))
    level, pos = data[pos], pos + 1
    for _ in range(3):  # name, message, hardware_id
        _text, pos = _read_string(data, pos, what)
    n, pos = _read_u32(data, pos, what)
    values = {}
    for _ in range(n):
        key, pos = _read_string(data, pos, what)
        values[key], pos = _read_string(data, pos, what)
    return level, values
