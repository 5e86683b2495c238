"""Turbine presets (hawt_turbine.presets, ``turbine.preset``): the NREL 5-MW reference as data,
its design point from its rotor table, one nonlinear model with the linear one, a stable
closed loop in full load, and the estimators generic over the turbine."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_common.scenario_yaml import ConfigError
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_plant_sim.nonlinear import NonlinearModel
from hawt_turbine.linear import physical_plant
from hawt_turbine.operating_point import full_load_pitch, linearized_parameters, rated_power
from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.presets import (
    DESIGN_FIELDS,
    PARAMETER_FIELDS,
    PRESETS,
    load_preset,
    preset_parameters,
)
from hawt_turbine.rotor_table import load_table
from test_nonlinear_plant import jacobian  # the central-difference [A B] of the plant

NREL = preset_parameters("nrel_5mw")
TABLE = load_table("nrel_5mw")
NONLINEAR = [
    "turbine.preset=nrel_5mw",
    "plant.model=nonlinear",
    "controller.pitch_min=0",
    "faults.gain.kind=none",
]


def test_thesis_preset_is_todays_defaults():
    assert preset_parameters("thesis_6mw") == TurbineParameters()
    cfg = load_scenario(None, [])
    assert cfg["turbine"]["preset"] == "thesis_6mw"
    assert TurbineParameters.from_mapping({k: cfg["turbine"][k] for k in PARAMETER_FIELDS}) == (
        TurbineParameters()
    )
    assert cfg["turbine"]["aero_table"] == "thesis_6mw"
    assert (cfg["controller"]["K_PD"], cfg["controller"]["tau_PD"]) == (-4.02508e-2, 14.254)
    assert cfg["controller"]["gain_schedule"] == []


@pytest.mark.parametrize("name", PRESETS)
def test_every_typed_value_has_a_source(name):
    pre = load_preset(name)
    assert set(pre.values) == set(pre.sources)
    assert all(len(s) > 5 for s in pre.sources.values())
    computed = pre.design_wind is not None
    assert set(pre.values) == set(PARAMETER_FIELDS) - (set(DESIGN_FIELDS) if computed else set())


def test_nrel_values_are_the_reports():
    """Jonkman et al. 2009: 63 m, 12.1 rpm, 5 MW, J_g 534.116 x 97^2; the tower mode 0.324 Hz
    with 1 % damping from m_t, c_t and k_t."""
    p = NREL
    assert (p.R_b, p.P_nom, p.rho, p.J_r) == (63.0, 5e6, 1.225, 38759228.0)
    assert p.Omega_r == pytest.approx(12.1 * 2 * math.pi / 60, rel=1e-9)
    assert p.J_g == pytest.approx(534.116 * 97**2, rel=1e-9)
    assert math.sqrt(p.c_t / p.m_t) / (2 * math.pi) == pytest.approx(0.324, abs=5e-4)
    assert p.k_t / (2 * math.sqrt(p.c_t * p.m_t)) == pytest.approx(0.01, rel=1e-3)
    assert 350e3 < p.m_t < 350e3 + 347460  # nacelle + rotor plus a share of the tower


def test_design_point_is_the_tables():
    lin = linearized_parameters(NREL, TABLE, 18.0, power=NREL.P_nom)
    assert lin == NREL
    assert NREL.V_w == 18.0
    assert rated_power(NREL) == pytest.approx(NREL.P_nom, rel=1e-9)
    assert math.degrees(NREL.theta_p) == pytest.approx(15.07, abs=0.05)  # report: ~15 deg


def test_overrides_apply_on_top_of_the_preset():
    base = load_scenario(None, ["turbine.preset=nrel_5mw"])["turbine"]
    moved = load_scenario(None, ["turbine.preset=nrel_5mw", "turbine.rho=1.1"])["turbine"]
    assert moved["rho"] == 1.1 and moved["R_b"] == 63.0
    # the computed design point follows: lower density, less feathering for the same power
    assert moved["theta_p"] < base["theta_p"]
    p = TurbineParameters.from_mapping({k: moved[k] for k in PARAMETER_FIELDS})
    assert rated_power(p) == pytest.approx(5e6, rel=1e-9)
    at14 = load_scenario(None, ["turbine.preset=nrel_5mw", "turbine.V_w=14"])["turbine"]
    assert at14["theta_p"] == pytest.approx(full_load_pitch(NREL, TABLE, 14.0, 5e6), abs=1e-9)
    typed = load_scenario(None, ["turbine.preset=nrel_5mw", "turbine.theta_p=0.2"])["turbine"]
    assert typed["theta_p"] == 0.2 and typed["Cq"] == base["Cq"]


def test_schema_refuses_unknown_presets_and_impossible_design_points():
    with pytest.raises(ConfigError, match=r"turbine.preset: expected one of"):
        load_scenario(None, ["turbine.preset=vestas"])
    with pytest.raises(ConfigError, match=r"turbine.preset: .*expected a full-load steady"):
        load_scenario(None, ["turbine.preset=nrel_5mw", "turbine.V_w=8"])
    with pytest.raises(ConfigError, match=r"turbine.m_t: expected a positive number"):
        load_scenario(None, ["turbine.m_t=-1"])


def _worst(J: np.ndarray, AB: np.ndarray) -> float:
    row = np.abs(AB).max(axis=1, keepdims=True)
    ref = np.where(np.abs(AB) > 1e-12 * row, np.abs(AB), row)
    return float((np.abs(J - AB) / ref).max())


@pytest.mark.parametrize("wind", [18.0, 14.0, 24.0])
def test_jacobian_of_the_nonlinear_plant_is_physical_plant(wind):
    m = NonlinearModel(NREL, TABLE)
    lin = physical_plant(linearized_parameters(NREL, TABLE, wind, power=NREL.P_nom))
    assert _worst(jacobian(m, wind)[0], np.hstack([lin.A, lin.B])) < 1e-5


@pytest.mark.parametrize("wind", [14.0, 18.0, 24.0])
def test_closed_loop_is_stable_and_tracks_rated_speed(wind):
    """600 s of turbulence, then a quiet 2 m/s step: the scheduled PI keeps the rotor at rated
    and settles at the solver's steady pitch."""
    cfg = load_scenario(None, [*NONLINEAR, "duration=600", f"wind.mean={wind}"])
    run = simulate(cfg)
    om = run["rotor_speed"][600:] / NREL.Omega_r - 1.0
    assert abs(om.mean()) < 2e-3 and om.std() < 0.03 and np.abs(om).max() < 0.1
    assert run.counters["saturated"] == 0
    v0 = wind - 2.0
    step = [f"wind.mean={v0}", f"wind.mean_profile=[[0,{v0}],[100,{v0}],[101,{wind}]]"]
    quiet = ["noise.enabled=false", "wind.turbulence_intensity=0", "duration=600"]
    run = simulate(load_scenario(None, [*NONLINEAR, *quiet, *step]))
    assert np.abs(run["rotor_speed"] / NREL.Omega_r - 1.0).max() < 0.1
    assert np.abs(run["rotor_speed"][-1000:] - NREL.Omega_r).max() < 1e-4
    theta = full_load_pitch(NREL, TABLE, wind, NREL.P_nom)
    assert run["pitch_applied"][-1] == pytest.approx(theta, abs=1e-4)


def _kf(overrides: list[str]):
    sched = ["estimator_model.schedule=operating_point", "duration=300", "wind.mean=18"]
    cfg = load_scenario(None, [*NONLINEAR, *sched, *overrides])
    out = run_estimator(make_estimator("kf", cfg), simulate(cfg))
    return out.time, out.values[:, 2], out.level


def test_kf_reads_the_gain_on_the_nrel_turbine():
    """Nothing in the estimators is tied to one turbine: sigma-hat reads 1 fault-free and
    detects a gain loss 1 -> 0.6 (measured: alarm 5.9 s after the fault)."""
    t, sigma, level = _kf([])
    assert abs(np.mean(sigma[t > 100]) - 1.0) < 0.1
    assert not np.any(level >= 2)
    t, sigma, level = _kf(
        ["faults.gain.kind=abrupt", "faults.gain.value=0.6", "faults.gain.start=150"]
    )
    assert not np.any(level[t < 150] >= 2)
    assert 150 < t[np.argmax(level >= 2)] < 165
    assert abs(np.mean(sigma[t > 200]) - 0.6) < 0.05


def test_preset_parameters_are_a_dataclass_of_the_schema():
    cfg = load_scenario(None, ["turbine.preset=nrel_5mw"])
    got = {k: cfg["turbine"][k] for k in PARAMETER_FIELDS}
    assert got == dataclasses.asdict(NREL)
