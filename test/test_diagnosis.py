"""One diagnosis per turbine (hawt_fdi_diag): the residual models are the plant's physics, and
the diagnosis isolates sensor faults from actuator faults, a gain from a delay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_diag.diagnoser import ERROR, Diagnoser
from hawt_fdi_diag.residuals import Actuator, Learned, chi2_threshold, cusum_threshold
from hawt_turbine.linear import pitch_actuator
from hypothesis import given, settings
from hypothesis import strategies as st

T_FAULT = 150.0
S = "faults.sensors"
COLUMNS = ("rotor_speed", "generator_speed", "acc_nodding", "pitch_command", "pitch_angle")


def _run(*overrides: str, duration: float = 300.0):
    cfg = load_scenario(None, [f"duration={duration}", "faults.gain.kind=none", *overrides])
    return cfg, simulate(cfg)


def _first_error(cfg, run):
    d = Diagnoser(cfg)
    for stamp, row in zip(run.stamps_ns, zip(*(run[c] for c in COLUMNS))):
        diag = d.diagnose(int(stamp), *map(float, row))
        if diag.level == ERROR:
            return diag, stamp * 1e-9
    return None, None


@pytest.mark.parametrize(
    ("actuator", "atol"), [("pade", 1e-12), ("transport", 1e-12), ("second_order", 2e-4)]
)
def test_the_actuator_model_predicts_the_pitch_sensor(actuator, atol):
    # the diagnosis's discrete model (ZOH) against the plant's own integration (the Pade
    # block in the injector, the delay line and the 2nd-order actuator at the fine step)
    cfg, run = _run("noise.enabled=false", f"actuator.model={actuator}", duration=100.0)
    model = Actuator(pitch_actuator(actuator, 0.2, 0.1, 11.11, 0.6))
    pred = np.array([model.step(float(u))[0] for u in run["pitch_command"]])
    np.testing.assert_allclose(pred, run["pitch_angle"], atol=atol)
    assert np.std(run["pitch_angle"]) > 100 * atol  # the pitch did move


def test_fault_free_is_no_diagnosis():
    cfg, run = _run("seed=2", duration=600.0)
    assert _first_error(cfg, run) == (None, None)


@pytest.mark.parametrize(
    ("overrides", "expected", "within"),
    [
        ([f"{S}.rotor_speed.kind=gain", f"{S}.rotor_speed.value=1.1"], "rotor_speed_sensor", 1.0),
        ([f"{S}.generator_speed.kind=gain", f"{S}.generator_speed.value=1.1"],
         "generator_speed_sensor", 1.0),  # fmt: skip
        ([f"{S}.generator_speed.kind=stuck"], "generator_speed_sensor", 1.0),
        ([f"{S}.pitch_angle.kind=stuck"], "pitch_sensor", 1.0),
        ([f"{S}.accelerometer.kind=stuck"], "accelerometer", 1.0),
        ([f"{S}.accelerometer.kind=offset", f"{S}.accelerometer.value=0.05"], "accelerometer",
         30.0),  # fmt: skip
        ([f"{S}.pitch_angle.kind=gain", f"{S}.pitch_angle.value=1.2"], "pitch_sensor", 40.0),
        (["faults.gain.kind=abrupt", "faults.gain.value=0.6"], "pitch_gain", 45.0),
        (["faults.delay.kind=abrupt", "faults.delay.value=0.4"], "pitch_delay", 30.0),
    ],
    ids=["rotor_gain", "generator_gain", "generator_stuck", "pitch_stuck", "acc_stuck",
         "acc_offset", "pitch_sensor_gain", "actuator_gain", "actuator_delay"],  # fmt: skip
)
def test_each_fault_is_diagnosed_as_itself(overrides, expected, within):
    starts = [f"{o.split('.kind=')[0]}.start={T_FAULT}" for o in overrides if ".kind=" in o]
    cfg, run = _run(*overrides, *starts)
    diag, at = _first_error(cfg, run)
    assert diag is not None and diag.fault_type == expected, diag
    assert T_FAULT <= at <= T_FAULT + within
    assert diag.onset_time >= T_FAULT - 1.0


def test_without_a_pitch_sensor_the_kf_still_diagnoses_a_gain_fault():
    cfg, run = _run("faults.gain.kind=abrupt", "faults.gain.value=0.6",
                    f"faults.gain.start={T_FAULT}")  # fmt: skip
    run.signals["pitch_angle"] = np.full(len(run.stamps_ns), np.nan)  # an older bag
    run.signals["generator_speed"] = np.full(len(run.stamps_ns), np.nan)
    diag, at = _first_error(cfg, run)
    assert diag is not None and diag.fault_type == "pitch_gain" and at > T_FAULT


def test_learned_statistics_converge_and_thresholds_follow_the_rate():
    rng = np.random.default_rng(0)
    est = Learned(0.0, 1.0, memory=2000.0, prior_weight=10.0)
    for x in rng.normal(0.5, 0.1, 20000):
        est.update(float(x))
    assert est.mean == pytest.approx(0.5, abs=0.01)
    assert math.sqrt(est.var) == pytest.approx(0.1, rel=0.1)
    assert chi2_threshold(1e4, 0.1) > chi2_threshold(1.0, 0.1) > 0
    assert cusum_threshold(1e4, 0.1) == pytest.approx(math.log(3.6e8))


FINITE_OR_NOT = st.one_of(st.floats(-1e3, 1e3), st.just(math.nan), st.just(math.inf))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(*[FINITE_OR_NOT] * 5), min_size=1, max_size=60))
def test_any_readings_give_a_diagnosis_never_an_exception(rows):
    d = Diagnoser(load_scenario(None))
    for k, row in enumerate(rows):
        diag = d.diagnose(k * 100_000_000, *row)
        assert diag.level in (0, 1, 2)
        assert isinstance(diag.fault_type, str) and math.isfinite(diag.confidence)


def test_an_implausible_burst_is_missing_input_and_poisons_nothing():
    # five samples of 1e308 / inf in the pitch reading at 100 s, then a real delay fault: the
    # burst is refused as missing (no diagnosis), and the pitch relation still names the fault
    cfg, run = _run("faults.delay.kind=abrupt", "faults.delay.value=0.4",
                    f"faults.delay.start={T_FAULT}")  # fmt: skip
    pitch = run.signals["pitch_angle"]
    pitch[1000:1005] = [1e308, -1e308, math.inf, -math.inf, 1e308]
    d = Diagnoser(cfg)
    diags = [d.diagnose(int(s), *map(float, row))
             for s, row in zip(run.stamps_ns, zip(*(run[c] for c in COLUMNS)))]  # fmt: skip
    t = run.stamps_ns * 1e-9
    assert all(g.level < ERROR for g, ti in zip(diags, t) if ti < T_FAULT)
    assert np.isfinite(d.pitch.sums).all() and np.isfinite(d.pitch.cusum).all()
    first = next(g for g in diags if g.level == ERROR)
    assert first.fault_type == "pitch_delay"
