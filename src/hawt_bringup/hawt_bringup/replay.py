"""Replay a recorded bag through an estimator core, as fast as possible, without DDS.

Reads the measurement and command topics of one turbine namespace in log-time order, pairs
them by stamp with the same :class:`~hawt_fdi_kf.pairing.Pairer` the live node uses, steps the
same estimator core, and writes the outputs (same topic names and types as the live node, log
time = sample time) to a new bag. Given the same input messages and scenario, the estimates are
bit-for-bit those the live node published.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hawt_fdi_kf.alarm import AlarmThrottle
from hawt_fdi_kf.pairing import Pairer

from hawt_bringup.bag import BagError, BagReader, BagWriter
from hawt_bringup.cdr import (
    CdrError,
    decode_imu_linear_acceleration,
    decode_joint_state,
    encode_float64,
    encode_float64_multi_array,
)
from hawt_plant_sim import topics as T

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
    """Encodes an estimator's outputs to the live node's topics."""

    def __init__(self, kind: str, ns: str, estimator: Any, writer: BagWriter) -> None:
        self.writer = writer
        self.ns = ns
        if kind == "kf":
            from hawt_fdi_kf.kf_node import INNOVATION_KEYS, SCALARS
            from hawt_fdi_kf.topics import KF_ALARM, KF_INNOVATION

            self.scalars = [(T.resolve(ns, t), key) for key, t in SCALARS.items()]
            self.arrays = [(T.resolve(ns, KF_INNOVATION), list(INNOVATION_KEYS), ["rotor_speed", "acc_nodding"])]
            self.alarm = T.resolve(ns, KF_ALARM)
            self.status_name = f"{ns.strip('/')}/kf_estimator"
        else:
            from hawt_fdi_imm.topics import imm_topics

            k = kind.split("-")[1]
            tp = imm_topics(k)
            est_key = "pitch_gain" if k == "gain" else "pitch_delay"
            self.scalars = [(T.resolve(ns, tp["estimate"]), est_key), (T.resolve(ns, tp["wind"]), "wind_speed")]
            n = len(estimator.mode_names)
            self.arrays = [(T.resolve(ns, tp["probabilities"]), [f"p_{j}" for j in range(n)], list(estimator.mode_names))]
            self.alarm = T.resolve(ns, tp["alarm"])
            self.status_name = f"{ns.strip('/')}/imm_{k}"
        for name, _ in self.scalars:
            writer.add_topic(name, "std_msgs/msg/Float64", "stream")
        for name, _, _ in self.arrays:
            writer.add_topic(name, "std_msgs/msg/Float64MultiArray", "stream")
        writer.add_topic(self.alarm, "diagnostic_msgs/msg/DiagnosticArray", "state")
        writer.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "diagnostics")
        self.throttle = AlarmThrottle()
        self.count = 0

    def write(self, out: Any, counters: dict[str, int]) -> None:
        t = out.stamp_ns
        w = self.writer.write
        for name, key in self.scalars:
            w(name, t, encode_float64(out.values[key]))
        for name, keys, labels in self.arrays:
            n = len(keys)
            w(name, t, encode_float64_multi_array([out.values[k] for k in keys], [(",".join(labels), n, n)]))
        self.count += len(self.scalars) + len(self.arrays)
        if self.throttle.due(t, out.alarm):
            data = alarm_cdr(t, self.status_name, out.alarm, counters)
            w(self.alarm, t, data)
            w("/diagnostics", t, data)
            self.count += 2


def alarm_cdr(stamp: int, name: str, alarm: Any, counters: dict[str, int]) -> bytes:
    """The live node's alarm DiagnosticArray, serialized as rclpy does."""
    from hawt_fdi_kf.fdi_node import alarm_message
    from rclpy.serialization import serialize_message

    return bytes(serialize_message(alarm_message(stamp, name, alarm, counters)))


def make_estimator(kind: str, cfg: dict[str, Any]) -> Any:
    if kind == "kf":
        from hawt_fdi_kf.estimator import KFEstimator

        return KFEstimator.from_config(cfg)
    if kind in ("imm-gain", "imm-delay"):
        from hawt_fdi_imm.estimator import IMMEstimator

        return IMMEstimator.from_config(cfg, kind.split("-")[1])
    raise ReplayError(f"estimator: expected one of {list(ESTIMATORS)}, found {kind!r}")


def replay(bag: str | Path, kind: str, cfg: dict[str, Any], out: str | Path | None = None, namespace: str | None = None) -> ReplayStats:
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
                for topic, _typ, _t, data in reader.messages(list(wanted)):
                    n_in += 1
                    try:
                        if topic == rotor:
                            stamp, names, _p, vel, _e = decode_joint_state(data)
                            value = vel[names.index(T.ROTOR_JOINT)] if T.ROTOR_JOINT in names and len(vel) > names.index(T.ROTOR_JOINT) else float("nan")
                            ready = pairer.add_rotor_speed(stamp, value)
                        elif topic == tower:
                            stamp, acc = decode_imu_linear_acceleration(data)
                            ready = pairer.add_tower_acceleration(stamp, acc[0])
                        else:
                            stamp, names, pos, _v, _e = decode_joint_state(data)
                            value = pos[names.index(T.PITCH_JOINT)] if T.PITCH_JOINT in names and len(pos) > names.index(T.PITCH_JOINT) else float("nan")
                            ready = pairer.add_pitch_command(stamp, value)
                    except CdrError as exc:
                        raise ReplayError(f"topic {topic!r}: message {n_in} is not a valid {_typ}: {exc}") from None
                    for sample in ready:
                        o = estimator.step(sample)
                        outputs.write(o, {**pairer.counters, **estimator.counters})
                        n_samples += 1
                for sample in pairer.flush():
                    o = estimator.step(sample)
                    outputs.write(o, {**pairer.counters, **estimator.counters})
                    n_samples += 1
    except BagError as exc:
        raise ReplayError(str(exc)) from None
    return ReplayStats(n_samples, n_in, outputs.count, time.perf_counter() - t0, out, {**pairer.counters, **estimator.counters})
