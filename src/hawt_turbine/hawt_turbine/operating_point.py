"""Steady states of the turbine on a rotor table, and the linearization at any of them.

**Full load** (section 3.2.3, the constant-power law (3.16)): the rotor runs at the rated speed
``Omega_r`` and the pitch is the one where the aerodynamic power T_a Omega_r, with
T_a = 1/2 rho pi R^3 V^2 Cq(lambda, theta) (3.2), equals the power held in full load. Of the
two pitch angles that can give it, the one on the feathering side (dCq/dtheta < 0) is the
thesis's (its dCq/dtheta is -0.290 /rad).

**The power held in full load** is the thesis operating point's aerodynamic power
(:func:`rated_power`): 1/2 rho pi R^3 V_w^2 Cq Omega_r = 5.70 MW with the section-3.4 values.
That is 5.0 % below P_nom = 6 MW: the thesis's operating point and its P_nom do not quite agree.
The operating point is kept (at 14.53 m/s the steady pitch is then the thesis's 0.136 rad); the
nonlinear plant keeps the generator slope -P_nom/Omega_g^2 of (3.31) as well
(:mod:`hawt_plant_sim.nonlinear`). ``power=`` overrides it (e.g. ``power=params.P_nom``).

**Below rated** no full-load steady state exists (:class:`OperatingPointError` names the rated
wind). The partial-load steady state is the optimal-tracking law T_g = K_opt Omega^2 at fine
pitch (figure 3.1), K_opt = 1/2 rho pi R^5 Cp_max / lambda_opt^3, up to the wind where it reaches
the rated rotor speed.

Example:
    >>> from hawt_turbine.parameters import TurbineParameters
    >>> from hawt_turbine.rotor_table import load_table
    >>> round(full_load_pitch(TurbineParameters(), load_table("thesis_6mw"), 14.53), 4)
    0.136
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from hawt_common.errors import HawtError
from scipy.optimize import brentq

from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.rotor_table import AeroCoefficients, RotorTable

FINE_PITCH = 0.0  # [rad]: the blades' fine pitch (NREL 5MW: 0 deg); the steady-state lower bound
_MESH = math.radians(0.05)  # pitch mesh of the branch search [rad]


class OperatingPointError(HawtError, ValueError):
    """No steady state of the asked kind exists for this wind, turbine and table."""


@dataclass(frozen=True)
class SteadyState:
    """One steady state: wind, rotor speed, pitch, torques and thrust; region 'full'/'partial'."""

    V: float  # [m/s]
    Omega: float  # rotor (= generator, slow shaft) speed [rad/s]
    theta: float  # [rad]
    T_a: float  # aerodynamic torque = generator torque [N m]
    F_a: float  # thrust [N]
    region: str
    coefficients: AeroCoefficients

    @property
    def power(self) -> float:
        """Aerodynamic power T_a Omega [W]."""
        return self.T_a * self.Omega


def _q(p: TurbineParameters, k: int) -> float:
    """1/2 rho pi R^k (k = 2: thrust, 3: torque, 5: K_opt)."""
    return 0.5 * p.rho * math.pi * p.R_b**k


def rated_power(p: TurbineParameters) -> float:
    """The aerodynamic power held in full load [W]: T_a Omega_r at the parameters' operating
    point, 1/2 rho pi R^3 V_w^2 Cq Omega_r (3.2)."""
    return _q(p, 3) * p.V_w**2 * p.Cq * p.Omega_r


def _tsr(p: TurbineParameters, table: RotorTable, V: float, Omega: float) -> float:
    """lambda = Omega R / V (3.4), refused outside the table's TSR range."""
    if not (V > 0.0 and math.isfinite(V)):
        raise OperatingPointError(f"expected a positive finite wind speed [m/s], found {V!r}")
    lam = Omega * p.R_b / V
    lo, hi = table.tsr[0], table.tsr[-1]
    if not lo <= lam <= hi:
        raise OperatingPointError(
            f"wind {V:g} m/s at {Omega:g} rad/s: expected a tip-speed ratio in the table "
            f"{table.name}'s range [{lo:g}, {hi:g}] (wind {Omega * p.R_b / hi:.2f} to "
            f"{Omega * p.R_b / lo:.2f} m/s), found {lam:.3f}"
        )
    return lam


def _power_mesh(
    p: TurbineParameters, table: RotorTable, V: float, fine_pitch: float
) -> tuple[float, np.ndarray, np.ndarray]:
    """(lambda, pitch mesh from fine pitch to the table's largest, T_a Omega_r on it)."""
    lam = _tsr(p, table, V, p.Omega_r)
    theta = np.arange(fine_pitch, table.pitch[-1], _MESH)
    theta = np.append(theta, table.pitch[-1])
    table.check(lam, fine_pitch)
    cq = table.spline("cq").ev(np.full_like(theta, lam), theta)
    return lam, theta, _q(p, 3) * V**2 * cq * p.Omega_r


def rated_wind(
    p: TurbineParameters,
    table: RotorTable,
    power: float | None = None,
    fine_pitch: float = FINE_PITCH,
) -> float:
    """The lowest wind [m/s] with a full-load steady state (pitch >= ``fine_pitch``) at Omega_r:
    where the largest aerodynamic power over the pitch reaches ``power`` (default
    :func:`rated_power`)."""
    P = rated_power(p) if power is None else power
    v_lo = p.Omega_r * p.R_b / table.tsr[-1] * (1 + 1e-9)
    v_hi = p.Omega_r * p.R_b / table.tsr[0] * (1 - 1e-9)

    def margin(V: float) -> float:
        return float(np.max(_power_mesh(p, table, V, fine_pitch)[2])) - P

    if margin(v_lo) >= 0.0 or margin(v_hi) <= 0.0:
        raise OperatingPointError(
            f"table {table.name}: expected the power {P / 1e6:.3f} MW to be reached inside the "
            f"table's wind range [{v_lo:.2f}, {v_hi:.2f}] m/s at {p.Omega_r:g} rad/s, found "
            f"it {'already at' if margin(v_lo) >= 0 else 'not even at'} the "
            f"{'lowest' if margin(v_lo) >= 0 else 'highest'} wind"
        )
    return float(brentq(margin, v_lo, v_hi, xtol=1e-6))


def full_load_pitch(
    p: TurbineParameters,
    table: RotorTable,
    V: float,
    power: float | None = None,
    fine_pitch: float = FINE_PITCH,
) -> float:
    """The full-load steady pitch [rad] at wind ``V`` [m/s]: T_a(V, Omega_r, theta) Omega_r =
    ``power`` (3.2), on the feathering side (dCq/dtheta < 0), theta >= ``fine_pitch``."""
    P = rated_power(p) if power is None else power
    lam, theta, pw = _power_mesh(p, table, V, fine_pitch)
    f = pw - P
    if f[-1] > 0.0:
        raise OperatingPointError(
            f"wind {V:g} m/s: expected a steady pitch within the table {table.name}'s range "
            f"(up to {math.degrees(table.pitch[-1]):g} deg), found the power above "
            f"{P / 1e6:.3f} MW even there"
        )
    above = np.flatnonzero(f > 0.0)
    if above.size == 0:
        vr = rated_wind(p, table, P, fine_pitch)
        raise OperatingPointError(
            f"wind {V:g} m/s: expected a wind at or above rated ({vr:.3f} m/s for table "
            f"{table.name}, {P / 1e6:.3f} MW at {p.Omega_r:g} rad/s) for a full-load steady "
            f"state, found it below rated: no pitch >= {math.degrees(fine_pitch):g} deg holds "
            "the power"
        )
    i = int(above[-1])  # the feathering-side crossing: the highest pitch still above
    if f[i + 1] == 0.0:
        return float(theta[i + 1])
    cq = table.spline("cq")

    def g(th: float) -> float:
        return _q(p, 3) * V**2 * float(cq.ev(lam, th)) * p.Omega_r - P

    return float(brentq(g, theta[i], theta[i + 1], xtol=1e-12))


def _state(
    p: TurbineParameters, table: RotorTable, V: float, Om: float, th: float, region: str
) -> SteadyState:
    lam = _tsr(p, table, V, Om)
    c = table.coefficients(lam, th)
    return SteadyState(V, Om, th, _q(p, 3) * V**2 * c.Cq, _q(p, 2) * V**2 * c.Ct, region, c)


def full_load_equilibrium(
    p: TurbineParameters,
    table: RotorTable,
    V: float,
    power: float | None = None,
    fine_pitch: float = FINE_PITCH,
) -> SteadyState:
    """The full-load steady state at wind ``V`` [m/s] (:func:`full_load_pitch`)."""
    return _state(p, table, V, p.Omega_r, full_load_pitch(p, table, V, power, fine_pitch), "full")


def k_opt(
    p: TurbineParameters, table: RotorTable, fine_pitch: float = FINE_PITCH
) -> tuple[float, float, float]:
    """(K_opt [N m s^2], Cp_max, lambda_opt) of the partial-load law T_g = K_opt Omega^2 at fine
    pitch: K_opt = 1/2 rho pi R^5 Cp_max / lambda_opt^3 (figure 3.1). lambda_opt is searched on
    the table's TSR range only."""
    cp, lam = table.cp_max(fine_pitch)
    return _q(p, 5) * cp / lam**3, cp, lam


def partial_load_equilibrium(
    p: TurbineParameters, table: RotorTable, V: float, fine_pitch: float = FINE_PITCH
) -> SteadyState:
    """The partial-load steady state at wind ``V`` [m/s]: fine pitch, T_a(Omega) = K_opt Omega^2,
    which puts the rotor at lambda_opt; refused where Omega would exceed the rated Omega_r."""
    K, _, lam_opt = k_opt(p, table, fine_pitch)
    om_hi = table.tsr[-1] * V / p.R_b
    om_lo = table.tsr[0] * V / p.R_b

    def g(om: float) -> float:
        lam = om * p.R_b / V
        return _q(p, 3) * V**2 * table.value("cq", lam, fine_pitch) - K * om**2

    om = om_hi if g(om_hi) >= 0.0 else float(brentq(g, om_lo, om_hi, xtol=1e-12))
    if om > p.Omega_r * (1 + 1e-9):
        raise OperatingPointError(
            f"wind {V:g} m/s: expected a partial-load wind up to "
            f"{p.Omega_r * p.R_b / lam_opt:.3f} m/s (rated speed {p.Omega_r:g} rad/s at "
            f"lambda_opt {lam_opt:.3f}), found the optimal-tracking speed {om:.4f} rad/s above "
            "rated"
        )
    return _state(p, table, V, om, fine_pitch, "partial")


def linearized_parameters(
    p: TurbineParameters,
    table: RotorTable,
    V: float,
    power: float | None = None,
    fine_pitch: float = FINE_PITCH,
) -> TurbineParameters:
    """``p`` re-linearized at the full-load steady state of wind ``V`` [m/s]: V_w, theta_p, Cq,
    Ct and the four derivatives of (3.19)-(3.20) from the table; the rest unchanged."""
    return linearized_at(p, full_load_equilibrium(p, table, V, power, fine_pitch))


def linearized_at(p: TurbineParameters, s: SteadyState) -> TurbineParameters:
    """``p`` re-linearized at the steady state ``s`` (:func:`linearized_parameters`)."""
    c = s.coefficients
    return dataclasses.replace(
        p,
        V_w=float(s.V),
        theta_p=s.theta,
        Cq=c.Cq,
        Ct=c.Ct,
        dCq_dtheta=c.dCq_dtheta,
        dCq_dlambda=c.dCq_dlambda,
        dCt_dtheta=c.dCt_dtheta,
        dCt_dlambda=c.dCt_dlambda,
    )
