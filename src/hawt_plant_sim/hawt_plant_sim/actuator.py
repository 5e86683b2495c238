"""The physical pitch actuator of the simulated turbine (``actuator.model``): simulator only.

The fault injector drives one of these with the gain-scaled command deviation v(k) = sigma
(theta_cmd(k) - theta_bar), held over the sample (ZOH), and publishes one applied pitch per
sample. What the actuator does inside the sample is integrated at a fine step h = Ts /
``actuator.substeps``; the published value is the mean of the actuator's output over the sample
interval [k Ts, (k+1) Ts), the held input that carries the same pitch-time area into the plant.

* ``pade``: the thesis's model, the second-order Pade block d0 (3.6) of the current delay,
  ZOH-discretized at Ts and sampled (the estimators' own model; bit for bit today's actuator).
* ``transport``: an exact transport delay T. For T = l Ts + m (0 <= m < Ts) the output over the
  sample is v(k-l-1) during the first m seconds and v(k-l) after; for a whole number of samples
  it is exactly v(k-l).
* ``second_order``: the hydraulic pitch actuator of the wind-turbine FTC benchmark (Odgaard,
  Stoustrup & Kinnaert 2013), theta'' = wn^2 (v(t - T) - theta) - 2 zeta wn theta', behind the
  transport delay T, with the pitch rate limited to ``actuator.rate_limit``. The benchmark's
  dynamics faults move (wn, zeta) towards a pressure drop (5.73 rad/s, 0.45) or air in the oil
  (3.42 rad/s, 0.9): (wn^2, 2 zeta wn) are interpolated linearly with the fault's severity, as
  the benchmark interpolates them with the oil's pressure or air content.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from hawt_turbine.linear import StateSpace, delay_model, discretize

ACTUATOR_MODELS = ("pade", "transport", "second_order")
NOMINAL_DYNAMICS = (11.11, 0.6)  # wn [rad/s], zeta [-] of the benchmark's healthy actuator
DYNAMICS_FAULTS = {"pressure_drop": (5.73, 0.45), "air_in_oil": (3.42, 0.9)}


class Actuator(Protocol):
    """One sample of a pitch actuator: held input deviation in, applied pitch deviation out."""

    def step(self, v: float, delay: float, severity: float) -> float:
        """Mean applied pitch deviation [rad] over the sample for the held input ``v`` [rad],
        the true delay ``delay`` [s] and the dynamics fault's severity in [0, 1]."""
        ...


class PadeActuator:
    """The discretized Pade block d0 of the current delay (3.6); its state carries over when
    the delay changes."""

    def __init__(self, Ts: float) -> None:
        self.Ts = Ts
        self.x = np.zeros(2)
        self._blocks: dict[float, StateSpace] = {}

    def block(self, delay: float) -> StateSpace:
        """The ZOH-discretized delay block d0 for ``delay`` [s] (cached)."""
        blk = self._blocks.get(delay)
        if blk is None:
            blk = discretize(delay_model(delay), self.Ts)
            if len(self._blocks) > 64:  # an incipient drift visits many delays
                self._blocks.clear()
            self._blocks[delay] = blk
        return blk

    def step(self, v: float, delay: float, severity: float = 0.0) -> float:
        """Sampled output of d0 (the thesis's convention: the sample is held, not averaged)."""
        d = self.block(delay)
        y = float(d.C[0] @ self.x + d.D[0, 0] * v)
        self.x = d.A @ self.x + d.B[:, 0] * v
        return y


class DelayLine:
    """The held input v(t - T) on the fine grid: a history of held samples, read back exactly."""

    def __init__(self, Ts: float, max_delay: float) -> None:
        self.Ts = Ts
        self.k = -1
        self.history: deque[float] = deque([0.0], maxlen=int(math.ceil(max_delay / Ts)) + 3)

    def push(self, v: float) -> None:
        """Start sample k+1 with the held input ``v``."""
        self.history.append(v)
        self.k += 1

    def at(self, tau: float, delay: float) -> float:
        """v(k Ts + tau - delay) for tau in [0, Ts): the held sample whose interval contains it."""
        back = max(0, math.ceil((delay - tau) / self.Ts - 1e-9))  # samples before the current
        return self.history[-1 - min(back, len(self.history) - 1)]


class TransportActuator:
    """An exact transport delay: the output over the sample is the mean of v(t - T)."""

    def __init__(self, Ts: float, max_delay: float) -> None:
        self.Ts = Ts
        self.line = DelayLine(Ts, max_delay)

    def step(self, v: float, delay: float, severity: float = 0.0) -> float:
        """(m v(k-l-1) + (Ts - m) v(k-l)) / Ts for T = l Ts + m."""
        self.line.push(v)
        l_whole = int(math.floor(delay / self.Ts + 1e-9))
        m = delay - l_whole * self.Ts
        if m < 1e-9 * self.Ts:
            return self.line.at(0.0, l_whole * self.Ts)
        early = self.line.at(0.0, delay)  # v(k-l-1), during the first m seconds
        late = self.line.at(m, delay)  # v(k-l), for the rest
        return (m * early + (self.Ts - m) * late) / self.Ts


@dataclass(frozen=True)
class Dynamics:
    """wn [rad/s] and zeta [-] of a second-order actuator."""

    wn: float
    zeta: float

    @classmethod
    def faulty(cls, healthy: Dynamics, fault: str, severity: float) -> Dynamics:
        """(wn^2, 2 zeta wn) moved linearly by ``severity`` in [0, 1] towards the fault's."""
        if severity <= 0.0:
            return healthy
        wf, zf = DYNAMICS_FAULTS[fault]
        w2 = healthy.wn**2 + severity * (wf**2 - healthy.wn**2)
        c = 2 * healthy.zeta * healthy.wn + severity * (2 * zf * wf - 2 * healthy.zeta * healthy.wn)
        wn = math.sqrt(w2)
        return cls(wn, c / (2.0 * wn))


class SecondOrderActuator:
    """theta'' = wn^2 (v(t - T) - theta) - 2 zeta wn theta', |theta'| <= rate limit.

    Semi-implicit Euler at the fine step h (the rate after its limit, then the angle), which is
    stable for wn h < 2 and first-order accurate; h = Ts / 20 gives wn h = 0.06 at 11.11 rad/s.
    """

    def __init__(
        self,
        Ts: float,
        substeps: int,
        max_delay: float,
        healthy: Dynamics,
        fault: str,
        rate_limit: float,
    ) -> None:
        self.Ts, self.n, self.h = Ts, substeps, Ts / substeps
        self.line = DelayLine(Ts, max_delay)
        self.healthy, self.fault, self.rate_limit = healthy, fault, rate_limit
        self.theta = 0.0
        self.rate = 0.0

    def step(self, v: float, delay: float, severity: float = 0.0) -> float:
        """Mean of theta over the sample (trapezoid on the fine grid)."""
        self.line.push(v)
        dyn = Dynamics.faulty(self.healthy, self.fault, severity)
        w2, c = dyn.wn**2, 2.0 * dyn.zeta * dyn.wn
        total = 0.5 * self.theta
        for i in range(self.n):
            u = self.line.at(i * self.h, delay)
            acc = w2 * (u - self.theta) - c * self.rate
            self.rate = min(max(self.rate + self.h * acc, -self.rate_limit), self.rate_limit)
            self.theta += self.h * self.rate
            total += self.theta if i < self.n - 1 else 0.5 * self.theta
        return total / self.n


def make_actuator(cfg: dict[str, Any]) -> Actuator:
    """The scenario's physical pitch actuator (``actuator`` and ``faults.dynamics``)."""
    act, Ts = cfg["actuator"], cfg["sample_time"]
    model = act["model"]
    max_delay = max(act["delay"], cfg["faults"]["delay"]["value"])
    if model == "pade":
        return PadeActuator(Ts)
    if model == "transport":
        return TransportActuator(Ts, max_delay)
    if model == "second_order":
        return SecondOrderActuator(
            Ts,
            act["substeps"],
            max_delay,
            Dynamics(act["wn"], act["zeta"]),
            cfg["faults"]["dynamics"]["mode"],
            act["rate_limit"],
        )
    raise ValueError(f"actuator.model: expected one of {ACTUATOR_MODELS}, found {model!r}")
