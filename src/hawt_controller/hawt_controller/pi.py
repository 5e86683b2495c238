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

**Gain schedule** (``controller.gain_schedule``, beyond the thesis; the NREL 5-MW's from ROSCO):
points [pitch rad, KP, KI] on the slow shaft, KP [rad/(rad/s)] and KI [rad/(rad/s)/s] linearly
interpolated on the last pitch command (held beyond the end points, as ROSCO's ``interp1d``).
The PI is then run in ROSCO's form with the integrator in pitch units: u(k) = -(I(k) + KP e(k)),
I(k+1) = I(k) + KI Ts e(k), the back-calculation I -= (Ts / T_t) (u_sat - u). With a constant
schedule this is the state-space form above with K_PD = KI, tau_PD = KP / KI and I = C x_c
(the same discrete PI up to rounding); with no schedule (None, or ``[]`` in the scenario) the
state-space path runs unchanged, bit for bit.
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


@dataclass(frozen=True)
class GainSchedule:
    """PI gains over the pitch: increasing pitch [rad], KP and KI at each (slow shaft)."""

    pitch: np.ndarray
    kp: np.ndarray
    ki: np.ndarray

    @classmethod
    def from_points(cls, points: list[list[float]]) -> GainSchedule | None:
        """The schedule of [[pitch, KP, KI], ...] points; None for no points (the fixed PI)."""
        if not points:
            return None
        a = np.array(points, dtype=float)
        return cls(a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy())

    def gains(self, theta: float) -> tuple[float, float]:
        """(KP, KI) at pitch ``theta`` [rad], linear between points, held beyond the ends."""
        kp = float(np.interp(theta, self.pitch, self.kp))
        return kp, float(np.interp(theta, self.pitch, self.ki))


def schedule_gains(points: list[list[float]], theta: float) -> tuple[float, float]:
    """(K_PD, tau_PD) of the (3.18) form equal to the schedule's PI at pitch ``theta`` [rad]:
    K_PD = KI, tau_PD = KP / KI."""
    sched = GainSchedule.from_points(points)
    if sched is None:
        raise ValueError("expected a gain schedule of at least one point, found none")
    kp, ki = sched.gains(theta)
    return ki, kp / ki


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
        schedule: GainSchedule | None = None,
    ) -> None:
        self.m = pi_matrices(K_PD, tau_PD, Ts)
        self.schedule = schedule  # None: the fixed PI (K_PD, tau_PD); else KP/KI form
        self.Ts = float(Ts)
        self.omega_ref = omega_ref
        self.theta_bar = theta_bar
        self.limits = limits or PitchLimits()
        self.x = 0.0  # x_c, or the integral I [rad] with a schedule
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
        if self.schedule is None:
            u = -(self.m.C * self.x + self.m.D * e)
            ki = 0.0
        else:
            kp, ki = self.schedule.gains(self.last)
            u = -(self.x + kp * e)
        theta = self.theta_bar + u
        if excitation != 0.0:
            theta += excitation
        if not math.isfinite(theta):  # cannot happen for a plausible e; never publish inf
            self.rejected += 1
            return self.last
        limited = self._limit(theta)
        self.x = self._next_state(e, theta, limited, ki)
        self.last = limited
        self.excitation = excitation
        return limited

    def _next_state(self, e: float, theta: float, limited: float, ki: float) -> float:
        """The integrator after this sample, with back-calculation when a limit was active."""
        if self.schedule is None:
            x = self.m.A * self.x + self.m.B * e
            if limited != theta and self.m.C != 0.0:
                x -= (self.Ts / self.limits.tracking_time) * (limited - theta) / self.m.C
            return x
        x = self.x + ki * self.Ts * e
        if limited != theta:
            x -= (self.Ts / self.limits.tracking_time) * (limited - theta)
        return x
