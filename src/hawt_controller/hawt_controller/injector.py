"""Pitch actuator with gain, delay and dynamics faults: theta_applied = act_T(sigma theta_cmd).

The gain scales the command deviation (4.3); the actuator (:mod:`hawt_plant_sim.actuator`,
``actuator.model``) is the thesis's Pade block d0 (3.6), an exact transport delay or a hydraulic
2nd-order actuator, driven with the current true delay and dynamics-fault severity. A command
that is non-finite or outside the pitch range [pitch_min, pitch_max] (only a foreign publisher
can send one: the controller limits its own) is replaced by the last accepted command and
counted in ``rejected``.
"""

from __future__ import annotations

import math
from typing import Any

from hawt_plant_sim.actuator import Actuator, PadeActuator, make_actuator
from hawt_plant_sim.faults import FaultSchedule, delay_schedule, dynamics_schedule, gain_schedule
from hawt_plant_sim.plant import pitch_trim


class FaultInjector:
    """Pitch actuator: gain sigma and delay block d0 driven by the fault schedules."""

    def __init__(
        self,
        gain: FaultSchedule,
        delay: FaultSchedule,
        Ts: float,
        theta_bar: float,
        pitch_range: tuple[float, float] = (-math.inf, math.inf),
        actuator: Actuator | None = None,
        dynamics: FaultSchedule | None = None,
    ) -> None:
        self.gain = gain
        self.delay = delay
        self.Ts = Ts
        self.theta_bar = theta_bar
        self.pitch_range = pitch_range
        self.last = theta_bar  # the last accepted command [rad]
        self.rejected = 0
        self.actuator: Actuator = actuator or PadeActuator(Ts)
        self.dynamics = dynamics or FaultSchedule("none", 0.0, 1.0, 0.0, 1.0, 0.0)

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> FaultInjector:
        """The injector of a scenario (fault schedules, sample time, pitch trim and range)."""
        c = cfg["controller"]
        return cls(
            gain_schedule(cfg),
            delay_schedule(cfg),
            cfg["sample_time"],
            pitch_trim(cfg),  # turbine.theta_p, or the nonlinear plant's initial steady pitch
            (c["pitch_min"], c["pitch_max"]),
            make_actuator(cfg),
            dynamics_schedule(cfg),
        )

    def step(self, k: int, theta_command: float) -> float:
        """Applied pitch theta(k) [rad] for the command theta_cmd(k) [rad] at sample k.

        A non-finite or out-of-range command holds the last accepted one (counted).
        """
        lo, hi = self.pitch_range
        if not (math.isfinite(theta_command) and lo <= theta_command <= hi):
            self.rejected += 1
            theta_command = self.last
        self.last = theta_command
        t = k * self.Ts
        v = self.gain.at(t) * (theta_command - self.theta_bar)
        return self.theta_bar + self.actuator.step(v, self.delay.at(t), self.dynamics.at(t))
