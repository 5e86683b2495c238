"""Replay a recorded bag through an estimator core, as fast as possible, without DDS.

Reads the measurement and command topics of one turbine namespace in log-time order, pairs
them by stamp with the same :class:`~hawt_fdi_common.pairing.Pairer` the live node uses, steps the
same estimator core, and writes the outputs (same topic names and types as the live node, log
time = sample time) to a new bag. Given the same input messages and scenario, the estimates are
bit-for-bit those the live node published.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from functools import lru_cache
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
from hawt_bag import BagError, BagReader, BagWriter
from hawt_bag.cdr import (
    CDR_LE,
    CdrError,
    decode_imu_linear_acceleration,
    decode_joint_state,
    encode_float64_multi_array,
)
from hawt_fdi_common.alarm import AlarmThrottle
from hawt_fdi_common.pairing import Pairer

from hawt_common import topics as T

ESTIMATORS = ("kf", "imm-gain", "imm-delay")
INPUTS = {
    T.ROTOR_SPEED.name: T.ROTOR_SPEED.type,
    T.TOWER_ACCELERATION.name: T.TOWER_ACCELERATION.type,
    T.PITCH_COMMAND.name: T.PITCH_COMMAND.type,
}


class ReplayError(ValueError):
    """A bag cannot be replayed: missing topics, wrong types or unreadable data."""


@dataclass
class ReplayStats:
    samples: int
    input_messages: int
    output_messages: int
    wall_s: float
    out: Path
    counters: dict[str, int]

    @property
    def samples_per_s(self) -> float:
        return self.samples / self.wall_s if self.wall_s > 0 else 0.0


def find_namespace(topics: dict[str, str]) -> str:
    suffix = "/" + T.ROTOR_SPEED.name
    found = sorted(t[: -len(suffix)] for t in topics if t.endswith(suffix))
    if not found:
        raise ReplayError(f"bag has no '*/{T.ROTOR_SPEED.name}' topic; found {sorted(topics)}")
    if len(found) > 1:
        raise ReplayError(f"bag holds several turbines {found}; choose one with --namespace")
    return found[0] or "/"


class _Outputs:
    """Encodes an estimator's outputs to the live node's topics, a block of samples at a time."""

    def __init__(self, kind: str, ns: str, estimator: Any, writer: BagWriter) -> None:
        self.writer = writer
        col = {key: i for i, key in enumerate(estimator.output_keys)}
        if kind == "kf":
            from hawt_fdi_kf import topics as KT

            scalars = [(T.resolve(ns, t.name), key) for key, t in KT.KF_SCALAR_OUTPUTS.items()]
            arrays = [
                (
                    T.resolve(ns, KT.KF_INNOVATION.name),
                    list(KT.KF_INNOVATION_KEYS),
                    list(KT.KF_INNOVATION_LABELS),
                )
            ]
            self.alarm = T.resolve(ns, KT.KF_ALARM.name)
            self.status_name = f"{ns.strip('/')}/kf_estimator"
        else:
            from hawt_fdi_imm.topics import imm_topics

            k = kind.split("-")[1]
            tp = imm_topics(k)
            scalars = [
                (T.resolve(ns, tp["estimate"].name), estimator.estimate_key),
                (T.resolve(ns, tp["wind"].name), "wind_speed"),
            ]
            n = len(estimator.mode_names)
            arrays = [
                (
                    T.resolve(ns, tp["probabilities"].name),
                    [f"p_{j}" for j in range(n)],
                    list(estimator.mode_names),
                )
            ]
            self.alarm = T.resolve(ns, tp["alarm"].name)
            self.status_name = f"{ns.strip('/')}/imm_{k}"
        for name, _ in scalars:
            writer.add_topic(name, "std_msgs/msg/Float64", "stream")
        self._scalar_cols = [col[key] for _, key in scalars]
        # Float64MultiArray with a fixed layout: the constant head, then the doubles
        self._array_heads = []
        for name, keys, labels in arrays:
            writer.add_topic(name, "std_msgs/msg/Float64MultiArray", "stream")
            n = len(keys)
            head = encode_float64_multi_array([0.0] * n, [(",".join(labels), n, n)])[
                : -8 * n or None
            ]
            self._array_heads.append((np.frombuffer(head, np.uint8), [col[key] for key in keys]))
        writer.add_topic(self.alarm, "diagnostic_msgs/msg/DiagnosticArray", "state")
        writer.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "diagnostics")
        self._names = [name for name, _ in scalars] + [a[0] for a in arrays]
        self._per_sample = len(self._names)
        self._cdr_le = np.frombuffer(CDR_LE, np.uint8)
        self.throttle = AlarmThrottle()
        self.count = 0

    def encode(self, rows: np.ndarray) -> list[np.ndarray]:
        """The payloads of every output topic (Float64, then Float64MultiArray), a row per sample:
        the bytes of :func:`encode_float64` and :func:`encode_float64_multi_array` (tested)."""
        n = len(rows)
        out = []
        for c in self._scalar_cols:
            a = np.empty((n, 12), np.uint8)
            a[:, :4] = self._cdr_le
            a[:, 4:] = np.ascontiguousarray(rows[:, c], dtype="<f8").view(np.uint8).reshape(n, 8)
            out.append(a)
        for head, cols in self._array_heads:
            a = np.empty((n, len(head) + 8 * len(cols)), np.uint8)
            a[:, : len(head)] = head
            a[:, len(head) :] = (
                np.ascontiguousarray(rows[:, cols], dtype="<f8")
                .view(np.uint8)
                .reshape(n, 8 * len(cols))
            )
            out.append(a)
        return out

    def alarm_records(
        self, stamp: int, alarm: Any, counters: dict[str, int]
    ) -> tuple[tuple[str, bytes], ...]:
        """The alarm and /diagnostics records of a sample whose alarm is due (``throttle.due``)."""
        data = encode_alarm(stamp, self.status_name, alarm, counters)
        return ((self.alarm, data), ("/diagnostics", data))

    def write_block(self, stamps: np.ndarray, rows: list[tuple[float, ...]], inserts: list) -> None:
        """Write a block of samples' outputs, the alarm records after their samples."""
        if not rows:
            return
        self.writer.write_rows(
            self._names, stamps, self.encode(np.array(rows, dtype=np.float64)), inserts
        )
        self.count += self._per_sample * len(rows) + 2 * len(inserts)


_u32 = struct.Struct("<I")
_stamp = struct.Struct("<iI")


def encode_alarm(stamp: int, name: str, alarm: Any, counters: dict[str, int]) -> bytes:
    """Without rclpy, the DiagnosticArray of ``hawt_fdi_common.estimator_node.alarm_message`` (one
    DiagnosticStatus, the alarm's key values then the counters, empty frame_id and hardware_id) in
    CDR, byte for byte what rclpy serializes (checked by test/test_replay.py).

    The strings (name, message, hardware_id, then key and value of each pair) are packed by one
    :class:`struct.Struct` per pattern of string lengths (cached: the lengths rarely change)."""
    values = alarm.key_values(counters)
    sec, nsec = divmod(int(stamp), 1_000_000_000)
    texts = [name, alarm.message, ""]
    for kv in values.items():
        texts += kv
    encoded = [t.encode() for t in texts]
    sizes = [len(b) + 1 for b in encoded]  # CDR string lengths count the NUL
    return _alarm_struct(
        tuple(sizes)
    ).pack(
        CDR_LE,
        sec,
        nsec,
        1,
        b"",
        1,
        alarm.level,  # encapsulation, stamp, frame_id "", one status, level
        *chain.from_iterable(zip(sizes[:3], encoded[:3])),
        len(values),
        *chain.from_iterable(zip(sizes[3:], encoded[3:])),
    )


@lru_cache(maxsize=256)
def _alarm_struct(lengths: tuple[int, ...]) -> struct.Struct:  # lengths with the NUL
    """The DiagnosticArray layout for these string lengths: encapsulation, stamp, frame_id "",
    the status count, one status (level, name, message, hardware_id, the key-value count, the
    pairs). Each CDR string (uint32 length with the NUL, the bytes, NUL) is 4-aligned, relative
    to the data after the encapsulation header, which is 4 bytes: so absolute positions do."""
    fmt = ["<4siII1s3xIB"]
    pos = 25
    for i, size in enumerate(lengths):  # size: of the string with its NUL
        pad = -pos & 3
        fmt.append(f"{pad}xI{size}s")  # 's' pads the bytes with the NUL
        pos += pad + 4 + size
        if i == 2:  # after hardware_id: the key-value count
            pad = -pos & 3
            fmt.append(f"{pad}xI")
            pos += pad + 4
    return struct.Struct("".join(fmt))


_NS = 1_000_000_000
_stamp_len = struct.Struct("<iII")
_f64 = struct.Struct("<d")


def _js_offsets(data: bytes) -> tuple[tuple[int, int], tuple[int, int]]:
    """((start, count) of position, (start, count) of velocity) of a JointState already decoded
    without error by :func:`decode_joint_state` (same walk through the CDR layout)."""
    _, _, flen = _stamp_len.unpack_from(data, 4)
    pos = 16 + flen
    pos += -pos % 4
    (count,) = _u32.unpack_from(data, pos)
    pos += 4
    for _ in range(count):
        pos += -pos % 4
        (n,) = _u32.unpack_from(data, pos)
        pos += 4 + n
    arrays = []
    for _ in range(2):
        pos += -pos % 4
        (n,) = _u32.unpack_from(data, pos)
        pos += 4
        if n:
            pos += -(pos - 4) % 8
        arrays.append((pos, n))
        pos += 8 * n
    return arrays[0], arrays[1]


class _FixedLayout:
    """Stamp and one double of messages that repeat the layout of a previous one.

    A message whose bytes equal the learned one everywhere except in the stamp and the wanted
    double (``check_suffix``), or except in the stamp and the double block (Imu: only the bytes up
    to the doubles and the length are compared), has that one's layout, so the value is read at
    the learned offset: the same numbers the generic decoder returns, without walking the layout.
    """

    __slots__ = ("n", "head", "prefix", "off", "suffix", "check_suffix")

    def __init__(self, check_suffix: bool) -> None:
        self.n = -1
        self.check_suffix = check_suffix
        self.head = self.prefix = self.suffix = b""
        self.off = 12

    def learn(self, data: bytes, off: int, end: int) -> None:
        self.n = len(data)
        self.head = data[:4]
        self.prefix = data[12:off]
        self.off = off
        self.suffix = data[end:] if self.check_suffix else b""

    def read(self, data: bytes) -> tuple[int, float] | None:
        off = self.off
        if (
            len(data) == self.n
            and data[12:off] == self.prefix
            and data[:4] == self.head
            and (not self.check_suffix or data[off + 8 :] == self.suffix)
        ):
            sec, nsec = _stamp.unpack_from(data, 4)
            return sec * _NS + nsec, _f64.unpack_from(data, off)[0]
        return None


def _joint_value(data: bytes, joint: str, field: int, cache: _FixedLayout) -> tuple[int, float]:
    """(stamp, position (field 0) or velocity (field 1) of ``joint``; NaN if absent)."""
    got = cache.read(data)
    if got is not None:
        return got
    stamp, names, pos, vel, _e = decode_joint_state(data)
    arr = (pos, vel)[field]
    if joint in names and len(arr) > names.index(joint):
        i = names.index(joint)
        start, _n = _js_offsets(data)[field]
        cache.learn(data, start + 8 * i, start + 8 * i + 8)
        return stamp, arr[i]
    return stamp, float("nan")


def _imu_nodding(data: bytes, cache: _FixedLayout) -> tuple[int, float]:
    got = cache.read(data)
    if got is not None:
        return got
    stamp, acc = decode_imu_linear_acceleration(data)
    (flen,) = _u32.unpack_from(data, 12)
    pos = 16 + flen
    pos += -(pos - 4) % 8
    cache.learn(data, pos + 25 * 8, pos + 26 * 8)  # linear_acceleration.x is double 25 of 37
    return stamp, acc[0]


def _decode_column(
    datas: list[bytes], single, cache: _FixedLayout
) -> tuple[np.ndarray, np.ndarray, int, Exception | None]:
    """(stamps, values) of messages of one topic: ``single(data)`` for each, the messages that have
    the learned layout of ``cache`` read at once with numpy (the same numbers, see
    :class:`_FixedLayout`). Returns (stamps int64, values float64, k, exc): ``single`` raised
    ``exc`` for message k (the entries from k on are undefined), else k = len(datas), exc None."""
    m = len(datas)
    stamps = np.zeros(m, np.int64)
    values = np.zeros(m, np.float64)
    k = 0
    if cache.n < 0 and m:  # learn the layout from the first message
        try:
            stamps[0], values[0] = single(datas[0])
        except CdrError as exc:
            return stamps, values, 0, exc
        k = 1
    n, off = cache.n, cache.off
    rest = datas[k:] if k else datas
    if n >= 12 and rest and len(rest[0]) == n and len(set(map(len, rest))) == 1:
        arr = np.frombuffer(b"".join(rest), np.uint8).reshape(len(rest), n)
        end = off + 8 + len(cache.suffix) if cache.check_suffix else off
        ref = np.frombuffer(
            cache.head + bytes(8) + cache.prefix + bytes(8) + cache.suffix, np.uint8
        )[:end]
        ok = (arr[:, :4] == ref[:4]).all(1) & (arr[:, 12:off] == ref[12:off]).all(1)
        if cache.check_suffix:
            ok &= (arr[:, off + 8 : end] == ref[off + 8 : end]).all(1)
        sec = np.ascontiguousarray(arr[:, 4:8]).view("<i4")[:, 0].astype(np.int64)
        nsec = np.ascontiguousarray(arr[:, 8:12]).view("<u4")[:, 0].astype(np.int64)
        stamps[k:] = sec * _NS + nsec
        values[k:] = np.ascontiguousarray(arr[:, off : off + 8]).view("<f8")[:, 0]
        bad = (np.flatnonzero(~ok) + k).tolist()
    else:
        bad = range(k, m)
    for j in bad:
        try:
            stamps[j], values[j] = single(datas[j])
        except CdrError as exc:
            return stamps, values, j, exc
    return stamps, values, m, None


def make_estimator(kind: str, cfg: dict[str, Any]) -> Any:
    if kind == "kf":
        from hawt_fdi_kf.estimator import KFEstimator

        return KFEstimator.from_config(cfg)
    if kind in ("imm-gain", "imm-delay"):
        from hawt_fdi_imm.estimator import IMMEstimator

        return IMMEstimator.from_config(cfg, kind.split("-")[1])
    raise ReplayError(f"estimator: expected one of {list(ESTIMATORS)}, found {kind!r}")


def replay(
    bag: str | Path,
    kind: str,
    cfg: dict[str, Any],
    out: str | Path | None = None,
    namespace: str | None = None,
) -> ReplayStats:
    """Run the estimator ``kind`` on ``bag``; write the outputs to ``out`` (default BAG_<kind>)."""
    bag = Path(bag)
    out = Path(out) if out is not None else bag.with_name(f"{bag.name}_{kind.replace('-', '_')}")
    if out.exists():
        raise ReplayError(f"--out {str(out)!r} already exists; expected a new directory")
    t0 = time.perf_counter()
    estimator = make_estimator(kind, cfg)
    pairer = Pairer()
    n_in = n_samples = 0
    try:
        with BagReader(bag) as reader:
            topics = reader.topics()
            ns = namespace or find_namespace(topics)
            wanted = {T.resolve(ns, name): (name, typ) for name, typ in INPUTS.items()}
            for full, (_, typ) in wanted.items():
                if full not in topics:
                    raise ReplayError(f"bag has no topic {full!r} (expected type {typ})")
                if topics[full] != typ:
                    raise ReplayError(f"topic {full!r}: expected type {typ}, found {topics[full]}")
            rotor, tower, command = (T.resolve(ns, n) for n in INPUTS)
            with BagWriter(out) as writer:
                outputs = _Outputs(kind, ns, estimator, writer)
                advance, alarm_records, due = (
                    estimator.advance,
                    outputs.alarm_records,
                    outputs.throttle.due,
                )
                pcount, ecount = pairer.counters, estimator.counters

                def run_block(stamps: np.ndarray, samples: np.ndarray, stepwise: bool) -> None:
                    """Step the estimator over paired samples and write their outputs; the alarm
                    carries the counters the live node had after the sample (see Pairer.add_messages)."""
                    rows, inserts = [], []
                    end = pcount["released"] - len(stamps)
                    th = outputs.throttle
                    # asked only when it can say yes: a new level or fault type, or a period passed
                    last = th.last
                    level, fault = (
                        (last.level, last.fault_type) if last is not None else (None, None)
                    )
                    next_due = th.last_stamp + th.period_ns if th.last_stamp is not None else -1
                    for i, stamp, rs, acc, pc in zip(
                        range(len(stamps)), stamps.tolist(), *samples.T.tolist()
                    ):
                        values, alarm, _ = advance(stamp, rs, acc, pc)
                        rows.append(values)
                        if (
                            stamp >= next_due or alarm.level != level or alarm.fault_type != fault
                        ) and due(stamp, alarm):
                            level, fault, next_due = (
                                alarm.level,
                                alarm.fault_type,
                                stamp + th.period_ns,
                            )
                            counters = {**pcount, **ecount}
                            if stepwise:
                                counters["released"] = end + i + 1
                            inserts.append((i, alarm_records(stamp, alarm, counters)))
                    outputs.write_block(stamps, rows, inserts)

                rotor_joint, pitch_joint = T.ROTOR_JOINT, T.PITCH_JOINT
                c_rotor, c_tower, c_command = (
                    _FixedLayout(True),
                    _FixedLayout(False),
                    _FixedLayout(True),
                )
                singles = (
                    lambda data: _joint_value(data, rotor_joint, 1, c_rotor),
                    lambda data: _imu_nodding(data, c_tower),
                    lambda data: _joint_value(data, pitch_joint, 0, c_command),
                )
                caches = (c_rotor, c_tower, c_command)
                names = [rotor, tower, command]
                for cols, order in reader.column_batches(names):
                    # decode a chunk's messages topic by topic, then pair and step them in log-time order
                    sizes = [len(datas) for _, datas in cols]
                    base = np.cumsum([0] + sizes[:-1])
                    st_cat, va_cat, bad = [], [], []
                    for i, (_, datas) in enumerate(cols):
                        st, va, k, exc = _decode_column(datas, singles[i], caches[i])
                        st_cat.append(st)
                        va_cat.append(va)
                        if exc is not None:
                            bad.append((int(base[i]) + k, i, exc))
                    kinds = np.repeat(np.arange(3, dtype=np.int8), sizes)[order]
                    stamps = np.concatenate(st_cat)[order]
                    values = np.concatenate(va_cat)[order]
                    m = len(order)
                    stop, error = m, None
                    if bad:  # the first bad message in log-time order: everything before it is used
                        where = np.empty(m, np.int64)
                        where[order] = np.arange(m)
                        stop, i, error = min((int(where[c]), i, exc) for c, i, exc in bad)
                    for block in pairer.add_messages(kinds[:stop], stamps[:stop], values[:stop]):
                        run_block(*block)
                        n_samples += len(block[0])
                    n_in += stop
                    if error is not None:
                        n_in += 1
                        raise ReplayError(
                            f"topic {names[i]!r}: message {n_in} is not a valid {INPUTS[list(INPUTS)[i]]}: {error}"
                        ) from None
                rest = pairer.flush()
                if rest:
                    run_block(
                        np.array([r.stamp_ns for r in rest], np.int64),
                        np.array([r[1:] for r in rest], np.float64),
                        False,
                    )
                    n_samples += len(rest)
    except BagError as exc:
        raise ReplayError(str(exc)) from None
    return ReplayStats(
        n_samples,
        n_in,
        outputs.count,
        time.perf_counter() - t0,
        out,
        {**pairer.counters, **estimator.counters},
    )
