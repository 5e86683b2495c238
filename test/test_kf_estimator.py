import math

import numpy as np
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR
from hawt_fdi_common.estimator import Sample
from hawt_fdi_kf.estimator import KFEstimator, run_offline


def test_fault_free_no_error_default_detector():
    cfg = load_scenario(None, ["seed=11", "faults.gain.kind=none"])
    o = run_offline(cfg)
    assert not (o["level"] == ERROR).any()
    assert all(np.isfinite(o[k]).all() for k in ("wind_speed", "pitch_gain", "pitch_gain_std"))


def test_abrupt_fault_detected_and_identified():
    cfg = load_scenario(None, ["seed=2", "estimators.kf.detector=threshold"])
    o = run_offline(cfg)
    t, lv = o["time"], o["level"]
    assert not (lv[t < 150] == ERROR).any()
    assert (lv[t >= 150] == ERROR).any()
    assert abs(o["pitch_gain"][t > 240].mean() - 2 / 3) < 0.05
    vaf = 100 * (
        1
        - np.var(simulate(cfg)["wind_speed"] - o["wind_speed"])
        / np.var(simulate(cfg)["wind_speed"])
    )
    assert vaf > 90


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
        if k == 60:
            assert o.updated and o.values["innovation_acc_nodding"] == 0.0
    c = est.counters
    assert c["rows_skipped"] == 3 and c["skipped_updates"] == 1  # k=50: both rows, k=60: one
    assert c["command_held"] == 1 and c["updates"] == len(run.stamps_ns) - 1
    assert c["samples"] == len(run.stamps_ns) and c["resets"] == c["non_finite_outputs"] == 0


def test_wind_only_config_gain_is_one():
    cfg = load_scenario(None, ["duration=30", "estimators.kf.config=wind"])
    o = run_offline(cfg)
    assert np.all(o["pitch_gain"] == 1.0) and np.all(o["pitch_gain_std"] == 0.0)
    assert np.isfinite(o["wind_speed"]).all()
