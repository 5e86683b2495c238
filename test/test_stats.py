"""Statistics of hawt_analysis.stats on constructed traces with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawt_analysis import stats

TS = 0.1


def _trace(n: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """100 s at 10 Hz: ERROR in [10.0, 12.0) and [30.0, 30.5) (false alarms, fault-free),
    WARN at 59.0, fault onset at 60 s, ERROR from 62.3 s to 80 s (fault ends at 75 s)."""
    t = np.arange(n) * TS
    lv = np.zeros(n, dtype=int)
    lv[100:120] = 2
    lv[300:305] = 2
    lv[590] = 1
    lv[623:800] = 2
    return t, lv


def test_alarm_times_are_rising_edges():
    t, lv = _trace()
    assert np.allclose(stats.alarm_times(t, lv), [10.0, 30.0, 62.3])
    assert np.allclose(
        stats.alarm_times([0.0, 0.1], [2, 2]), [0.0]
    )  # ERROR from the start is one alarm
    assert stats.alarm_times([], []).size == 0


def test_detection_delay_known():
    t, lv = _trace()
    assert stats.detection_delay(t, lv, 60.0) == pytest.approx(2.3)
    assert stats.detection_delay(t, lv, 60.0, until=62.0) != stats.detection_delay(
        t, lv, 60.0, until=62.0
    )  # NaN: missed
    assert stats.missed(stats.detection_delay(t, np.zeros_like(lv), 60.0))
    assert not stats.missed(2.3)


def test_false_alarms_and_rate():
    t, lv = _trace()
    assert stats.false_alarms(t, lv, onset=60.0) == 2
    assert stats.false_alarms(t, lv, onset=60.0, warmup=20.0) == 1
    assert stats.false_alarms(t, lv) == 3  # a fault-free run: every alarm is false
    assert stats.fault_free_hours(t, onset=60.0, Ts=TS) == pytest.approx(60.0 / 3600.0)
    assert stats.fault_free_hours(t, Ts=TS) == pytest.approx(100.0 / 3600.0)
    assert stats.false_alarms_per_hour(2, 0.5) == 4.0
    assert math.isnan(stats.false_alarms_per_hour(0, 0.0))


def test_clear_time():
    t, lv = _trace()
    assert stats.clear_time(t, lv, 75.0) == pytest.approx(5.0)
    assert stats.clear_time(t, lv, 50.0) == 0.0
    lv2 = lv.copy()
    lv2[623:] = 2
    assert math.isnan(stats.clear_time(t, lv2, 75.0))


def test_identification_error_and_vaf():
    t = np.arange(100) * TS
    truth = np.where(t >= 5.0, 2.0 / 3.0, 1.0)
    est = truth + np.where(t >= 6.0, 0.01, 0.3)
    assert stats.identification_error(t, est, truth, 6.0) == pytest.approx(0.01)
    assert stats.identification_error(t, est, truth, 5.0, end=6.0) == pytest.approx(0.3)
    assert math.isnan(stats.identification_error(t, est, truth, math.nan))
    y = np.sin(t)
    assert stats.vaf(y, y) == pytest.approx(100.0)
    assert stats.vaf(y, np.zeros_like(y)) == pytest.approx(0.0)
    assert stats.vaf(y, 0.5 * y) == pytest.approx(75.0)
    assert math.isnan(stats.vaf(np.ones(5), np.zeros(5)))  # no variance to account for


def test_summarize_ignores_missed():
    s = stats.summarize([1.0, 3.0, math.nan, 2.0])
    assert s["n"] == 4 and s["finite"] == 3 and s["median"] == 2.0 and s["max"] == 3.0


def test_sweep_reuses_the_detectors_rule():
    """sigma_hat drops to 0.7 at 20 s, one 0.3 s dip to 0.75 at 5 s (a false alarm without hold)."""
    t = np.arange(400) * TS
    sigma = np.ones_like(t)
    sigma[50:53] = 0.75
    sigma[200:] = 0.7
    res = stats.sweep_detector(
        t,
        sigma,
        lambda tt, s, thr, h: stats.kf_threshold_levels(tt, s, thr, h),
        [0.8, 0.72],
        [0.0, 0.5],
        onset=20.0,
    )
    assert res["false_alarms"] == [[1, 0], [0, 0]]
    assert res["delay"][0] == [pytest.approx(0.0), pytest.approx(0.5)]
    assert res["delay"][1] == [pytest.approx(0.0), pytest.approx(0.5)]
    # the IMM rule: probability above the threshold held `hold`
    p = np.where(t >= 20.0, 0.95, 0.05)
    lv = stats.probability_levels(t, p, 0.9, 1.0, clear=0.5)
    assert stats.detection_delay(t, lv, 20.0) == pytest.approx(1.0)
    assert stats.false_alarms(t, lv, 20.0) == 0


def test_sweep_matches_the_live_detector():
    from hawt_fdi_common.detectors import ThresholdDetector

    rng = np.random.default_rng(3)
    t = np.arange(2000) * TS
    sigma = np.empty(t.size)  # AR(1) around 1: crosses 0.8 for a while now and then
    x = 0.0
    for k in range(t.size):
        x = 0.95 * x + 0.05 * rng.standard_normal()
        sigma[k] = 1.0 + x
    det = ThresholdDetector(threshold_raise=0.8, threshold_clear=0.9, hold=0.5)
    live = np.array([det.update(tk, s).level for tk, s in zip(t, sigma)])
    assert np.array_equal(stats.kf_threshold_levels(t, sigma, 0.8, 0.5, clear_gap=0.1), live)
    assert stats.false_alarms(t, live) > 0


def test_rises_count_alarm_episodes_in_a_window():
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    standing = [0, 0, 1, 2, 2, 2, 2, 2]
    chattering = [0, 1, 0, 1, 2, 0, 1, 2]
    assert stats.rises(t, standing, 1.0, None) == 1
    assert stats.rises(t, chattering, 1.0, None) == 3
    assert stats.rises(t, chattering, 1.0, 4.0) == 2
