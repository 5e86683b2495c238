"""Alarm state shared by all detectors and estimators (KF and IMM).

Levels follow diagnostic_msgs/DiagnosticStatus: OK (0) no fault, WARN (1) suspected,
ERROR (2) fault detected.
"""

from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


@dataclass(frozen=True)
class AlarmState:
    level: int = OK
    fault_type: str = "none"  # 'none' | 'pitch_gain' | 'pitch_delay'
    estimate: float = float("nan")  # identified fault parameter (sigma or delay [s])
    onset_time: float | None = None  # sample time [s] when the level first left OK
    message: str = "no fault"
    detector: str = ""

    def key_values(self) -> dict[str, str]:
        return {
            "fault_type": self.fault_type,
            "estimate": f"{self.estimate:.6g}",
            "onset_time": "" if self.onset_time is None else f"{self.onset_time:.3f}",
            "detector": self.detector,
            "level": LEVEL_NAMES[self.level],
        }
