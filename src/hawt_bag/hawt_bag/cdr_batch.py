"""CDR of many messages at once, with numpy: a topic's messages decoded to (stamp, value)
columns, and rows of doubles encoded as Float64 / Float64MultiArray payloads.

A :class:`FieldReader` learns where one double of a message type lies (from the first message,
through the generic decoders of :mod:`hawt_bag.cdr`) and reads it at that offset from every
later message whose bytes repeat the learned layout; any other message goes through the
generic decoder. The numbers are those of the generic decoders (``test/test_bag_cdr.py``).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence

import numpy as np

from hawt_bag.cdr import (
    CDR_LE,
    IMU_LINEAR_ACCELERATION,
    encode_float64_multi_array,
    imu_doubles_offset,
    joint_state_spans,
)
from hawt_bag.errors import CdrError

__all__ = [
    "FieldReader",
    "decode_column",
    "encode_float64_multi_array_rows",
    "encode_float64_rows",
    "imu_field",
    "joint_state_field",
]

_NS = 1_000_000_000
_stamp = struct.Struct("<iI")
_f64 = struct.Struct("<d")


class FieldReader:
    """Stamp and one double of messages that repeat the layout of a previous one.

    A message whose bytes equal the learned one everywhere except in the stamp and the doubles of
    the wanted double's array (``check_suffix``), or except in the stamp and from that array on
    (Imu: only the bytes up to the doubles and the length are compared), has that one's layout,
    so the value is read at the learned offset: the same number the generic decoder returns. The
    array's other doubles (a JointState's second joint) may change from message to message: its
    length, which fixes the layout, lies before it and is compared.
    """

    __slots__ = ("n", "head", "prefix", "off", "start", "end", "suffix", "check_suffix")

    def __init__(self, check_suffix: bool) -> None:
        self.n = -1
        self.check_suffix = check_suffix
        self.head = self.prefix = self.suffix = b""
        self.off = self.start = self.end = 12

    def learn(
        self, data: bytes, off: int, start: int | None = None, end: int | None = None
    ) -> None:
        """Take ``data``'s layout, the wanted double at offset ``off`` in the array of doubles
        ``data[start:end]`` (default: the double alone)."""
        self.n = len(data)
        self.head = data[:4]
        self.off = off
        self.start = off if start is None else start
        self.end = off + 8 if end is None else end
        self.prefix = data[12 : self.start]
        self.suffix = data[self.end :] if self.check_suffix else b""

    def read(self, data: bytes) -> tuple[int, float] | None:
        """(stamp, value) of a message with the learned layout, else None."""
        if (
            len(data) == self.n
            and data[12 : self.start] == self.prefix
            and data[:4] == self.head
            and (not self.check_suffix or data[self.end :] == self.suffix)
        ):
            sec, nsec = _stamp.unpack_from(data, 4)
            return sec * _NS + nsec, _f64.unpack_from(data, self.off)[0]
        return None

    def reference(self) -> np.ndarray:
        """The learned bytes (zeros for the stamp and the array) up to what is compared."""
        end = self.end + len(self.suffix) if self.check_suffix else self.start
        ref = self.head + bytes(8) + self.prefix + bytes(self.end - self.start) + self.suffix
        return np.frombuffer(ref, np.uint8)[:end]


def joint_state_field(
    data: bytes, joint: str, field: int, reader: FieldReader, missing: float = float("nan")
) -> tuple[int, float]:
    """(stamp, position (field 0), velocity (1) or effort (2) of ``joint``; ``missing`` if the
    message has no such joint (a wrong name: replay passes inf, which the estimator's guard
    rejects as implausible, as the live node does)."""
    got = reader.read(data)
    if got is not None:
        return got
    stamp, names, spans = joint_state_spans(data)
    start, n = spans[field]
    if joint in names and n > names.index(joint):
        off = start + 8 * names.index(joint)
        reader.learn(data, off, start, start + 8 * n)
        return stamp, _f64.unpack_from(data, off)[0]
    return stamp, missing


def imu_field(
    data: bytes, index: int, reader: FieldReader, frame: str | None = None
) -> tuple[int, float]:
    """(stamp, double ``index`` of the 37 of an Imu, e.g. ``IMU_LINEAR_ACCELERATION``); with
    ``frame``, a message in another frame gives inf (and its layout is not learned: the fast path
    compares the frame bytes, so it only reads messages in the learned frame)."""
    got = reader.read(data)
    if got is not None:
        return got
    stamp, found, pos = imu_doubles_offset(data)
    if frame is not None and found != frame:
        return stamp, float("inf")
    reader.learn(data, pos + 8 * index)
    return stamp, _f64.unpack_from(data, pos + 8 * index)[0]


def imu_nodding(data: bytes, reader: FieldReader, frame: str | None = None) -> tuple[int, float]:
    """(stamp, linear_acceleration.x) of an Imu (inf if not in ``frame``, when given)."""
    return imu_field(data, IMU_LINEAR_ACCELERATION, reader, frame)


def decode_column(
    datas: list[bytes], single: Callable[[bytes], tuple[int, float]], reader: FieldReader
) -> tuple[np.ndarray, np.ndarray, int, Exception | None]:
    """(stamps, values) of messages of one topic: ``single(data)`` for each, the messages with
    the learned layout of ``reader`` read at once with numpy (the same numbers). Returns (stamps
    int64, values float64, k, exc): ``single`` raised ``exc`` for message k (the entries from k
    on are undefined), else k = len(datas), exc None."""
    m = len(datas)
    stamps = np.zeros(m, np.int64)
    values = np.zeros(m, np.float64)
    k = 0
    if reader.n < 0 and m:  # learn the layout from the first message
        try:
            stamps[0], values[0] = single(datas[0])
        except CdrError as exc:
            return stamps, values, 0, exc
        k = 1
    rest = datas[k:] if k else datas
    if reader.n >= 12 and rest and len(set(map(len, rest))) == 1 and len(rest[0]) == reader.n:
        arr = np.frombuffer(b"".join(rest), np.uint8).reshape(len(rest), reader.n)
        bad = (np.flatnonzero(~_same_layout(arr, reader)) + k).tolist()
        sec = np.ascontiguousarray(arr[:, 4:8]).view("<i4")[:, 0].astype(np.int64)
        nsec = np.ascontiguousarray(arr[:, 8:12]).view("<u4")[:, 0].astype(np.int64)
        stamps[k:] = sec * _NS + nsec
        off = reader.off
        values[k:] = np.ascontiguousarray(arr[:, off : off + 8]).view("<f8")[:, 0]
    else:
        bad = range(k, m)
    for j in bad:
        try:
            stamps[j], values[j] = single(datas[j])
        except CdrError as exc:
            return stamps, values, j, exc
    return stamps, values, m, None


def _same_layout(arr: np.ndarray, reader: FieldReader) -> np.ndarray:
    """Rows of ``arr`` (messages of the learned length) that have the learned layout."""
    ref, start, end = reader.reference(), reader.start, reader.end
    ok = (arr[:, :4] == ref[:4]).all(1) & (arr[:, 12:start] == ref[12:start]).all(1)
    if reader.check_suffix:
        ok &= (arr[:, end : len(ref)] == ref[end:]).all(1)
    return ok


def encode_float64_rows(values: np.ndarray) -> np.ndarray:
    """(n, 12) uint8: row i is :func:`~hawt_bag.cdr.encode_float64` of ``values[i]``."""
    n = len(values)
    out = np.empty((n, 12), np.uint8)
    out[:, :4] = np.frombuffer(CDR_LE, np.uint8)
    out[:, 4:] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(n, 8)
    return out


def encode_float64_multi_array_rows(
    values: np.ndarray, dims: Sequence[tuple[str, int, int]] = ()
) -> np.ndarray:
    """(n, size) uint8: row i is :func:`~hawt_bag.cdr.encode_float64_multi_array` of
    ``values[i]`` (n, k) with ``dims``: the constant head, then the doubles."""
    n, k = values.shape
    head = encode_float64_multi_array([0.0] * k, dims)[: -8 * k or None]
    out = np.empty((n, len(head) + 8 * k), np.uint8)
    out[:, : len(head)] = np.frombuffer(head, np.uint8)
    out[:, len(head) :] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(n, 8 * k)
    return out
