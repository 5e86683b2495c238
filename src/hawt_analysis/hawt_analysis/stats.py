"""Detection statistics on per-sample traces: pure functions, no simulation.

Conventions: ``t`` are sample times [s] (increasing), ``level`` the alarm levels per sample
(0 OK, 1 WARN, 2 ERROR, as :mod:`hawt_fdi_common.alarm`). An *alarm* is a rising edge into ERROR
(the previous sample, or the start of the trace, was not ERROR).

* :func:`alarm_times`: the times of those edges;
* :func:`detection_delay`: first sample in ERROR at or after the fault onset, minus the onset;
* :func:`false_alarms`: alarms raised while the system was fault-free (before the onset, or the
  whole run without a fault), and :func:`false_alarms_per_hour`;
* :func:`clear_time`: after an intermittent fault ends, the time until the level leaves ERROR;
* :func:`identification_error`: mean |estimate - truth| from the alarm to the end of the fault;
* :func:`vaf`: variance accounted for, 100 (1 - var(y - y_hat) / var(y)) [%];
* :func:`sweep_detector`: detection delay and false alarms over a grid of thresholds x hold times,
  replaying a stored detection statistic through the project's own hold/hysteresis rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

ERROR = 2


def _arrays(t: Sequence[float], level: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    lv = np.asarray(level)
    if t.shape != lv.shape:
        raise ValueError(f"t and level differ in length: {t.shape} vs {lv.shape}")
    return t, lv


def alarm_times(t: Sequence[float], level: Sequence[int]) -> np.ndarray:
    """Times of the rising edges into ERROR."""
    t, lv = _arrays(t, level)
    err = lv >= ERROR
    if err.size == 0:
        return np.array([])
    edge = err & ~np.concatenate(([False], err[:-1]))
    return t[edge]


def detection_delay(
    t: Sequence[float], level: Sequence[int], onset: float, until: float | None = None
) -> float:
    """Delay [s] from ``onset`` to the first sample in ERROR with onset <= t (<= ``until`` if
    given); NaN when there is none (a missed detection)."""
    t, lv = _arrays(t, level)
    sel = (t >= onset - 1e-9) & (lv >= ERROR)
    if until is not None:
        sel &= t <= until + 1e-9
    idx = np.flatnonzero(sel)
    return float(t[idx[0]] - onset) if idx.size else math.nan


def missed(delay: float) -> bool:
    """A detection delay of NaN is a missed detection."""
    return not math.isfinite(delay)


def rises(t: Sequence[float], level: Sequence[int], start: float, end: float | None) -> int:
    """Alarm rises (OK -> WARN or ERROR) in [``start``, ``end``): 1 for an alarm that stands
    through a fault episode, more when it chatters."""
    t, lv = _arrays(t, level)
    up = (lv[1:] > 0) & (lv[:-1] == 0)
    tt = t[1:]
    sel = tt >= start - 1e-9
    if end is not None:
        sel &= tt < end - 1e-9
    return int(np.count_nonzero(up & sel))


def false_alarms(
    t: Sequence[float], level: Sequence[int], onset: float | None = None, warmup: float = 0.0
) -> int:
    """Alarms raised in fault-free operation: rising edges into ERROR at t >= ``warmup`` and
    before ``onset`` (None: the whole trace is fault-free)."""
    times = alarm_times(t, level)
    sel = times >= warmup - 1e-9
    if onset is not None:
        sel &= times < onset - 1e-9
    return int(np.count_nonzero(sel))


def fault_free_hours(
    t: Sequence[float], onset: float | None = None, warmup: float = 0.0, Ts: float | None = None
) -> float:
    """Hours of fault-free operation observed: samples in [warmup, onset) times the sample time."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return 0.0
    if Ts is None:
        Ts = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    sel = t >= warmup - 1e-9
    if onset is not None:
        sel &= t < onset - 1e-9
    return float(np.count_nonzero(sel)) * Ts / 3600.0


def false_alarms_per_hour(count: int, hours: float) -> float:
    """Rate [1/h]; NaN without observed time."""
    return count / hours if hours > 0 else math.nan


def clear_time(t: Sequence[float], level: Sequence[int], fault_end: float) -> float:
    """After ``fault_end``: time [s] until the first sample not in ERROR. 0 if the level is not
    ERROR at the end of the fault; NaN if it never leaves ERROR within the trace."""
    t, lv = _arrays(t, level)
    after = np.flatnonzero(t >= fault_end - 1e-9)
    if after.size == 0:
        return math.nan
    ok = after[lv[after] < ERROR]
    return float(t[ok[0]] - fault_end) if ok.size else math.nan


def identification_error(
    t: Sequence[float],
    estimate: Sequence[float],
    truth: Sequence[float],
    alarm_time: float,
    end: float | None = None,
) -> float:
    """Mean |estimate - truth| over alarm_time <= t (< end); NaN when no sample is selected
    (e.g. no alarm: alarm_time NaN)."""
    t = np.asarray(t, dtype=float)
    if not math.isfinite(alarm_time):
        return math.nan
    sel = t >= alarm_time - 1e-9
    if end is not None:
        sel &= t < end - 1e-9
    if not np.any(sel):
        return math.nan
    return float(
        np.mean(
            np.abs(np.asarray(estimate, dtype=float)[sel] - np.asarray(truth, dtype=float)[sel])
        )
    )


def vaf(y: Sequence[float], y_hat: Sequence[float]) -> float:
    """Variance accounted for [%]: 100 (1 - var(y - y_hat) / var(y)); NaN if var(y) == 0."""
    y = np.asarray(y, dtype=float)
    e = y - np.asarray(y_hat, dtype=float)
    vy = float(np.var(y))
    return 100.0 * (1.0 - float(np.var(e)) / vy) if vy > 0 else math.nan


def summarize(values: Sequence[float]) -> dict[str, Any]:
    """n, finite count, median, 10/90 % quantiles, mean, min, max of the finite values."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    f = v[np.isfinite(v)]
    out: dict[str, Any] = {"n": int(v.size), "finite": int(f.size)}
    if f.size:
        out.update(
            median=float(np.median(f)),
            p10=float(np.quantile(f, 0.1)),
            p90=float(np.quantile(f, 0.9)),
            mean=float(np.mean(f)),
            min=float(np.min(f)),
            max=float(np.max(f)),
        )
    else:
        out.update(median=None, p10=None, p90=None, mean=None, min=None, max=None)
    return out


# -- offline threshold x hold sweep --------------------------------------------------------
def replay_levels(
    t: Sequence[float],
    stat: Sequence[float],
    make: Callable[[], Any],
    feed: Callable[[Any, float, float], int],
) -> np.ndarray:
    """Levels of a fresh detector ``make()`` fed sample by sample: ``feed(det, t, s) -> level``."""
    det = make()
    tl = np.asarray(t, dtype=float).tolist()
    sl = np.asarray(stat, dtype=float).tolist()
    return np.fromiter((feed(det, tk, sk) for tk, sk in zip(tl, sl)), dtype=np.int8, count=len(tl))


def kf_threshold_levels(
    t: Sequence[float],
    sigma_hat: Sequence[float],
    threshold: float,
    hold: float,
    clear_gap: float = 0.1,
    Ts: float = 0.1,
) -> np.ndarray:
    """ERROR levels of the KF's :class:`ThresholdDetector` (sigma_hat < threshold held ``hold`` s)
    with the clear threshold ``threshold + clear_gap`` (capped below 1)."""
    from hawt_fdi_common.detectors import ThresholdDetector

    clear = min(threshold + clear_gap, 0.999)
    return replay_levels(
        t,
        sigma_hat,
        lambda: ThresholdDetector(threshold_raise=threshold, threshold_clear=clear, hold=hold),
        lambda d, tk, s: d.update(tk, s).level,
    )


def probability_levels(
    t: Sequence[float],
    p_fault: Sequence[float],
    threshold: float,
    hold: float,
    clear: float,
    clear_hold: float | None = None,
    Ts: float = 0.1,
) -> np.ndarray:
    """ERROR levels of the IMM rule (:class:`HoldHysteresis`): p_fault > threshold held ``hold``
    s raises, p_fault < min(clear, threshold) held ``clear_hold`` (default hold) s clears."""
    from hawt_fdi_common.detectors import HoldHysteresis

    lo = min(clear, threshold)
    ch = hold if clear_hold is None else clear_hold
    return replay_levels(
        t,
        p_fault,
        lambda: HoldHysteresis(hold, ch),
        lambda d, tk, p: d.update(tk, p > threshold, p < lo),
    )


def sweep_detector(
    t: Sequence[float],
    stat: Sequence[float],
    levels_fn: Callable[[np.ndarray, np.ndarray, float, float], np.ndarray],
    thresholds: Sequence[float],
    holds: Sequence[float],
    onset: float | None,
    warmup: float = 0.0,
    until: float | None = None,
) -> dict[str, list[list[float]]]:
    """For each (threshold, hold): the detection delay after ``onset`` (NaN: missed; NaN too when
    onset is None) and the false alarms before it. ``levels_fn(t, stat, thr, hold) -> levels``."""
    t = np.asarray(t, dtype=float)
    stat = np.asarray(stat, dtype=float)
    delay = [[math.nan] * len(holds) for _ in thresholds]
    fa = [[0] * len(holds) for _ in thresholds]
    for i, thr in enumerate(thresholds):
        for j, hold in enumerate(holds):
            lv = levels_fn(t, stat, float(thr), float(hold))
            fa[i][j] = false_alarms(t, lv, onset, warmup)
            if onset is not None:
                delay[i][j] = detection_delay(t, lv, onset, until)
    return {"delay": delay, "false_alarms": fa}
