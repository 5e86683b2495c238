"""The nonlinear plant (hawt_plant_sim.nonlinear): one model with the linear G0*, its steady
states, its integration and its refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_common.scenario_yaml import ConfigError
from hawt_controller.closed_loop import simulate
from hawt_plant_sim.nonlinear import NonlinearModel, NonlinearPlantError, _cq_ct
from hawt_plant_sim.plant import PlantCore, make_plant, pitch_trim
from hawt_turbine.linear import physical_plant
from hawt_turbine.operating_point import full_load_pitch, linearized_parameters
from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.rotor_table import load_table

P = TurbineParameters()
TABLE = load_table("thesis_6mw")
QUIET = [
    "plant.model=nonlinear",
    "controller.pitch_min=0",
    "noise.enabled=false",
    "wind.turbulence_intensity=0",
    "faults.gain.kind=none",
]
# central-difference steps per state and input [x_nd, xd_nd, x_ny, xd_ny, gamma, gamma', Omega_r,
# T_e, V, theta]: about 1e-4 of each variable's scale (T_e ~ 5e6 N m, gamma ~ 1.5e-2 rad)
STEPS = np.array([1e-4, 1e-4, 1e-4, 1e-4, 1e-6, 1e-5, 1e-4, 1e2, 1e-3, 1e-5])


def jacobian(m: NonlinearModel, V: float) -> tuple[np.ndarray, float]:
    """[A B] of f(x, V, theta) at the steady state of ``V`` by central differences."""
    x0, th0 = m.equilibrium(V)
    z0 = np.concatenate([x0, [V, th0]])
    cols = []
    for i, h in enumerate(STEPS):
        e = np.zeros(len(z0))
        e[i] = h
        fp, fm = (m.rhs(z[:8], z[8], z[9]) for z in (z0 + e, z0 - e))
        cols.append((fp - fm) / (2 * h))
    return np.array(cols).T, th0


def worst(J: np.ndarray, AB: np.ndarray) -> float:
    """Largest entrywise relative error; entries below 1e-12 of their row's largest are
    compared with that largest."""
    row = np.abs(AB).max(axis=1, keepdims=True)
    ref = np.where(np.abs(AB) > 1e-12 * row, np.abs(AB), row)
    return float((np.abs(J - AB) / ref).max())


def test_kernel_spline_is_the_tables() -> None:
    m = NonlinearModel(P, TABLE)
    rng = np.random.default_rng(1)
    for lam, th in zip(rng.uniform(2, 8, 200), rng.uniform(-0.05, 0.52, 200)):
        q, f = _cq_ct(lam, th, m.tx, m.ty, m.cq, m.ct)
        assert q == pytest.approx(TABLE.value("cq", lam, th), abs=1e-12)
        assert f == pytest.approx(TABLE.value("ct", lam, th), abs=1e-12)


def test_jacobian_is_the_linear_model() -> None:
    """One model: at the design-point steady state the Jacobian of f is physical_plant's [A B].

    Against the thesis's own parameters within 1e-3: the table reproduces them to its print
    rounding (2.8e-4, test_rotor_table). Against the parameters re-linearized from the same
    table within 1e-5: the central differences' truncation and rounding (measured 9e-8).
    """
    m = NonlinearModel(P, TABLE)
    J, th0 = jacobian(m, 14.53)
    assert th0 == pytest.approx(0.136, abs=2e-4)
    thesis = physical_plant(P)
    assert worst(J, np.hstack([thesis.A, thesis.B])) < 1e-3
    for V in (14.53, 18.0, 24.0):
        J, _ = jacobian(m, V)
        lin = physical_plant(linearized_parameters(P, TABLE, V))
        assert worst(J, np.hstack([lin.A, lin.B])) < 1e-5, V


def test_equilibrium_holds_in_closed_loop() -> None:
    cfg = load_scenario(None, [*QUIET, "duration=600"])
    run = simulate(cfg)
    assert np.abs(run["rotor_speed"] - P.Omega_r).max() < 1e-6
    # 1e-5: the injector's trim is turbine.theta_p (0.136), 9e-7 from the table's steady pitch
    assert np.abs(run["pitch_applied"] - full_load_pitch(P, TABLE, 14.53)).max() < 1e-5
    assert np.abs(run["acc_nodding"]).max() < 1e-5


def test_settles_at_the_solvers_steady_state() -> None:
    """A ramp of the mean wind 14.53 -> 18 m/s: the loop settles at the 18 m/s steady state."""
    cfg = load_scenario(None, [*QUIET, "duration=900", "wind.mean_profile=[[0,14.53],[200,18]]"])
    assert pitch_trim(cfg) == pytest.approx(0.136, abs=2e-4)
    run = simulate(cfg)
    tail = slice(-600, None)
    assert np.abs(run["rotor_speed"][tail] - P.Omega_r).max() < 1e-4
    assert run["pitch_applied"][-1] == pytest.approx(full_load_pitch(P, TABLE, 18.0), abs=1e-4)


def test_substep_converged() -> None:
    """RK4 at Ts/10 against Ts/100 on a turbulent wind (module doc: |lambda h| = 0.11)."""
    sets = ["plant.model=nonlinear", "controller.pitch_min=0", "wind.mean=16", "duration=60"]
    coarse, fine = (
        make_plant(load_scenario(None, [*sets, f"plant.substep={h}"])) for h in (0.01, 0.001)
    )
    theta = full_load_pitch(P, TABLE, 16.0)
    for _ in range(600):
        a, b = coarse.rotor_speed(), fine.rotor_speed()
        pitch = theta + 0.5 * (a - P.Omega_r)  # a proportional loop keeps it near rated
        nd_a, _ = coarse.complete(pitch)
        nd_b, _ = fine.complete(pitch)
        assert a == pytest.approx(b, abs=1e-7)
        assert nd_a == pytest.approx(nd_b, abs=1e-5)


def test_small_signals_are_the_linear_plants() -> None:
    """At the design point with 1 % turbulence the nonlinear and linear closed loops agree
    (the same noise and wind; the difference is the 2nd-order aerodynamics)."""
    sets = ["controller.pitch_min=0", "noise.enabled=false", "wind.turbulence_intensity=0.01"]
    nl = simulate(load_scenario(None, [*sets, "plant.model=nonlinear", "duration=300"]))
    li = simulate(load_scenario(None, [*sets, "duration=300"]))
    for name in ("rotor_speed", "acc_nodding", "acc_naying", "pitch_command"):
        d = nl[name] - li[name]
        dev = li[name] - li[name].mean()
        assert np.sqrt(np.mean(d**2)) < 0.05 * np.sqrt(np.mean(dev**2)), name


def test_pitch_feedthrough() -> None:
    cfg = load_scenario(None, [*QUIET, "duration=10"])
    a, b = make_plant(cfg), make_plant(cfg)
    a.rotor_speed(), b.rotor_speed()
    d = 1e-4
    nd = (b.complete(0.136 + d)[0] - a.complete(0.136)[0]) / d
    lin = PlantCore(load_scenario(None, ["duration=10"]))
    assert nd == pytest.approx(physical_plant(P).D[1, 1], rel=1e-3)
    assert lin.pieces.plant_d.D[1, 1] == pytest.approx(nd, rel=1e-3)


def test_refusals() -> None:
    with pytest.raises(ConfigError, match=r"at or above plant.cut_in_wind \(3 m/s\)"):
        load_scenario(None, ["plant.model=nonlinear", "controller.pitch_min=0", "wind.mean=2.5"])
    with pytest.raises(ConfigError, match="controller.pitch_min: expected >= -3 deg"):
        load_scenario(None, ["plant.model=nonlinear"])
    with pytest.raises(ConfigError, match="plant.substep: expected sample_time"):
        load_scenario(None, ["plant.substep=0.03"])
    with pytest.raises(ConfigError, match="plant_error.dCq_dtheta: expected 0"):
        load_scenario(None, [*QUIET, "plant_error.dCq_dtheta=0.1"])
    plant = make_plant(load_scenario(None, [*QUIET, "duration=10"]))
    plant.rotor_speed()
    with pytest.raises(NonlinearPlantError, match="found TSR 5.158 at pitch 40.000 deg"):
        plant.complete(math.radians(40.0))
