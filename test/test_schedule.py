"""The estimators' model scheduled on the operating point (hawt_fdi_kf.schedule): on the
nonlinear rotor, sigma-hat reads the actuator's gain at any mean wind, not the rotor's
sensitivity there."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_fdi_kf.augmented import augment, estimator_series, r_smn
from hawt_fdi_kf.schedule import Schedule
from hawt_turbine.operating_point import linearized_parameters
from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.rotor_table import load_table

NONLINEAR = ["plant.model=nonlinear", "controller.pitch_min=0", "faults.gain.kind=none"]
SCHEDULED = ["estimator_model.schedule=operating_point"]


def _run(kind: str, overrides: list[str]):
    cfg = load_scenario(None, overrides)
    out = run_estimator(make_estimator(kind, cfg), simulate(cfg))
    col = 2 if kind == "kf" else -3
    return out.time, out.values[:, col], out.level, out.column("wind_speed")


def test_the_design_point_grid_model_is_the_thesis_model():
    cfg = load_scenario(None, [])
    R = r_smn(cfg, "mimo")
    p = linearized_parameters(TurbineParameters(), load_table("thesis_6mw"), 14.53)
    fixed = augment(estimator_series(cfg), "mimo", 0.08, R, with_sigma=True, Psi=2e-4)
    sched = augment(estimator_series(cfg, params=p), "mimo", 0.08, R, with_sigma=True, Psi=2e-4)
    # the table reproduces section 3.4 to 3e-4 (test_rotor_table): so do the matrices
    for a, b in ((fixed.A, sched.A), (fixed.C, sched.C), (fixed.Bu, sched.Bu)):
        np.testing.assert_allclose(b, a, rtol=2e-3, atol=2e-3 * np.abs(a).max())


def test_grid_starts_above_rated_and_points_are_cached():
    sch = Schedule(load_scenario(None, SCHEDULED), lambda params: params)
    assert 12.3 < sch.V_min < 12.6  # rated wind of the thesis rotor: 12.29 m/s
    assert sch.point(3) is sch.point(3)
    assert sch.index(5.0) == 0 and sch.index(1e3) == sch.n


@pytest.mark.parametrize("wind", [18.0, 24.0])
def test_scheduled_sigma_reads_the_gain_where_the_fixed_model_reads_the_rotor(wind):
    base = [*NONLINEAR, "duration=300", f"wind.mean={wind}"]
    t, fixed, _, _ = _run("kf", base)
    t, sched, level, _ = _run("kf", base + SCHEDULED)
    late = t > 100
    assert abs(np.mean(sched[late]) - 1.0) < 0.05
    assert np.mean(fixed[late]) > 1.1  # the rotor's dF/dtheta (1.16x at 18 m/s) shows through
    assert not np.any(level >= 2)


@pytest.mark.parametrize("kind", ["kf", "imm_gain"])
def test_scheduled_estimators_detect_a_gain_loss_at_18_ms(kind):
    fault = ["faults.gain.kind=abrupt", "faults.gain.value=0.6", "faults.gain.start=150"]
    t, est, level, _ = _run(kind, [*NONLINEAR, "duration=300", "wind.mean=18", *SCHEDULED, *fault])
    assert not np.any(level[t < 150] >= 2)
    first = t[np.argmax(level >= 2)]
    assert 150 < first < 170
    assert abs(np.mean(est[t > 200]) - (0.6 if kind == "kf" else 2 / 3)) < 0.05


def test_the_operating_point_follows_a_ramp_without_jumps_or_bias():
    ramp = ["duration=600", "wind.mean=16", "wind.mean_profile=[[0, 16], [100, 16], [500, 22]]"]
    t, sigma, level, wind = _run("kf", [*NONLINEAR, *ramp, *SCHEDULED])
    assert not np.any(level >= 2)
    # the bias of each 100 s along the ramp (16 -> 22 m/s), the issue's +-0.1
    for start in range(100, 600, 100):
        window = (t >= start) & (t < start + 100)
        assert abs(np.mean(sigma[window]) - 1.0) < 0.1, start
    # the grid switches re-express the state: no jump in the wind estimate beyond turbulence
    assert np.max(np.abs(np.diff(wind[t > 20]))) < 1.0


def test_a_wind_without_a_steady_state_ends_the_grid_instead_of_failing(monkeypatch):
    import hawt_fdi_kf.schedule as schedule
    from hawt_turbine.operating_point import OperatingPointError

    real = schedule.full_load_equilibrium

    def beyond_20(params, table, V, *a, **k):
        if V > 20.0:
            raise OperatingPointError(f"no steady state at {V} m/s")
        return real(params, table, V, *a, **k)

    monkeypatch.setattr(schedule, "full_load_equilibrium", beyond_20)
    sch = Schedule(load_scenario(None, SCHEDULED), lambda params: params)
    pt = sch.point(sch.index(30.0))
    assert 19.7 < pt.V <= 20.0 and sch.index(30.0) == sch.n
