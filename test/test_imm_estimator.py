"""IMM estimator on seeded closed-loop runs under standard noise (gain and delay banks)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR, OK
from hawt_fdi_common.estimator import COUNTERS
from hawt_fdi_imm.estimator import IMMEstimator, Sample
from hawt_fdi_imm.imm import IMMError

DELAY_FAULT = ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.4"]
# recommended delay-bank tuning (see the report): Q_vw = 0.1 instead of the thesis's 0.5
DELAY_TUNING = ["estimators.imm_delay.Q_vw=0.1"]


def _samples(run):
    return [
        Sample(int(s), w, a, c)
        for s, w, a, c in zip(
            run.stamps_ns, run["rotor_speed"], run["acc_nodding"], run["pitch_command"]
        )
    ]


def _run(overrides, kind, seed=1):
    cfg = load_scenario(None, overrides=overrides, seed=seed)
    run = simulate(cfg)
    est = IMMEstimator.from_config(cfg, kind)
    outs = [est.step(s) for s in _samples(run)]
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


# the fixed-threshold rules of the earlier defaults, for the tests of detection speed and
# isolation (the adaptive default is tested in test_adaptive_detector_gain_and_delay)
GAIN_CUSUM = ["estimators.imm_gain.detector=cusum"]
DELAY_PROBABILITY = ["estimators.imm_delay.detector=probability"]


def test_gain_fault_detected_and_isolated():
    cfg, run, est, outs = _run(["faults.gain.kind=abrupt"] + GAIN_CUSUM, "gain")
    t, alarm = _first_error(outs)
    assert t is not None and 150.0 <= t < 165.0, t
    # onset: the CUSUM's change-time estimate (its last zero), a few samples around the change
    assert (
        alarm.fault_type == "pitch_gain"
        and alarm.onset_time is not None
        and 148.0 <= alarm.onset_time <= t
    )
    late = [o for o in outs if o.stamp_ns * 1e-9 > 200.0]
    assert np.mean([o.values["most_likely"] == 1.0 for o in late]) > 0.95  # the sigma=2/3 mode wins
    assert abs(np.mean([o.values["pitch_gain"] for o in late]) - 2 / 3) < 0.05
    assert outs[-1].alarm.level == ERROR


def test_delay_fault_detected_and_isolated():
    cfg, run, est, outs = _run(DELAY_FAULT + DELAY_TUNING + DELAY_PROBABILITY, "delay")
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
    assert c["gap_predictions"] == 10 and c["stale_samples"] == 1 and c["command_held"] == 2
    assert c["skipped_updates"] == 2 and c["rows_skipped"] >= 2 and c["missing_inputs"] == 4
    bad = (samples[200].stamp_ns, samples[250].stamp_ns)  # missing inputs are not "OK"
    assert [o.alarm.fault_type for o in outs if o.stamp_ns in bad] == ["input_invalid"] * 2
    assert all(math.isfinite(v) for o in outs for v in o.values.values())
    assert all(o.alarm.level == OK for o in outs[-50:])


def _kw(cfg, **override):
    """Every keyword argument of IMMEstimator from the scenario, some overridden."""
    e = cfg["estimators"]["imm_gain"]
    p, c = e["probability"], e["cusum"]
    t = cfg["turbine"]
    kw = {k: e[k] for k in ("pi11", "transition", "prob_floor", "detector")}
    kw.update(threshold_raise=p["raise"], threshold_clear=p["clear"], hold=p["hold"])
    kw.update(clear_hold=p["clear_hold"], cusum_h=c["h"], cusum_warmup=c["warmup"])
    kw.update(
        Ts=cfg["sample_time"], theta_bar=t["theta_p"], Omega_bar=t["Omega_r"], V_w_bar=t["V_w"]
    )
    return {**kw, **override}


def test_protocol_kind_and_counters(gain_free):
    _, _, est, _ = gain_free
    assert est.kind == "imm_gain"
    assert set(est.counters) == set(COUNTERS)  # the one shared set of names
    assert est.counters["samples"] == est.counters["updates"] > 0


def test_bad_detection_parameters_refused():
    cfg = load_scenario(None)
    bank = IMMEstimator.from_config(cfg, "gain").bank
    with pytest.raises(IMMError, match="threshold_clear"):
        IMMEstimator(bank, **_kw(cfg, threshold_raise=0.4, threshold_clear=0.6))
    with pytest.raises(IMMError, match=r"threshold_raise: expected a probability in \(0, 1\)"):
        IMMEstimator(bank, **_kw(cfg, threshold_raise=1.0))
    with pytest.raises(IMMError, match="kind"):
        IMMEstimator.from_config(cfg, "speed")


# ---------------------------------------------------------------- likelihood-ratio CUSUM detector
def test_mode_cusum_on_constructed_likelihoods():
    """Known answer: l = -0.2 per sample before the change at t = 10, +0.5 after, h = 2.5: g passes
    2.5 on the 6th faulty sample (t = 10.5), WARN from the 3rd (g > 1.25), onset 10.0; the clear
    needs p_fault < 0.3 held 0.5 s; no evidence during the warm-up or without an update."""
    from hawt_fdi_common.alarm import WARN
    from hawt_fdi_imm.cusum import ModeCusum

    c = ModeCusum(2, 0, h=2.5, warmup_s=1.0, threshold_clear=0.3, clear_hold_s=0.5)
    levels = {}
    for k in range(200):
        t = 0.1 * k
        if t < 1.0 - 1e-9:
            ll = [0.0, 5.0]  # inside the warm-up: ignored
        elif t < 10.0 - 1e-9:
            ll = [0.0, -0.2]
        else:
            ll = [0.0, 0.5]
        levels[round(t, 1)] = c.update(t, None if k == 150 else ll, 0.9 if t >= 10.0 else 0.0)
        if round(t, 1) == 10.5:
            assert c.onset_time == pytest.approx(10.0) and c.mode == 1
    assert max(v for t, v in levels.items() if t < 10.0) == OK
    assert (
        levels[10.1] == OK
        and levels[10.2] == WARN
        and levels[10.4] == WARN
        and levels[10.5] == ERROR
    )
    assert levels[19.9] == ERROR
    # clearing: the faulty probability stays low for 0.5 s
    for k in range(6):
        lvl = c.update(20.0 + 0.1 * k, [0.0, -1.0], 0.1)
    assert lvl == OK and c.g[1] == 0.0
    with pytest.raises(ValueError, match="cusum_h"):
        ModeCusum(2, 0, h=0.0, warmup_s=0.0, threshold_clear=0.3, clear_hold_s=0.5)


def test_cusum_detector_gain_fault_and_no_false_alarm():
    """detector: cusum on seeded runs: no alarm without a fault; the sigma = 2/3 fault detected
    within 5 s, the right mode, its value as the estimate and the onset at the fault."""
    det = ["estimators.imm_gain.detector=cusum"]
    _, _, est, outs = _run(["faults.gain.kind=none"] + det, "gain", seed=3)
    assert est.detector_name == "imm_gain_cusum"
    assert max(o.alarm.level for o in outs) < ERROR
    _, _, est, outs = _run(["faults.gain.kind=abrupt"] + det, "gain", seed=3)
    t, alarm = _first_error(outs)
    assert t is not None and 150.0 <= t < 155.0, t
    assert alarm.estimate == pytest.approx(2 / 3) and "sigma=0.667" in alarm.message
    assert 149.9 <= alarm.onset_time <= 152.0
    with pytest.raises(IMMError, match="detector: expected one of"):
        IMMEstimator(est.bank, **_kw(load_scenario(None), detector="glr"))


@pytest.mark.slow
def test_adaptive_detector_gain_and_delay():
    """The adaptive default: no alarm in 10 min fault-free; sigma 1 -> 2/3 and delay 0.2 -> 0.4 s
    at 150 s detected within 120 s (campaign medians 11.6 s and 16.1 s,
    docs/evaluation/robustness.md),
    naming the right mode; the alarm stands while the fault does (one rise)."""
    for kind, fault in (("gain", ["faults.gain.kind=abrupt"]), ("delay", DELAY_FAULT)):
        _, _, est, outs = _run(["faults.gain.kind=none", "duration=600"], kind, seed=4)
        assert est.detector_name == f"imm_{kind}_adaptive"
        assert max(o.alarm.level for o in outs) < ERROR
        _, _, est, outs = _run(fault + ["duration=400"], kind, seed=4)
        t, alarm = _first_error(outs)
        assert t is not None and 150.0 <= t < 270.0, t
        assert alarm.estimate == pytest.approx(est.values[1])
        after = [o.alarm.level for o in outs if o.stamp_ns * 1e-9 >= t]
        assert min(after) == ERROR


def test_calibration_statistic_has_the_sign_of_the_evidence():
    """The calibration's l(k) = log L_fault - log L_nominal is negative on average before a gain
    fault and positive after it; cusum_alarms resets after each alarm (known answer)."""
    import lab_paths  # noqa: F401  (studies/ on sys.path)
    from calibration_imm import cusum_alarms, llr_series

    cfg = load_scenario(
        None, ["duration=200", "faults.gain.kind=abrupt", "faults.gain.start=150"], seed=2
    )
    l, level = llr_series(cfg)
    assert len(level) == len(l) == 2000
    assert l[300:1500].mean() < -0.05 and l[1600:].mean() > 0.05
    assert cusum_alarms(np.array([0.6, 0.6, -5.0, 0.6, 0.6, 0.6, 0.6]), 1.0) == [1, 4, 6]
