"""IMM estimator on seeded closed-loop runs under standard noise (gain and delay banks)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_controller.closed_loop import simulate
from hawt_fdi_imm.estimator import IMMEstimator, Sample
from hawt_fdi_imm.imm import IMMError
from hawt_fdi_kf.alarm import ERROR, OK
from hawt_plant_sim.config import load_scenario

DELAY_FAULT = ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.4"]
# recommended delay-bank tuning (see the report): Q_vw = 0.1 instead of the thesis's 0.5
DELAY_TUNING = ["estimators.imm_delay.Q_vw=0.1"]


def _samples(run):
    return [Sample(int(s), w, a, c) for s, w, a, c in zip(run.stamps_ns, run["rotor_speed"], run["acc_nodding"], run["pitch_command"])]


def _run(overrides, kind, seed=1):
    cfg = load_scenario(None, overrides=overrides, seed=seed)
    run = simulate(cfg)
    est = IMMEstimator.from_config(cfg, kind)
    outs = est.run(_samples(run))
    return cfg, run, est, outs


def _first_error(outs):
    for o in outs:
        if o.alarm.level == ERROR:
            return o.stamp_ns * 1e-9, o.alarm
    return None, None


@pytest.fixture(scope="module")
def gain_free():
    return _run(["faults.gain.kind=none"], "gain")


def test_api_and_no_false_alarm_gain(gain_free):
    cfg, run, est, outs = gain_free
    assert est.mode_names == ("sigma=1", "sigma=0.667")
    assert isinstance(est.last_probabilities, np.ndarray) and est.last_probabilities.shape == (2,)
    keys = {"p_0", "p_1", "pitch_gain", "wind_speed", "most_likely"}
    assert all(keys <= set(o.values) for o in outs)
    assert all(math.isfinite(v) for o in outs for v in o.values.values())
    assert max(o.alarm.level for o in outs) < ERROR
    assert all(o.updated for o in outs)
    sigma = np.array([o.values["pitch_gain"] for o in outs])
    assert np.median(sigma) > 0.95
    wind = np.array([o.values["wind_speed"] for o in outs])[100:]
    truth = run["wind_speed"][100:]
    vaf = 100 * (1 - np.var(truth - wind) / np.var(truth))
    assert vaf > 80.0, vaf


def test_no_false_alarm_delay():
    _, _, est, outs = _run(["faults.gain.kind=none"] + DELAY_TUNING, "delay", seed=2)
    assert est.mode_names == ("delay=0.2s", "delay=0.4s")
    assert max(o.alarm.level for o in outs) < ERROR
    assert np.median([o.values["pitch_delay"] for o in outs]) < 0.22


def test_gain_fault_detected_and_isolated():
    cfg, run, est, outs = _run(["faults.gain.kind=abrupt"], "gain")
    t, alarm = _first_error(outs)
    assert t is not None and 150.0 <= t < 165.0, t
    assert alarm.fault_type == "pitch_gain" and alarm.onset_time is not None and alarm.onset_time >= 150.0
    late = [o for o in outs if o.stamp_ns * 1e-9 > 200.0]
    assert np.mean([o.values["most_likely"] == 1.0 for o in late]) > 0.95  # the sigma=2/3 mode wins
    assert abs(np.mean([o.values["pitch_gain"] for o in late]) - 2 / 3) < 0.05
    assert outs[-1].alarm.level == ERROR


def test_delay_fault_detected_and_isolated():
    cfg, run, est, outs = _run(DELAY_FAULT + DELAY_TUNING, "delay")
    t, alarm = _first_error(outs)
    assert t is not None and 150.0 <= t < 190.0, t
    assert alarm.fault_type == "pitch_delay" and "delay=0.4s" in alarm.message
    late = [o for o in outs if o.stamp_ns * 1e-9 > 200.0]
    assert np.mean([o.values["most_likely"] == 1.0 for o in late]) > 0.9  # the 0.4 s mode wins
    assert np.mean([o.values["pitch_delay"] for o in late]) > 0.37


def test_missing_and_stale_samples(gain_free):
    cfg, run, _, _ = gain_free
    est = IMMEstimator.from_config(cfg, "gain")
    samples = _samples(run)[:400]
    outs = []
    for k, s in enumerate(samples):
        if 100 <= k < 110:
            continue  # a 1 s gap: prediction-only cycles
        if k == 200:
            s = Sample(s.stamp_ns, float("nan"), float("nan"), float("nan"))
        if k == 250:
            s = Sample(s.stamp_ns, s.rotor_speed, s.acc_nodding, float("nan"))
        outs.append(est.step(s))
        if k == 300:
            outs.append(est.step(s))  # duplicate stamp
    c = est.counters
    assert c["gap_predictions"] == 10 and c["stale_samples"] == 1 and c["missing_command"] == 2
    assert c["skipped_updates"] == 2 and c["rows_skipped"] >= 2
    assert all(math.isfinite(v) for o in outs for v in o.values.values())
    assert all(o.alarm.level == OK for o in outs[-50:])


def test_bad_detection_parameters_refused():
    cfg = load_scenario(None)
    bank = IMMEstimator.from_config(cfg, "gain").bank
    with pytest.raises(IMMError, match="threshold_clear"):
        IMMEstimator(bank, pi11=0.999, threshold_raise=0.4, threshold_clear=0.6)
    with pytest.raises(IMMError, match=r"threshold_raise: expected a probability in \(0, 1\)"):
        IMMEstimator(bank, pi11=0.999, threshold_raise=1.0)
    with pytest.raises(IMMError, match="kind"):
        IMMEstimator.from_config(cfg, "speed")
