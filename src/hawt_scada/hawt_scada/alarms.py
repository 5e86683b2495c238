"""Alarm logic of the SCADA bridge (plain Python, no ROS, no OPC UA).

One :class:`AlarmCondition` per turbine and alarm source. It takes the latched FDI alarm
(``fdi/<source>/alarm``, parsed by :func:`parse_alarm`) and decides what the operator sees:

* the **published level** (0 OK, 1 WARN, 2 ERROR) and an :class:`AlarmEvent` on every change of
  it, with the OPC UA severity of :data:`SEVERITY` and a message naming the fault, the estimate
  and the onset;
* **chattering suppression** in the spirit of ISA-18.2 (ANSI/ISA-18.2-2016, "chattering alarm":
  one that changes state repeatedly in a short time). A level that changes more than
  ``max_changes`` times within ``window`` seconds of plant time becomes one standing alarm: the
  published level holds the highest level seen and produces no event until the input has kept
  one level for a whole ``window``; each suppressed change is counted (``suppressed``);
* **acknowledgement**: a raised or escalated alarm is unacknowledged until an operator
  acknowledges it. An acknowledgement covers the alarm of one onset up to the level it was given
  at, so a bridge that restarts and reads the latched acknowledgement back (:meth:`restore_ack`)
  shows a standing, acknowledged alarm as acknowledged.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}
# OPC UA severity (1..1000) of each level: the issue's mapping (Part 9's ranges: 1-200 low,
# 401-600 medium, 801-1000 high)
SEVERITY = {OK: 100, WARN: 500, ERROR: 900}
STALE = 3  # diagnostic_msgs/DiagnosticStatus STALE: shown as WARN 'stale'


@dataclass(frozen=True)
class AlarmInput:
    """One FDI alarm message: level, fault type, estimate, onset [s plant time] and stamp [s]."""

    stamp: float
    level: int
    fault_type: str = "none"
    estimate: float = math.nan
    onset_time: float = math.nan
    message: str = ""


@dataclass(frozen=True)
class AlarmEvent:
    """A change of the published level: what the OPC UA event carries."""

    stamp: float
    level: int
    severity: int
    message: str
    fault_type: str
    estimate: float
    onset_time: float


@dataclass(frozen=True)
class Acknowledgement:
    """An operator's acknowledgement of the alarm of one onset, up to ``level``."""

    user: str
    time: float  # wall clock [s since the epoch]
    comment: str
    onset_time: float
    level: int


def _float(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except (TypeError, ValueError):
        return math.nan


def parse_alarm(stamp: float, level: int, values: dict[str, str], message: str = "") -> AlarmInput:
    """An :class:`AlarmInput` from a DiagnosticStatus (level byte, key values, message).

    Anything malformed degrades, never raises: an unknown level byte is WARN (STALE and any other
    value: the bridge cannot vouch for OK), an unparsable estimate or onset is NaN, a non-finite
    stamp is NaN (such an input changes the level but is not counted as chattering)."""
    if level not in LEVEL_NAMES:
        level, fault = WARN, "stale" if level == STALE else "invalid_level"
    else:
        fault = str(values.get("fault_type", "none"))[:200] or "none"
    return AlarmInput(
        stamp=stamp if math.isfinite(stamp) else math.nan,
        level=level,
        fault_type=fault,
        estimate=_float(values.get("estimate")),
        onset_time=_float(values.get("onset_time")),
        message=message[:500],
    )


def event_message(
    turbine: str, source: str, level: int, fault: str, estimate: float, onset: float
) -> str:
    """The event text: turbine, source, level, fault, estimate and onset."""
    if level == OK:
        return f"{turbine}/{source}: OK, no fault"
    est = f"{estimate:.4g}" if math.isfinite(estimate) else "n/a"
    at = f"{onset:.1f} s" if math.isfinite(onset) else "n/a"
    return f"{turbine}/{source}: {LEVEL_NAMES[level]} {fault}, estimate {est}, onset {at}"


@dataclass
class AlarmCondition:
    """The alarm state of one turbine and source, as the SCADA sees it."""

    turbine: str
    source: str
    max_changes: int = 5
    window: float = 60.0
    level: int = OK  # published
    fault_type: str = "none"
    estimate: float = math.nan
    onset_time: float = math.nan
    stamp: float = math.nan  # of the last input
    acked: bool = True  # nothing to acknowledge yet
    ack: Acknowledgement | None = None
    chattering: bool = False
    suppressed: int = 0  # level changes that produced no event
    changes: int = 0  # level changes of the input
    _raw_level: int | None = None
    _transitions: deque[float] = field(default_factory=deque)
    _last_transition: float = -math.inf

    @property
    def severity(self) -> int:
        """OPC UA severity of the published level."""
        return SEVERITY[self.level]

    @property
    def level_name(self) -> str:
        """'OK', 'WARN' or 'ERROR'."""
        return LEVEL_NAMES[self.level]

    def update(self, alarm: AlarmInput) -> AlarmEvent | None:
        """Take one alarm message; the event to emit if the published level changed."""
        t = alarm.stamp
        if math.isfinite(t) and math.isfinite(self.stamp) and t < self.stamp:
            # the plant clock went back (a new run, a replay): forget the chatter history
            self._transitions.clear()
            self._last_transition = -math.inf
            self.chattering = False
        if math.isfinite(t):
            self.stamp = t
        changed = self._raw_level is not None and alarm.level != self._raw_level
        self._raw_level = alarm.level
        if changed:
            self.changes += 1
            if math.isfinite(t):
                self._transitions.append(t)
                self._last_transition = t
        while self._transitions and self._transitions[0] < self.stamp - self.window:
            self._transitions.popleft()
        if not self.chattering and len(self._transitions) > self.max_changes:
            self.chattering = True
        elif self.chattering and math.isfinite(t) and t - self._last_transition >= self.window:
            self.chattering = False
        # a chattering alarm stands at the highest level it reached
        target = max(self.level, alarm.level) if self.chattering else alarm.level
        if alarm.level == target:
            self.fault_type, self.estimate = alarm.fault_type, alarm.estimate
            self.onset_time = alarm.onset_time
        if target == self.level:
            if changed and self.chattering:
                self.suppressed += 1
            return None
        previous, self.level = self.level, target
        if target > previous:
            self.acked = self._covered(self.ack)
        return AlarmEvent(
            stamp=t,
            level=target,
            severity=SEVERITY[target],
            message=event_message(
                self.turbine, self.source, target, self.fault_type, self.estimate, self.onset_time
            ),
            fault_type=self.fault_type,
            estimate=self.estimate,
            onset_time=self.onset_time,
        )

    def _covered(self, ack: Acknowledgement | None) -> bool:
        """Whether ``ack`` covers the standing alarm (same onset, at least its level)."""
        if ack is None or self.level == OK:
            return self.level == OK
        same_onset = ack.onset_time == self.onset_time or (
            math.isnan(ack.onset_time) and math.isnan(self.onset_time)
        )
        return same_onset and ack.level >= self.level

    def acknowledge(self, user: str, when: float, comment: str) -> Acknowledgement | None:
        """An operator's acknowledgement; None if there is nothing to acknowledge."""
        if self.acked:
            return None
        self.ack = Acknowledgement(user, when, comment, self.onset_time, self.level)
        self.acked = True
        return self.ack

    def restore_ack(self, ack: Acknowledgement) -> bool:
        """Take an acknowledgement read back from ROS (a restarted bridge); whether it applies
        to the standing alarm."""
        self.ack = ack
        if not self.acked and self._covered(ack):
            self.acked = True
            return True
        return False
