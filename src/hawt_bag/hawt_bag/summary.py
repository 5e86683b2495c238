"""Summaries and signal extraction from a recorded bag, with the fast CDR decoders of
:mod:`hawt_bag.cdr`: the summary ``hawt launch --record`` prints, series ``hawt report`` reads."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hawt_bag.cdr import (
    decode_diagnostic_status,
    decode_float64,
    decode_imu_linear_acceleration,
    decode_joint_state,
)
from hawt_bag.reader import BagReader

LEVELS = {0: "OK", 1: "WARN", 2: "ERROR"}


def topic_series(bag: str | Path, topic_suffix: str) -> tuple[np.ndarray, np.ndarray]:
    """(log times ns, values) of a scalar topic (JointState first value, Float64, Imu x)."""
    times, values = [], []
    with BagReader(bag) as r:
        names = [t for t in r.topics() if t.endswith(topic_suffix)]
        if not names:
            return np.array([], dtype=np.int64), np.array([])
        for _topic, msgtype, t, data in r.messages(names[:1]):
            if msgtype == "sensor_msgs/msg/JointState":
                _, _, pos, vel, _ = decode_joint_state(data)
                values.append((vel or pos)[0])
            elif msgtype == "sensor_msgs/msg/Imu":
                values.append(decode_imu_linear_acceleration(data)[1][0])
            else:
                values.append(decode_float64(data))
            times.append(t)
    return np.array(times, dtype=np.int64), np.array(values)


def bag_summary(bag: str | Path) -> dict[str, Any]:
    """Message counts, the rotor speed range, the alarm changes and final estimates of a bag."""
    counts: dict[str, int] = {}
    omega: list[float] = []
    alarms: list[str] = []
    last_level: dict[str, int] = {}
    final: dict[str, tuple[int, float]] = {}
    with BagReader(bag) as r:
        for topic, _msgtype, t, data in r.messages():
            counts[topic] = counts.get(topic, 0) + 1
            if topic.endswith("measurements/rotor_speed"):
                omega.append(decode_joint_state(data)[3][0])
            elif "/fdi/" in topic and (
                topic.endswith("/pitch_gain") or topic.endswith("/pitch_delay")
            ):
                final[topic] = (t, decode_float64(data))
            elif topic.endswith("/alarm"):
                level, kv = decode_diagnostic_status(data)
                if last_level.get(topic) != level:
                    last_level[topic] = level
                    if level > 0 or topic in last_level:
                        alarms.append(
                            f"{topic}: {LEVELS.get(level, level)} at t = {t / 1e9:.1f} s"
                            f" ({kv.get('fault_type', '')}, estimate {kv.get('estimate', '')},"
                            f" onset {kv.get('onset_time', '')})"
                        )
    identified = [
        f"identified: {topic} = {v:.4f} at t = {t / 1e9:.1f} s"
        for topic, (t, v) in sorted(final.items())
    ]
    return {
        "counts": dict(sorted(counts.items())),
        "rotor_speed": (min(omega), max(omega)) if omega else None,
        "alarms": alarms + identified,
    }
