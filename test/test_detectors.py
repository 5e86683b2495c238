import numpy as np
import pytest
from hawt_fdi_kf.alarm import ERROR, OK, WARN
from hawt_fdi_kf.detectors import (
    CusumDetector,
    DerivativeDetector,
    HoldHysteresis,
    ThresholdDetector,
    cusum_threshold,
    long_run_variance,
    siegmund_arl,
)

TS = 0.1


def test_hold_hysteresis():
    h = HoldHysteresis(0.5, 0.3, TS)
    lv = [h.update(k * TS, 10 <= k < 30, k >= 30) for k in range(40)]
    assert lv[9] == OK and lv[10] == WARN and lv[14] == WARN and lv[15] == ERROR
    assert lv[32] == ERROR and lv[33] == OK
    assert h.onset_time is None


def test_threshold_delay_and_hysteresis():
    d = ThresholdDetector(0.8, 0.9, 0.5, TS)
    sig = np.r_[np.ones(50), np.linspace(1, 2 / 3, 10), np.full(50, 2 / 3), np.full(20, 0.85), np.ones(20)]
    out = [d.update(k * TS, s) for k, s in enumerate(sig)]
    first_below = int(np.argmax(sig < 0.8))
    first_err = next(k for k, o in enumerate(out) if o.level == ERROR)
    assert first_err - first_below == 5
    assert out[first_err].fault_type == "pitch_gain" and out[first_err].onset_time == pytest.approx(first_below * TS)
    assert all(o.level == ERROR for o in out[first_err:130])  # 0.85 is between raise and clear
    assert out[-1].level == OK


def test_derivative():
    d = DerivativeDetector(-1.0, 0.9, 0.0, TS)
    sig = np.r_[np.ones(10), 0.8, np.full(10, 0.8)]
    out = [d.update(k * TS, s) for k, s in enumerate(sig)]
    assert out[9].level == OK and out[10].level == ERROR and out[10].onset_time == pytest.approx(1.0)


def test_cusum_known_delay_and_onset():
    det = CusumDetector(mtbfa_hours=1000, shift=1.0, Ts=TS)
    z = np.r_[np.zeros(100), -np.full(100, 2.0)]
    out = [det.update(k * TS, 0.7 if k >= 100 else 1.0, zk) for k, zk in enumerate(z)]
    first = next(k for k, o in enumerate(out) if o.level == ERROR)
    assert first - 100 + 1 == int(np.floor(det.h / 1.5)) + 1  # increments 1*2 - 0.5 = 1.5 per sample
    assert out[first].onset_time == pytest.approx(9.9)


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
