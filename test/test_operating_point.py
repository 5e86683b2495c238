"""Steady states on the rotor table and the re-linearization (hawt_turbine.operating_point)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_turbine.operating_point import (
    OperatingPointError,
    full_load_equilibrium,
    full_load_pitch,
    k_opt,
    linearized_parameters,
    partial_load_equilibrium,
    rated_power,
    rated_wind,
)
from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.rotor_table import load_table

P = TurbineParameters()
TABLE = load_table("thesis_6mw")


def test_design_point() -> None:
    assert rated_power(P) == pytest.approx(5.700e6, rel=1e-3)  # 5 % below P_nom (module doc)
    assert full_load_pitch(P, TABLE, 14.53) == pytest.approx(0.136, abs=2e-4)
    s = full_load_equilibrium(P, TABLE, 14.53)
    assert s.power == pytest.approx(rated_power(P), rel=1e-9)
    assert s.coefficients.dCq_dtheta < 0.0  # the feathering side
    q = linearized_parameters(P, TABLE, 14.53)
    for k in ("Cq", "Ct", "dCq_dtheta", "dCq_dlambda", "dCt_dtheta", "dCt_dlambda", "theta_p"):
        assert getattr(q, k) == pytest.approx(getattr(P, k), rel=2e-3), k


def test_operating_range() -> None:
    """The issue's operating-range table: rated 12.3 m/s, 2.7 deg / 0.30x at 12.5 m/s,
    16.6 deg / 2.85x at 24 m/s (dQ/dtheta = 1/2 rho pi R^3 V^2 dCq/dtheta)."""
    assert rated_wind(P, TABLE) == pytest.approx(12.3, abs=0.05)
    winds = np.arange(12.5, 24.01, 0.5)
    theta = np.array([full_load_pitch(P, TABLE, v) for v in winds])
    assert np.all(np.diff(theta) > 0.0)
    d0 = P.dCq_dtheta * P.V_w**2
    ratio = {v: linearized_parameters(P, TABLE, v).dCq_dtheta * v**2 / d0 for v in (12.5, 24.0)}
    assert math.degrees(theta[0]) == pytest.approx(2.7, abs=0.05)
    assert math.degrees(theta[-1]) == pytest.approx(16.6, abs=0.05)
    assert ratio[12.5] == pytest.approx(0.30, abs=0.01)
    assert ratio[24.0] == pytest.approx(2.85, abs=0.01)


def test_refused_below_rated() -> None:
    with pytest.raises(OperatingPointError, match=r"at or above rated \(12.29\d m/s for table"):
        full_load_pitch(P, TABLE, 11.0)
    with pytest.raises(OperatingPointError, match="tip-speed ratio"):
        full_load_pitch(P, TABLE, 5.0)
    with pytest.raises(OperatingPointError, match="above rated"):
        partial_load_equilibrium(P, TABLE, 11.0)


def test_partial_load() -> None:
    K, cp, lam = k_opt(P, TABLE)
    s = partial_load_equilibrium(P, TABLE, 8.0)
    assert s.T_a == pytest.approx(K * s.Omega**2, rel=1e-9)
    assert s.Omega * P.R_b / 8.0 == pytest.approx(lam, rel=1e-3)
    assert s.power == pytest.approx(0.5 * P.rho * math.pi * P.R_b**2 * 8.0**3 * cp, rel=1e-3)
    assert rated_wind(P, TABLE, power=P.P_nom) > rated_wind(P, TABLE)
