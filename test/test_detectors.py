import copy
import math

import lab_paths  # noqa: F401  (studies/ on sys.path)
import numpy as np
import pytest
from calibration_kf import calibrate
from hawt_common.config import defaults
from hawt_fdi_common.alarm import ERROR, OK, WARN
from hawt_fdi_common.detectors import (
    AdaptiveGainDetector,
    DerivativeDetector,
    GainCusumDetector,
    HoldHysteresis,
    IncrementCusumDetector,
    ThresholdDetector,
    cusum_threshold,
    long_run_variance,
    make_detector,
    siegmund_arl,
)

TS = 0.1
KF = defaults()["estimators"]["kf"]  # the schema's defaults, the only source of them


# GainCusumDetector's arguments and the scenario paths (in estimators.kf) make_detector reads
CUSUM_KEYS = {
    "mtbfa_hours": "cusum.mtbfa_hours",
    "shift": "cusum.shift",
    "beta": "cusum.beta",
    "z_var": "cusum.z_var",
    "mean_vsg": "cusum.mean_vsg",
    "warmup_s": "cusum.warmup",
    "h": "cusum.h",
    "threshold_clear": "threshold.clear",
    "hold": "threshold.hold",
}


def _with(kf: dict, paths: dict) -> dict:
    """A copy of the KF section ``kf`` with the values of ``paths`` ({"cusum.h": 9.0})."""
    out = copy.deepcopy(kf)
    for path, value in paths.items():
        section, key = path.split(".")
        out[section][key] = value
    return out


def gain_cusum(Ts: float = TS, **kw) -> GainCusumDetector:
    """The default detector (make_detector) with the schema's defaults except ``kw``."""
    kf = _with({**KF, "detector": "cusum"}, {CUSUM_KEYS[k]: v for k, v in kw.items()})
    return make_detector(kf, Ts)


def test_hold_hysteresis():
    h = HoldHysteresis(0.5, 0.3)
    lv = [h.update(k * TS, 10 <= k < 30, k >= 30) for k in range(40)]
    assert lv[9] == OK and lv[10] == WARN and lv[14] == WARN and lv[15] == ERROR
    assert lv[32] == ERROR and lv[33] == OK
    assert h.onset_time is None


def test_threshold_delay_and_hysteresis():
    d = ThresholdDetector(threshold_raise=0.8, threshold_clear=0.9, hold=0.5)
    sig = np.r_[
        np.ones(50), np.linspace(1, 2 / 3, 10), np.full(50, 2 / 3), np.full(20, 0.85), np.ones(20)
    ]
    out = [d.update(k * TS, s) for k, s in enumerate(sig)]
    first_below = int(np.argmax(sig < 0.8))
    first_err = next(k for k, o in enumerate(out) if o.level == ERROR)
    assert first_err - first_below == 5
    assert out[first_err].fault_type == "pitch_gain" and out[first_err].onset_time == pytest.approx(
        first_below * TS
    )
    assert all(o.level == ERROR for o in out[first_err:130])  # 0.85 is between raise and clear
    assert out[-1].level == OK


def test_derivative():
    d = DerivativeDetector(derivative_threshold=-1.0, threshold_clear=0.9, hold=0.0)
    sig = np.r_[np.ones(10), 0.8, np.full(10, 0.8)]
    out = [d.update(k * TS, s) for k, s in enumerate(sig)]
    assert (
        out[9].level == OK and out[10].level == ERROR and out[10].onset_time == pytest.approx(1.0)
    )


def test_increment_cusum_known_delay_and_onset():
    det = IncrementCusumDetector(
        mtbfa_hours=1000, shift=1.0, lrv=1.0, Ts=TS, threshold_clear=0.9, hold=0.5
    )
    z = np.r_[np.zeros(100), -np.full(100, 2.0)]
    out = [det.update(k * TS, 0.7 if k >= 100 else 1.0, zk) for k, zk in enumerate(z)]
    first = next(k for k, o in enumerate(out) if o.level == ERROR)
    assert (
        first - 100 + 1 == int(np.floor(det.h / 1.5)) + 1
    )  # increments 1*2 - 0.5 = 1.5 per sample
    assert out[first].onset_time == pytest.approx(10.0)  # first sample after the last zero


def test_cusum_threshold_matches_arl_on_white_noise():
    shift = 1.0
    arl0 = 2000.0
    h = cusum_threshold(arl0, shift)
    assert siegmund_arl(h, -0.5, 1.0) == pytest.approx(arl0, rel=1e-6)
    rng = np.random.default_rng(3)
    n = 400_000
    w = rng.standard_normal(n)
    g, alarms = 0.0, 0
    for v in (shift * w - 0.5 * shift * shift).tolist():
        g = max(0.0, g + v)
        if g > h:
            alarms += 1
            g = 0.0
    expected = n / arl0
    assert 0.6 * expected < alarms < 1.6 * expected


def test_long_run_variance_ar1():
    rng = np.random.default_rng(0)
    e = rng.standard_normal(200_000)
    x = np.empty_like(e)
    x[0] = 0.0
    for k in range(1, len(e)):
        x[k] = 0.5 * x[k - 1] + e[k]
    assert long_run_variance(x, 60) == pytest.approx(1 / (1 - 0.5) ** 2, rel=0.1)


# --- GainCusumDetector -----------------------------------------------------------------------


def _model_trace(n, rng, beta, z_var, sv, sigma_true, s0=1.0):
    """(sigma_hat, z) following the detector's model:
    z(k) ~ N((sigma_true(k) - s(k-1)) beta sv(k), z_var), s(k) = s(k-1) + sv(k) z(k)."""
    s = np.empty(n)
    z = np.empty(n)
    prev = s0
    for k in range(n):
        z[k] = (sigma_true[k] - prev) * beta * sv[k] + math.sqrt(z_var) * rng.standard_normal()
        s[k] = prev + sv[k] * z[k]
        prev = s[k]
    return s, z


def _gauss_llr(z, m1, m0, var):
    return (-((z - m1) ** 2) + (z - m0) ** 2) / (2.0 * var)


def test_gain_cusum_llr_delay_and_onset_on_constructed_trace():
    # deterministic trace: sigma_hat constant 1 until k = 100, then falls by 0.01 per sample with
    # z = -1 (so sqrt(v) = 0.01); the expected alarm is the first k where the cumulated Gaussian
    # LLR exceeds h
    beta, z_var, shift = 100.0, 0.25, 1.0 / 3.0
    det = gain_cusum(
        mtbfa_hours=10.0, shift=shift, beta=beta, z_var=z_var, mean_vsg=1e-4, Ts=TS, warmup_s=0.0
    )
    n = 160
    z = np.r_[
        np.full(100, 1e-9), -np.ones(n - 100)
    ]  # z != 0: a measurement update without information
    sig = np.r_[np.ones(100), 1.0 - 0.01 * np.arange(1, n - 99)]
    out = [det.update(k * TS, s, zk) for k, (s, zk) in enumerate(zip(sig, z))]
    g, first_exp = 0.0, None
    for k in range(100, n):
        c = beta * 0.01
        m0 = (1.0 - sig[k - 1]) * c
        g = max(0.0, g + _gauss_llr(z[k], m0 - shift * c, m0, z_var))
        if g > det.h:
            first_exp = k
            break
    assert all(o.level == OK for o in out[:100])
    first = next(k for k, o in enumerate(out) if o.level == ERROR)
    assert first == first_exp and 100 < first < 130
    assert out[first].fault_type == "pitch_gain" and out[first].onset_time == pytest.approx(10.0)
    assert out[first].estimate == pytest.approx(sig[first])
    assert any(o.level == WARN for o in out[100:first])


def test_gain_cusum_known_number_of_alarms_and_clearing():
    # two faults (sigma 2/3 for 20 s) separated by 40 s of nominal operation, model-consistent noise
    rng = np.random.default_rng(5)
    beta, z_var, sv = 120.0, 0.24, 0.014
    n = 1500
    sigma_true = np.ones(n)
    sigma_true[300:500] = 2.0 / 3.0
    sigma_true[900:1100] = 2.0 / 3.0
    s, z = _model_trace(n, rng, beta, z_var, np.full(n, sv), sigma_true)
    det = gain_cusum(
        mtbfa_hours=1000.0,
        shift=1.0 / 3.0,
        beta=beta,
        z_var=z_var,
        mean_vsg=sv * sv,
        Ts=TS,
        threshold_clear=0.9,
        hold=0.5,
    )
    lv = np.array([det.update(k * TS, a, b).level for k, (a, b) in enumerate(zip(s, z))])
    rises = np.flatnonzero((lv[1:] == ERROR) & (lv[:-1] != ERROR)) + 1
    assert len(rises) == 2
    assert 300 < rises[0] < 330 and 900 < rises[1] < 930  # delay < 3 s
    assert lv[490] == ERROR and lv[650] == OK and lv[1090] == ERROR and lv[-1] == OK
    # cleared only after sigma_hat > 0.9 for 0.5 s
    k_clear = int(np.flatnonzero(lv[501:] == OK)[0]) + 501
    above = s > 0.9
    assert np.all(above[k_clear - 5 : k_clear + 1]) and not np.all(above[k_clear - 6 : k_clear])


def test_gain_cusum_threshold_matches_arl_on_white_noise():
    # under the model with constant sqrt(v) the LLR increments are i.i.d. N(-b^2/2, b^2): the CUSUM
    # is the textbook Gaussian one and its ARL0 must match Siegmund's approximation used for h
    rng = np.random.default_rng(11)
    beta, z_var, sv, shift = 120.0, 0.24, 0.012, 1.0 / 3.0
    arl0 = 1500.0
    det = gain_cusum(
        mtbfa_hours=arl0 * TS / 3600.0,
        shift=shift,
        beta=beta,
        z_var=z_var,
        mean_vsg=sv * sv,
        Ts=TS,
        threshold_clear=0.5,
        hold=0.0,
        warmup_s=0.0,
    )
    b = shift * beta * sv / math.sqrt(z_var)
    assert det.b_eff == pytest.approx(b)
    assert siegmund_arl(det.h, -0.5 * b * b, b) == pytest.approx(arl0, rel=1e-6)
    n = 300_000
    s, z = _model_trace(n, rng, beta, z_var, np.full(n, sv), np.ones(n))
    lv = np.array(
        [det.update(k * TS, a, c).level for k, (a, c) in enumerate(zip(s.tolist(), z.tolist()))]
    )
    alarms = int(np.sum((lv[1:] == ERROR) & (lv[:-1] != ERROR)))
    expected = n / (arl0 + 1.0)  # one sample to clear (hold 0)
    assert 0.75 * expected < alarms < 1.33 * expected


def test_calibration_recovers_model_constants():
    rng = np.random.default_rng(2)
    beta, z_var = 110.0, 0.23
    n = 60_000
    sv = 0.004 + 0.02 * np.abs(np.sin(np.arange(n) * 0.01))  # time-varying information
    traces = [_model_trace(n, rng, beta, z_var, sv, np.ones(n)) for _ in range(2)]
    cal = calibrate(traces, TS, burn_s=10.0)
    assert cal["beta"] == pytest.approx(beta, rel=0.08)
    assert cal["z_var"] == pytest.approx(z_var, rel=0.03)
    assert cal["mean_vsg"] == pytest.approx(np.mean(sv[100:] ** 2), rel=0.02)


def test_make_detector_default_is_adaptive_and_cusum_selectable():
    assert isinstance(make_detector(KF, TS), AdaptiveGainDetector)
    kf = _with(dict(KF, detector="cusum"), {"cusum.mtbfa_hours": 10.0})
    d = make_detector(kf, TS)
    assert isinstance(d, GainCusumDetector) and d.beta == KF["cusum"]["beta"]
    assert d.h == pytest.approx(cusum_threshold(10.0 * 36000.0, d.b_eff))
    assert isinstance(make_detector(dict(kf, detector="threshold"), TS), ThresholdDetector)
    assert isinstance(make_detector(dict(kf, detector="cusum_z"), TS), IncrementCusumDetector)
    assert make_detector(_with(kf, {"cusum.h": 9.0}), TS).h == 9.0
    # every parameter comes from the scenario: a missing one is an error, not a hidden default
    z = {k: v for k, v in kf["cusum_z"].items() if k != "lrv"}
    with pytest.raises(KeyError, match="lrv"):
        make_detector(dict(kf, detector="cusum_z", cusum_z=z), TS)


def test_gain_cusum_closed_loop_default_fault():
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate
    from hawt_fdi_common.run import make_estimator, run_estimator

    cfg = load_scenario(None, ["seed=3", "duration=200"])
    kf = cfg["estimators"]["kf"]
    kf["detector"] = "cusum"
    kf["cusum"].update(mtbfa_hours=10.0, shift=1.0 / 3.0)
    o = run_estimator(make_estimator("kf", cfg), simulate(cfg))
    t, lv = o.time, o.level
    assert not np.any(lv[t < 150.0] == ERROR)
    first = t[np.argmax(lv == ERROR)]
    assert 150.0 < first < 155.0


def test_gain_cusum_warmup_ignores_startup_transient():
    # the same falling trace as a fault, but in the first warmup_s seconds: no evidence, no alarm
    sig = np.r_[
        1.0 - 0.01 * np.arange(1, 31), np.full(30, 0.7), np.linspace(0.7, 1.0, 30), np.ones(200)
    ]
    z = np.r_[-np.ones(30), np.zeros(260)]
    for warmup, expect_alarm in ((10.0, False), (0.0, True)):
        det = gain_cusum(mtbfa_hours=10.0, Ts=TS, warmup_s=warmup)
        lv = [det.update(k * TS, s, zk).level for k, (s, zk) in enumerate(zip(sig, z))]
        assert (ERROR in lv) == expect_alarm
        assert lv[-1] == OK


def test_gain_cusum_reset_sample_carries_no_evidence():
    # an estimator reset passes z = 0 and then restarts sigma_hat: the jump is not one increment
    det = gain_cusum(mtbfa_hours=10.0, Ts=TS, warmup_s=0.0)
    det.update(0.0, 1.0, 0.1)
    det.update(0.1, 1.0, 0.0)
    det.update(0.2, 0.5, -0.01)  # would imply sqrt(v) = 50 and a huge LLR
    assert det.llr == 0.0 and det.g == 0.0
    det.update(0.3, 0.49, -1.0)
    assert det.llr > 0.0
