"""Pitch actuator with gain and delay faults: theta_applied = d0_T(sigma * theta_cmd), chapter 4.

The gain scales the command deviation (4.3); the delay is the discretized Pade block d0 (3.6)
for the current true delay, built from the same model pieces the estimators use. When the delay
changes, the block's state is carried over. A command that is non-finite or outside the pitch
range [pitch_min, pitch_max] (only a foreign publisher can send one: the controller limits its
own) is replaced by the last accepted command and counted in ``rejected``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hawt_plant_sim.faults import FaultSchedule, delay_schedule, gain_schedule
from hawt_turbine.linear import StateSpace, delay_model, discretize


class FaultInjector:
    """Pitch actuator: gain sigma and delay block d0 driven by the fault schedules."""

    def __init__(
        self,
        gain: FaultSchedule,
        delay: FaultSchedule,
        Ts: float,
        theta_bar: float,
        pitch_range: tuple[float, float] = (-math.inf, math.inf),
    ) -> None:
        self.gain = gain
        self.delay = delay
        self.Ts = Ts
        self.theta_bar = theta_bar
        self.pitch_range = pitch_range
        self.last = theta_bar  # the last accepted command [rad]
        self.rejected = 0
        self.x = np.zeros(2)
        self._blocks: dict[float, StateSpace] = {}

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> FaultInjector:
        """The injector of a scenario (fault schedules, sample time, pitch trim and range)."""
        c = cfg["controller"]
        return cls(
            gain_schedule(cfg),
            delay_schedule(cfg),
            cfg["sample_time"],
            cfg["turbine"]["theta_p"],
            (c["pitch_min"], c["pitch_max"]),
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
        d = self.block(self.delay.at(t))
        y = float(d.C[0] @ self.x + d.D[0, 0] * v)
        self.x = d.A @ self.x + d.B[:, 0] * v
        return self.theta_bar + y
