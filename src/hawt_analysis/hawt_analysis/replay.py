"""Replay a recorded bag through an estimator, as fast as possible, without DDS.

Reads the measurement and command topics of one turbine namespace in log-time order, pairs
them by stamp with the same :class:`~hawt_fdi_common.pairing.Pairer` the live node uses, steps the
estimator with :func:`hawt_fdi_common.run.run_estimator` (the same ``advance()`` the live node
calls), and writes the outputs (same topic names and types as the live node, log time = sample
time) to a new bag. Given the same input messages and scenario, the estimates and alarms are
bit-for-bit those the live node published. The CDR work is :mod:`hawt_bag.cdr_batch`'s.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from hawt_bag.cdr import encode_diagnostic_array
from hawt_bag.cdr_batch import (
    FieldReader,
    decode_column,
    encode_float64_multi_array_rows,
    encode_float64_rows,
    imu_nodding,
    joint_state_field,
)
from hawt_common.errors import HawtError
from hawt_fdi_common.alarm import AlarmState, AlarmThrottle
from hawt_fdi_common.estimator import Estimator
from hawt_fdi_common.inputs import CORE_INPUTS, Input, by_topic
from hawt_fdi_common.pairing import Pairer
from hawt_fdi_common.registry import EstimatorKind
from hawt_fdi_common.run import EstimatorRun, SampleHook, run_estimator

from hawt_bag import BagError, BagReader, BagWriter
from hawt_common import topics as T
from hawt_fdi_common import registry

Records = tuple[tuple[str, bytes], ...]


class ReplayError(HawtError, ValueError):
    """A bag cannot be replayed: missing topics, wrong types or unreadable data."""


@dataclass
class ReplayStats:
    """What a replay did: samples, messages read and written, wall time, output bag, counters."""

    samples: int
    input_messages: int
    output_messages: int
    wall_s: float
    out: Path
    counters: dict[str, int]

    @property
    def samples_per_s(self) -> float:
        """Replay throughput."""
        return self.samples / self.wall_s if self.wall_s > 0 else 0.0


def estimator_kind(kind: str) -> EstimatorKind:
    """The registered record of ``kind`` (:mod:`hawt_fdi_common.registry`)."""
    try:
        return registry.get(kind)
    except registry.RegistryError as exc:
        raise ReplayError(str(exc)) from None


def find_namespace(topics: dict[str, str]) -> str:
    """The turbine namespace of a bag's topics (the one with a rotor speed topic)."""
    suffix = "/" + T.ROTOR_SPEED.name
    found = sorted(t[: -len(suffix)] for t in topics if t.endswith(suffix))
    if not found:
        raise ReplayError(f"bag has no '*/{T.ROTOR_SPEED.name}' topic; found {sorted(topics)}")
    if len(found) > 1:
        raise ReplayError(f"bag holds several turbines {found}; choose one with --namespace")
    return found[0] or "/"


def encode_alarm(stamp: int, name: str, alarm: AlarmState, counters: dict[str, int]) -> bytes:
    """Without rclpy, the DiagnosticArray of ``hawt_fdi_common.estimator_node.alarm_message`` (one
    DiagnosticStatus, the alarm's key values then the counters, empty frame_id, hardware_id the
    turbine) in CDR, byte for byte what rclpy serializes (checked by test/test_replay.py)."""
    return encode_diagnostic_array(
        stamp, alarm.level, name, alarm.message, alarm.key_values(counters), name.rpartition("/")[0]
    )


def _output_topics(
    kind: EstimatorKind, ns: str, estimator: Estimator
) -> tuple[list, list, str, str]:
    """(scalars [(topic, key)], arrays [(topic, keys, labels)], alarm topic, status name) of the
    live node of ``kind``: its registered layout."""
    lay = kind.layout(estimator)
    scalars = [(T.resolve(ns, t.name), key) for key, t in lay.scalars.items()]
    arrays = [(T.resolve(ns, lay.array.name), list(lay.array_keys), list(lay.array_labels))]
    status = f"{ns.strip('/')}/{kind.node_name}"
    return scalars, arrays, T.resolve(ns, kind.alarm.name), status


class _Outputs:
    """Encodes an estimator's outputs to the live node's topics, a block of samples at a time."""

    def __init__(
        self, kind: EstimatorKind, ns: str, estimator: Estimator, writer: BagWriter
    ) -> None:
        self.writer = writer
        col = {key: i for i, key in enumerate(estimator.output_keys)}
        scalars, arrays, self.alarm, self.status_name = _output_topics(kind, ns, estimator)
        for name, _ in scalars:
            writer.add_topic(name, "std_msgs/msg/Float64", "stream")
        self._scalar_cols = [col[key] for _, key in scalars]
        self._arrays = []
        for name, keys, labels in arrays:
            writer.add_topic(name, "std_msgs/msg/Float64MultiArray", "stream")
            dims = [(",".join(labels), len(keys), len(keys))]
            self._arrays.append(([col[key] for key in keys], dims))
        writer.add_topic(self.alarm, "diagnostic_msgs/msg/DiagnosticArray", "state")
        writer.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "diagnostics")
        self._names = [name for name, _ in scalars] + [a[0] for a in arrays]
        self.throttle = AlarmThrottle()
        self.count = 0

    def encode(self, rows: np.ndarray) -> list[np.ndarray]:
        """The payloads of every output topic (Float64, then Float64MultiArray), a row per
        sample."""
        out = [encode_float64_rows(rows[:, c]) for c in self._scalar_cols]
        out += [encode_float64_multi_array_rows(rows[:, cols], dims) for cols, dims in self._arrays]
        return out

    def alarm_hook(
        self, n: int, stepwise: bool, pcount: dict[str, int], ecount: dict[str, int]
    ) -> tuple[SampleHook, list[tuple[int, Records]]]:
        """The ``on_sample`` hook of a block of ``n`` samples: it records the alarm (and
        /diagnostics) of each sample whose alarm is due, with the counters the live node had
        after the sample (see Pairer.add_messages), and the list it appends them to."""
        inserts: list[tuple[int, Records]] = []
        th, due = self.throttle, self.throttle.due
        end = pcount["released"] - n
        # asked only when it can say yes: a new level or fault type, or a period passed
        last = th.last
        level, fault = (last.level, last.fault_type) if last is not None else (None, None)
        next_due = th.last_stamp + th.period_ns if th.last_stamp is not None else -1

        def on_sample(i: int, stamp: int, _v: tuple, alarm: AlarmState, _ok: bool) -> None:
            nonlocal level, fault, next_due
            if (stamp >= next_due or alarm.level != level or alarm.fault_type != fault) and due(
                stamp, alarm
            ):
                level, fault, next_due = alarm.level, alarm.fault_type, stamp + th.period_ns
                counters = {**pcount, **ecount}
                if stepwise:
                    counters["released"] = end + i + 1
                data = encode_alarm(stamp, self.status_name, alarm, counters)
                inserts.append((i, ((self.alarm, data), ("/diagnostics", data))))

        return on_sample, inserts

    def write_block(self, run: EstimatorRun, inserts: list[tuple[int, Records]]) -> None:
        """Write a block of samples' outputs, the alarm records after their samples."""
        if len(run.stamps_ns):
            self.writer.write_rows(self._names, run.stamps_ns, self.encode(run.values), inserts)
            self.count += len(self._names) * len(run.stamps_ns) + 2 * len(inserts)


class _Inputs:
    """The paired samples of a bag's input topics, decoded a chunk at a time: the estimator's
    ``inputs`` (:mod:`hawt_fdi_common.inputs`), an optional one the bag lacks NaN throughout."""

    def __init__(
        self, reader: BagReader, ns: str, inputs: tuple[Input, ...] = CORE_INPUTS
    ) -> None:
        topics = reader.topics()
        self.width = len(inputs)
        self.used: list[int] = []  # the estimator's column of each of the pairer's fields
        self.names: list[str] = []
        self.types: list[str] = []
        # per topic, per input on it: (pairer field, the decoder of one message, its reader)
        self.columns: list[list[tuple[int, Callable[[bytes], tuple[int, float]], FieldReader]]]
        self.columns = []
        for topic, group in by_topic(inputs):
            full = T.resolve(ns, topic.name)
            if full not in topics:
                if any(i.required for i in group):
                    raise ReplayError(f"bag has no topic {full!r} (expected type {topic.type})")
                continue
            if topics[full] != topic.type:
                raise ReplayError(f"topic {full!r}: expected type {topic.type}, found "
                                  f"{topics[full]}")  # fmt: skip
            self.names.append(full)
            self.types.append(topic.type)
            self.columns.append([(len(self.used) + j, *_decoder(i)) for j, i in enumerate(group)])
            self.used += [inputs.index(i) for i in group]
        self.reader = reader
        self.count = 0

    @property
    def fields(self) -> int:
        """How many inputs the pairer pairs (the bag's)."""
        return len(self.used)

    def blocks(self, pairer: Pairer) -> Iterator[tuple[np.ndarray, np.ndarray, bool]]:
        """What ``pairer.add_messages`` yields over the bag, then the flushed rest: (stamps,
        samples, stepwise), samples with one column per input; a message that does not decode
        ends it with a :class:`ReplayError` (everything before it in log-time order is used)."""
        for cols, order in self.reader.column_batches(self.names):
            kinds, stamps, values, stop, error = self._decode(cols, order)
            for st, samples, stepwise in pairer.add_messages(
                kinds[:stop], stamps[:stop], values[:stop]
            ):
                yield st, self._widen(samples), stepwise
            self.count += self._messages
            if error is not None:
                self.count += 1
                i, exc = error
                raise ReplayError(
                    f"topic {self.names[i]!r}: message {self.count} is not a valid "
                    f"{self.types[i]}: {exc}"
                ) from None
        rest = pairer.flush()
        if rest:
            stamps = np.array([r[0] for r in rest], np.int64)
            yield stamps, self._widen(np.array([r[1:] for r in rest], np.float64)), False

    def _widen(self, samples: np.ndarray) -> np.ndarray:
        """The pairer's samples with a column per input, NaN for those the bag lacks."""
        if len(self.used) == self.width:
            return samples
        out = np.full((len(samples), self.width), np.nan)
        out[:, self.used] = samples
        return out

    def _decode(
        self, cols: list[tuple[np.ndarray, list[bytes]]], order: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, tuple[int, Exception] | None]:
        """A chunk's messages decoded topic by topic, in log-time order, each message giving its
        inputs one after the other: (pairer fields, stamps, values, how many of them come before
        the first bad message, (its topic, the error) or None). Sets ``_messages``, the number
        of messages before the bad one."""
        sizes = [len(datas) for _, datas in cols]
        m, width = sum(sizes), max((len(c) for c in self.columns), default=1)
        base = np.cumsum([0] + sizes[:-1])
        kinds = np.full((m, width), -1, np.int8)
        stamps = np.zeros(m, np.int64)
        values = np.zeros((m, width), np.float64)
        bad = []
        for i, ((_, datas), entries) in enumerate(zip(cols, self.columns)):
            rows = slice(int(base[i]), int(base[i]) + sizes[i])
            for j, (field, single, reader) in enumerate(entries):
                st, va, k, exc = decode_column(datas, single, reader)
                stamps[rows], values[rows, j], kinds[rows, j] = st, va, field
                if exc is not None:
                    bad.append((int(base[i]) + k, i, exc))
        stop, error = m, None
        if bad:  # the first bad message in log-time order
            where = np.empty(m, np.int64)
            where[order] = np.arange(m)
            stop, i, exc = min((int(where[c]), i, exc) for c, i, exc in bad)
            error = (i, exc)
        self._messages = stop
        kinds, values = kinds[order], values[order]
        keep = kinds >= 0
        n_before = int(keep[:stop].sum())
        stamps = np.broadcast_to(stamps[order][:, None], kinds.shape)
        return kinds[keep], stamps[keep], values[keep], n_before, error


def _decoder(inp: Input) -> tuple[Callable[[bytes], tuple[int, float]], FieldReader]:
    """The decoder of ``inp`` from one message of its topic, and the reader it learns."""
    if inp.joint is None:
        reader = FieldReader(False)
        return (lambda data: imu_nodding(data, reader, T.TOWER_FRAME)), reader
    reader = FieldReader(True)
    joint, field, absent = inp.joint, inp.field, inp.absent
    return (lambda data: joint_state_field(data, joint, field, reader, absent)), reader


def bag_samples(
    bag: str | Path, cfg: dict[str, Any], namespace: str | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The paired input samples of a bag, as the estimators see them in :func:`replay`: blocks of
    (stamps_ns, rows of absolute rotor speed, nodding acceleration, pitch command)."""
    pairer = Pairer.from_config(cfg)
    try:
        with BagReader(bag) as reader:
            inputs = _Inputs(reader, namespace or find_namespace(reader.topics()))
            return [(stamps, samples) for stamps, samples, _ in inputs.blocks(pairer)]
    except BagError as exc:
        raise ReplayError(str(exc)) from None


def replay(
    bag: str | Path,
    kind: str,
    cfg: dict[str, Any],
    out: str | Path | None = None,
    namespace: str | None = None,
) -> ReplayStats:
    """Run the estimator ``kind`` on ``bag``; write the outputs to ``out`` (default BAG_<kind>)."""
    record = estimator_kind(kind)
    bag = Path(bag)
    out = Path(out) if out is not None else bag.with_name(f"{bag.name}_{kind}")
    if out.exists():
        raise ReplayError(f"--out {str(out)!r} already exists; expected a new directory")
    t0 = time.perf_counter()
    estimator = record.make_estimator(cfg)
    n_samples = 0
    try:
        with BagReader(bag) as reader:
            ns = namespace or find_namespace(reader.topics())
            inputs = _Inputs(reader, ns, record.inputs)
            # the live node pairs every input; a bag without an optional one pairs the others
            pairer = Pairer.from_config(cfg, inputs.fields)
            with BagWriter(out) as writer:
                outputs = _Outputs(record, ns, estimator, writer)
                for stamps, samples, stepwise in inputs.blocks(pairer):
                    hook, inserts = outputs.alarm_hook(
                        len(stamps), stepwise, pairer.counters, estimator.counters
                    )
                    run = run_estimator(estimator, ((stamps, samples),), hook)
                    outputs.write_block(run, inserts)
                    n_samples += len(stamps)
    except BagError as exc:
        raise ReplayError(str(exc)) from None
    counters = {**pairer.counters, **estimator.counters}
    wall = time.perf_counter() - t0
    return ReplayStats(n_samples, inputs.count, outputs.count, wall, out, counters)
