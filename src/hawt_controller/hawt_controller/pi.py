"""Discrete PI pitch controller, (3.18) theta_p / Omega_r = K_PD (1/s + tau_PD), ZOH at Ts.

Negative feedback as in (4.2): u(k) = -(C x_c(k) + D e(k)), x_c(k+1) = A x_c(k) + B e(k), with
e = Omega_r,measured - Omega_r,bar. Absolute values at the boundary: rad/s in, rad out.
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
        self, K_PD: float, tau_PD: float, Ts: float, omega_ref: float, theta_bar: float
    ) -> None:
        self.m = pi_matrices(K_PD, tau_PD, Ts)
        self.omega_ref = omega_ref
        self.theta_bar = theta_bar
        self.x = 0.0
        self.last = theta_bar
        self.rejected = 0

    def step(self, omega_measured: float) -> float:
        """Pitch command theta(k) [rad] from the measured rotor speed Omega_r(k) [rad/s].

        A non-finite measurement holds the last command and freezes the integrator (counted).
        """
        if not math.isfinite(omega_measured):
            self.rejected += 1
            return self.last
        e = omega_measured - self.omega_ref
        u = -(self.m.C * self.x + self.m.D * e)
        self.x = self.m.A * self.x + self.m.B * e
        self.last = self.theta_bar + u
        return self.last
