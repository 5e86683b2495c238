"""Alarm state shared by all detectors and estimators (KF and IMM).

Levels follow diagnostic_msgs/DiagnosticStatus: OK (0) no fault, WARN (1) suspected,
ERROR (2) fault detected.
"""

from __future__ import annotations

from typing import NamedTuple

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


class AlarmState(NamedTuple):
    """One detector output per sample (immutable; a NamedTuple because every sample builds one:
    a frozen dataclass costs 2 us per construction, this 0.3 us)."""

    level: int = OK
    fault_type: str = "none"  # 'none' | 'pitch_gain' | 'pitch_delay' | 'input_invalid' | ...
    # 'estimator_reset' | 'input_gap' | 'not_observable' (the estimator cannot see: guard)
    estimate: float = float("nan")  # identified fault parameter (sigma or delay [s])
    onset_time: float | None = None  # sample time [s] when the level first left OK
    message: str = "no fault"
    detector: str = ""
    details: tuple[tuple[str, str], ...] = ()  # further key values (the diagnosis's evidence)

    def key_values(self, counters: dict[str, int] | None = None) -> dict[str, str]:
        """The DiagnosticStatus key-values: the alarm's fields and details, then the input
        counters."""
        values = {
            "fault_type": self.fault_type,
            "estimate": f"{self.estimate:.6g}",
            "onset_time": "" if self.onset_time is None else f"{self.onset_time:.3f}",
            "detector": self.detector,
            "level": LEVEL_NAMES[self.level],
            **dict(self.details),
        }
        for key, v in (counters or {}).items():
            values[key] = str(v)
        return values


class AlarmThrottle:
    """When to publish the alarm: on every change of level or fault type, else once per period."""

    def __init__(self, period_ns: int = 1_000_000_000) -> None:
        self.period_ns = period_ns
        self.last: AlarmState | None = None
        self.last_stamp: int | None = None

    def due(self, stamp_ns: int, alarm: AlarmState) -> bool:
        """Whether to publish ``alarm`` at ``stamp_ns``; if so, it becomes the last published."""
        changed = self.last is None or (alarm.level, alarm.fault_type) != (
            self.last.level,
            self.last.fault_type,
        )
        if changed or self.last_stamp is None or stamp_ns - self.last_stamp >= self.period_ns:
            self.last, self.last_stamp = alarm, stamp_ns
            return True
        return False
