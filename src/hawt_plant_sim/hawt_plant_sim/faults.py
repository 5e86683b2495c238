"""Fault schedules for the pitch actuator gain sigma and delay T (chapter 4).

``abrupt``: the faulty value from ``start`` on; ``incipient``: a linear drift from the nominal
value at ``start`` to the faulty value at ``start + ramp``, held after; ``intermittent``: the
faulty value inside ``[start, end)`` (repeated every ``period`` seconds when one is given).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class FaultSchedule:
    """The schedule of one actuator parameter (gain [-] or delay [s]) as in the module text."""

    kind: str
    nominal: float
    value: float
    start: float
    ramp: float
    end: float
    period: float | None = None

    @classmethod
    def from_config(cls, fault: dict[str, Any], nominal: float) -> FaultSchedule:
        """The schedule of a scenario's ``faults.gain``/``faults.delay`` section."""
        return cls(
            fault["kind"],
            nominal,
            fault["value"],
            fault["start"],
            fault["ramp"],
            fault["end"],
            fault["period"],
        )

    def at(self, t: float) -> float:
        """The parameter's true value at time t [s]."""
        if self.kind == "none" or t < self.start:
            return self.nominal
        if self.kind == "abrupt":
            return self.value
        if self.kind == "incipient":
            frac = min(1.0, (t - self.start) / self.ramp)
            return self.nominal + frac * (self.value - self.nominal)
        if self.kind == "intermittent":
            tau = t - self.start
            if self.period is not None:
                tau = tau % self.period
            return self.value if tau < self.end - self.start else self.nominal
        raise ValueError(
            f"fault kind: expected one of none/abrupt/incipient/intermittent, found {self.kind!r}"
        )

    def is_faulty(self, t: float) -> bool:
        """Whether the parameter differs from its nominal value at time t [s]."""
        return self.at(t) != self.nominal


def gain_schedule(cfg: dict[str, Any]) -> FaultSchedule:
    """The schedule of the pitch actuator gain sigma (nominal 1)."""
    return FaultSchedule.from_config(cfg["faults"]["gain"], 1.0)


def delay_schedule(cfg: dict[str, Any]) -> FaultSchedule:
    """The schedule of the pitch actuator delay T [s] (nominal: ``actuator.delay``)."""
    return FaultSchedule.from_config(cfg["faults"]["delay"], cfg["actuator"]["delay"])


def dynamics_schedule(cfg: dict[str, Any]) -> FaultSchedule:
    """The schedule of the 2nd-order actuator's dynamics-fault severity (nominal 0, healthy)."""
    return FaultSchedule.from_config(cfg["faults"]["dynamics"], 0.0)
