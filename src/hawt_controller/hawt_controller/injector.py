"""Pitch actuator with gain and delay faults: theta_applied = d0_T(sigma * theta_cmd), chapter 4.

The gain scales the command deviation (4.3); the delay is the discretized Pade block d0 (3.6)
for the current true delay, built from the same model pieces the estimators use. When the delay
changes, the block's state is carried over.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from hawt_plant_sim.faults import FaultSchedule, delay_schedule, gain_schedule
from hawt_plant_sim.model import StateSpace, delay_model, discretize


class FaultInjector:
    """Pitch actuator: gain sigma and delay block d0 driven by the fault schedules."""

    def __init__(
        self, gain: FaultSchedule, delay: FaultSchedule, Ts: float, theta_bar: float
    ) -> None:
        self.gain = gain
        self.delay = delay
        self.Ts = Ts
        self.theta_bar = theta_bar
        self.x = np.zeros(2)
        self._blocks: dict[float, StateSpace] = {}

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> FaultInjector:
        """The injector of a scenario (its fault schedules, sample time and pitch trim)."""
        return cls(
            gain_schedule(cfg), delay_schedule(cfg), cfg["sample_time"], cfg["turbine"]["theta_p"]
        )

    def block(self, delay: float) -> StateSpace:
        """The ZOH-discretized delay block d0 for ``delay`` [s] (cached)."""
        blk = self._blocks.get(delay)
        if blk is None:
            blk = discretize(delay_model(delay), self.Ts)
            if len(self._blocks) > 64:  # an incipient drift visits many delays
                self._blocks.clear()
            self._blocks[delay] = blk
        return blk

    def step(self, k: int, theta_command: float) -> float:
        """Applied pitch theta(k) [rad] for the command theta_cmd(k) [rad] at sample k."""
        t = k * self.Ts
        v = self.gain.at(t) * (theta_command - self.theta_bar)
        d = self.block(self.delay.at(t))
        y = float(d.C[0] @ self.x + d.D[0, 0] * v)
        self.x = d.A @ self.x + d.B[:, 0] * v
        return self.theta_bar + y
