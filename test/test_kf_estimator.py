import math

import numpy as np
from hawt_analysis.stats import vaf
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR, OK, WARN
from hawt_fdi_common.estimator import COUNTERS, Sample
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_fdi_kf.estimator import KFEstimator


def run_kf(cfg):
    """The KF over the closed-loop run of ``cfg``: (run, outputs)."""
    run = simulate(cfg)
    return run, run_estimator(make_estimator("kf", cfg), run)


def test_fault_free_no_error_default_detector():
    cfg = load_scenario(None, ["seed=11", "faults.gain.kind=none"])
    _, o = run_kf(cfg)
    assert not (o.level == ERROR).any()
    assert all(
        np.isfinite(o.column(k)).all() for k in ("wind_speed", "pitch_gain", "pitch_gain_std")
    )


def test_abrupt_fault_detected_and_identified():
    cfg = load_scenario(None, ["seed=2", "estimators.kf.detector=threshold"])
    run, o = run_kf(cfg)
    t, lv = o.time, o.level
    assert not (lv[t < 150] == ERROR).any()
    assert (lv[t >= 150] == ERROR).any()
    assert abs(o.column("pitch_gain")[t > 240].mean() - 2 / 3) < 0.05
    assert vaf(run["wind_speed"], o.column("wind_speed")) > 90


def test_nan_measurement_skips_update_and_counts():
    cfg = load_scenario(None, ["duration=20", "noise.enabled=false"])
    run = simulate(cfg)
    est = KFEstimator.from_config(cfg)
    for k, st in enumerate(run.stamps_ns.tolist()):
        rs, acc, cmd = run["rotor_speed"][k], run["acc_nodding"][k], run["pitch_command"][k]
        if k == 50:
            rs, acc = math.nan, math.nan
        if k == 60:
            acc = math.inf
        if k == 70:
            cmd = math.nan
        o = est.step(Sample(st, rs, acc, cmd))
        assert all(math.isfinite(v) for v in o.values.values())
        if k == 50:
            assert not o.updated
        if k in (50, 60, 70):  # a sample missing or refusing an input is not "OK, no fault"
            assert o.alarm.fault_type == "input_invalid" and o.alarm.level == WARN, (k, o.alarm)
        if k in (51, 71):
            assert o.alarm.level == OK, (k, o.alarm)
        if k == 60:
            assert o.updated and o.values["innovation_acc_nodding"] == 0.0
    c = est.counters
    assert c["rows_skipped"] == 3 and c["skipped_updates"] == 1  # k=50: both rows, k=60: one
    assert c["command_held"] == 1 and c["updates"] == len(run.stamps_ns) - 1
    assert c["missing_inputs"] == 3 and c["rejected_inputs"] == 1
    assert c["samples"] == len(run.stamps_ns) and c["resets"] == c["non_finite_outputs"] == 0


def test_wind_only_config_gain_is_one():
    cfg = load_scenario(None, ["duration=30", "estimators.kf.config=wind"])
    _, o = run_kf(cfg)
    assert np.all(o.column("pitch_gain") == 1.0) and np.all(o.column("pitch_gain_std") == 0.0)
    assert np.isfinite(o.column("wind_speed")).all()


COUNTER_NAMES = set(COUNTERS)  # the one shared set of names


def test_protocol_counters_stale_and_reset():
    cfg = load_scenario(None, ["duration=10", "estimators.kf.detector=threshold"])
    run = simulate(cfg)
    est = KFEstimator.from_config(cfg)
    assert est.kind == "kf"
    assert set(est.counters) == COUNTER_NAMES and not any(est.counters.values())
    rows = list(zip(run.stamps_ns.tolist(), run["rotor_speed"], run["acc_nodding"],
                    run["pitch_command"]))  # fmt: skip
    first = [est.advance(*r)[0] for r in rows[:20]]
    assert len(first[0]) == len(est.output_keys) == 6
    o = est.step(Sample(*rows[20]))
    assert list(o.values) == list(est.output_keys) and o.stamp_ns == rows[20][0]
    est.reset()
    assert [est.advance(*r)[0] for r in rows[:20]] == first
    values, alarm, updated = est.advance(*rows[19])  # the same stamp again: stale, refused
    assert est.counters["stale_samples"] == 1 and not updated and values == first[-1]
    assert alarm.level == WARN and alarm.fault_type == "input_invalid"
    est.reset()
    assert [est.advance(*r)[0] for r in rows[:20]] == first  # the same numbers after reset
    assert est.counters["stale_samples"] == 1  # counters are not reset


def test_non_finite_output_resets_the_filter():
    cfg = load_scenario(None, ["duration=10"])
    run = simulate(cfg)
    est = KFEstimator.from_config(cfg)
    stamps = run.stamps_ns.tolist()
    for k in range(30):
        if k == 20:
            est.kf.P[:] = np.nan  # a filter gone bad: S not positive definite, NaN outputs
        values, _, updated = est.advance(
            stamps[k], run["rotor_speed"][k], run["acc_nodding"][k], 0.1
        )
        assert all(math.isfinite(v) for v in values)
        assert updated == (k != 20)
    assert np.isfinite(est.kf.P).all()  # reset to P0, then stepped on
    c = est.counters
    assert c["resets"] == 1 and c["non_finite_outputs"] == 1
    assert c["updates"] == 29 and c["skipped_updates"] == 1 and c["rows_skipped"] == 0


def test_from_config_reads_only_the_scenario():
    """Every KF parameter comes from the scenario: a change shows in the filter."""
    base = KFEstimator.from_config(load_scenario(None))
    cfg = load_scenario(None, ["estimators.kf.P0_vw=4.0", "estimators.kf.R_scale=2.0"])
    est = KFEstimator.from_config(cfg)
    iw = est.model.wind_index
    assert est.P0[iw, iw] == 4.0 and base.P0[iw, iw] == cfg["estimators"]["kf"]["P0_vw"] / 4.0
    np.testing.assert_allclose(est.model.R, 2.0 * base.model.R)
