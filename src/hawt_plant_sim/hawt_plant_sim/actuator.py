"""The physical pitch actuator of the simulated turbine (``actuator.model``): simulator only.

The actuator is driven with the gain-scaled command deviation v(k) = sigma (theta_cmd(k) -
theta_bar), held over the sample (ZOH).

* ``pade``: the thesis's model, the second-order Pade block d0 (3.6) of the current delay,
  ZOH-discretized at Ts and sampled. It runs in the fault injector, which publishes its output as
  the applied pitch (bit for bit the actuator of before; the estimators' own model).
* ``transport``: an exact transport delay T. For T = l Ts + m the pitch is v(k-l-1) during the
  first m seconds of the sample and v(k-l) after (at a whole number of samples, the pitch at
  the sample instant is v(k-l), as a fine-step simulator has it).
* ``second_order``: the hydraulic pitch actuator of the wind-turbine FTC benchmark (Odgaard,
  Stoustrup & Kinnaert 2013), theta'' = wn^2 (v(t - T) - theta) - 2 zeta wn theta', behind the
  transport delay T, with the pitch rate limited to ``actuator.rate_limit``. The benchmark's
  dynamics faults move (wn, zeta) towards a pressure drop (5.73 rad/s, 0.45) or air in the oil
  (3.42 rad/s, 0.9): (wn^2, 2 zeta wn) are interpolated linearly with the fault's severity, as
  the benchmark interpolates them with the oil's pressure or air content.

The physical two run inside the plant (:meth:`~hawt_plant_sim.plant.PlantBase.actuate`): the
pitch varies inside a sample, so the plant integrates it with its own states at the fine step
h = Ts / ``actuator.substeps`` (:meth:`substeps` gives the pitch at the start of each fine
step), and the feedthrough of sample k sees the pitch at the instant k Ts. The fault injector
then passes the gain-scaled command through (:class:`PassThrough`).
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


class PassThrough:
    """The injector's actuator when the plant simulates a physical one: v unchanged."""

    def step(self, v: float, delay: float, severity: float = 0.0) -> float:
        """The held input itself (the plant delays and filters it)."""
        return v


class TransportActuator:
    """An exact transport delay at the fine step: the pitch is v(t - T)."""

    def __init__(self, Ts: float, substeps: int, max_delay: float) -> None:
        self.Ts, self.n, self.h = Ts, substeps, Ts / substeps
        self.line = DelayLine(Ts, max_delay)
        self._out = np.zeros(substeps)

    def substeps(self, v: float, delay: float, severity: float = 0.0) -> np.ndarray:
        """The pitch deviation at the start of each fine step of the sample that starts now
        with the held input ``v`` (index 0: the sample instant)."""
        self.line.push(v)
        out = self._out
        for i in range(self.n):
            out[i] = self.line.at(i * self.h, delay)
        return out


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
        self._out = np.zeros(substeps)

    def substeps(self, v: float, delay: float, severity: float = 0.0) -> np.ndarray:
        """theta at the start of each fine step of the sample (index 0: the sample instant,
        before the new input has had any effect: the pitch is continuous)."""
        self.line.push(v)
        dyn = Dynamics.faulty(self.healthy, self.fault, severity)
        w2, c = dyn.wn**2, 2.0 * dyn.zeta * dyn.wn
        out = self._out
        for i in range(self.n):
            out[i] = self.theta
            u = self.line.at(i * self.h, delay)
            acc = w2 * (u - self.theta) - c * self.rate
            self.rate = min(max(self.rate + self.h * acc, -self.rate_limit), self.rate_limit)
            self.theta += self.h * self.rate
        return out


def physical(cfg: dict[str, Any]) -> bool:
    """Whether the plant simulates the actuator (``transport``, ``second_order``)."""
    return cfg["actuator"]["model"] != "pade"


def make_actuator(cfg: dict[str, Any]) -> Actuator:
    """The fault injector's actuator: the Pade block, or a pass-through when the plant
    simulates a physical one."""
    return PadeActuator(cfg["sample_time"]) if not physical(cfg) else PassThrough()


def make_plant_actuator(cfg: dict[str, Any]) -> TransportActuator | SecondOrderActuator:
    """The plant's physical pitch actuator (``actuator`` and ``faults.dynamics``)."""
    act, Ts = cfg["actuator"], cfg["sample_time"]
    model = act["model"]
    max_delay = max(act["delay"], cfg["faults"]["delay"]["value"])
    if model == "transport":
        return TransportActuator(Ts, act["substeps"], max_delay)
    if model == "second_order":
        return SecondOrderActuator(
            Ts,
            act["substeps"],
            max_delay,
            Dynamics(act["wn"], act["zeta"]),
            cfg["faults"]["dynamics"]["mode"],
            act["rate_limit"],
        )
    raise ValueError(f"actuator.model: expected transport or second_order, found {model!r}")
