"""Discrete PI pitch controller, (3.18) theta_p / Omega_r = K_PD (1/s + tau_PD), ZOH at Ts.

Negative feedback as in (4.2): u(k) = -(C x_c(k) + D e(k)), x_c(k+1) = A x_c(k) + B e(k), with
e = Omega_r,measured - Omega_r,bar. Absolute values at the boundary: rad/s in, rad out.

The command is limited to the pitch range [pitch_min, pitch_max] and, relative to the last
command, to the pitch rate pitch_rate_max * Ts. When a limit is active, the integrator is
corrected by back-calculation (tracking time T_t): x_c += -(Ts / T_t) (u_sat - u) / C, so it
does not wind up. A measurement that is non-finite or outside [omega_min, omega_max] holds the
last command and freezes the integrator (counted in ``rejected``): the command stays finite and
within the limits whatever arrives.

An external excitation r (:mod:`hawt_controller.excitation`, beyond the thesis) is added to the
PI output before the limits: theta = theta_bar + u + r. With r = 0 the command is the PI's, bit
for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal


@dataclass(frozen=True)
class PIMatrices:
    """Scalar discrete state-space matrices of the PI controller."""

    A: float
    B: float
    C: float
    D: float


@dataclass(frozen=True)
class PitchLimits:
    """Pitch angle range [rad], rate limit [rad/s], plausible rotor speeds [rad/s], T_t [s]."""

    pitch_min: float = -math.inf
    pitch_max: float = math.inf
    rate_max: float = math.inf
    omega_min: float = -math.inf
    omega_max: float = math.inf
    tracking_time: float = 1.0


def pi_matrices(K_PD: float, tau_PD: float, Ts: float) -> PIMatrices:
    """ZOH discretization of K_PD (1/s + tau_PD) with scipy (an exact forward-Euler integrator)."""
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(
        (np.zeros((1, 1)), np.ones((1, 1)), np.array([[K_PD]]), np.array([[K_PD * tau_PD]])),
        Ts,
        method="zoh",
    )
    return PIMatrices(float(Ad[0, 0]), float(Bd[0, 0]), float(Cd[0, 0]), float(Dd[0, 0]))


class PIController:
    """Discrete PI pitch controller on the rotor-speed error, around the pitch trim theta_bar."""

    def __init__(
        self,
        K_PD: float,
        tau_PD: float,
        Ts: float,
        omega_ref: float,
        theta_bar: float,
        limits: PitchLimits | None = None,
    ) -> None:
        self.m = pi_matrices(K_PD, tau_PD, Ts)
        self.Ts = float(Ts)
        self.omega_ref = omega_ref
        self.theta_bar = theta_bar
        self.limits = limits or PitchLimits()
        self.x = 0.0
        self.last = theta_bar
        self.rejected = 0  # measurements refused (non-finite or implausible)
        self.saturated = 0  # samples with the angle limit active
        self.rate_limited = 0  # samples with the rate limit active
        self.excitation = 0.0  # the excitation r [rad] contained in the last command

    def plausible(self, omega_measured: float) -> bool:
        """True if the measurement is finite and inside [omega_min, omega_max]."""
        lim = self.limits
        return math.isfinite(omega_measured) and lim.omega_min <= omega_measured <= lim.omega_max

    def _limit(self, theta: float) -> float:
        """The command after the angle and rate limits (counted when active)."""
        lim = self.limits
        step = lim.rate_max * self.Ts
        lo, hi = max(lim.pitch_min, self.last - step), min(lim.pitch_max, self.last + step)
        out = min(max(theta, lo), hi)
        if out != theta:
            if theta < lim.pitch_min or theta > lim.pitch_max:
                self.saturated += 1
            else:
                self.rate_limited += 1
        return out

    def step(self, omega_measured: float, excitation: float = 0.0) -> float:
        """Pitch command theta(k) [rad] from the measured rotor speed Omega_r(k) [rad/s], plus
        the external excitation r(k) [rad] (0: none) before the limits.

        A non-finite or implausible measurement holds the last command (and its excitation) and
        freezes the integrator (counted); otherwise the limited command, with back-calculation
        anti-windup.
        """
        if not self.plausible(omega_measured):
            self.rejected += 1
            return self.last
        e = omega_measured - self.omega_ref
        u = -(self.m.C * self.x + self.m.D * e)
        theta = self.theta_bar + u
        if excitation != 0.0:
            theta += excitation
        if not math.isfinite(theta):  # cannot happen for a plausible e; never publish inf
            self.rejected += 1
            return self.last
        limited = self._limit(theta)
        x = self.m.A * self.x + self.m.B * e
        if limited != theta and self.m.C != 0.0:
            x -= (self.Ts / self.limits.tracking_time) * (limited - theta) / self.m.C
        self.x = x
        self.last = limited
        self.excitation = excitation
        return limited
