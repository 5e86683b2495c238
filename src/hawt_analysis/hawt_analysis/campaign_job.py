"""One job of a campaign: a closed-loop simulation and every listed estimator run over it.

The job is one (scenario, variant, seed): :func:`hawt_controller.closed_loop.simulate` and each
estimator stepped over the run by :func:`hawt_fdi_common.run.run_estimator` with the nodes' cores
(:class:`hawt_fdi_kf.estimator.KFEstimator`, :class:`hawt_fdi_imm.estimator.IMMEstimator`). It
returns the metrics of :mod:`hawt_analysis.stats`, the threshold x hold sweep of the stored
detection statistic and, for the first seed, the traces used by the figures.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from hawt_fdi_common.run import make_estimator, run_estimator

from hawt_analysis import op_points, stats
from hawt_fdi_common import registry


def scenario_of(job: dict[str, Any]) -> dict[str, Any]:
    """The validated scenario of a job: the snapshotted base with the job's overrides and seed."""
    from hawt_common.config import apply_overrides, validate

    data = apply_overrides(job["base_data"], job["overrides"])
    data["seed"] = job["seed"]
    return validate(data)


def fault_of(cfg: dict[str, Any]) -> dict[str, Any] | None:
    """The scenario's active fault: kind, parameter, start, end of the faulty window, value."""
    from hawt_plant_sim.faults import delay_schedule, gain_schedule

    for param, sched in (("gain", gain_schedule(cfg)), ("delay", delay_schedule(cfg))):
        if sched.kind != "none":
            end = sched.end if sched.kind == "intermittent" and sched.period is None else None
            return {
                "param": param,
                "kind": sched.kind,
                "start": sched.start,
                "end": end,
                "value": sched.value,
                "nominal": sched.nominal,
            }
    return None


# -- the estimators over the run ---------------------------------------------------------------
def estimator_trace(name: str, cfg: dict[str, Any], run: Any) -> dict[str, Any]:
    """Estimator ``name`` over ``run``: level, estimate, detection statistic, wind; IMM: the mode
    probabilities, the most likely mode and the mode each alarm names."""
    est = make_estimator(name, cfg)
    if not registry.get(name).bank:  # a sigma estimator: its estimate is the statistic
        out = run_estimator(est, run)
        gain = out.column("pitch_gain")
        return {
            "level": out.level,
            "estimate": gain,
            "stat": gain,
            "wind": out.column("wind_speed"),
        }
    named: list[int] = []  # the mode the alarm names, -1: none

    def on_sample(*_: Any) -> None:
        named.append(-1 if est.alarm_mode is None else est.alarm_mode)

    out = run_estimator(est, run, on_sample)
    probs = np.column_stack([out.column(f"p_{j}") for j in range(len(est.mode_names))])
    return {
        "level": out.level,
        "estimate": out.column(est.estimate_key),
        "stat": 1.0 - probs[:, est.nominal],
        "wind": out.column("wind_speed"),
        "probs": probs,
        "mode_values": np.array(est.values, dtype=float),
        "mode_names": list(est.mode_names),
        "most_likely": np.argmax(probs, axis=1),
        "named": np.array(named, dtype=np.int8),
        "clear": est.threshold_clear,
        "nominal": est.nominal,
    }


def _levels_fn(name: str, tr: dict[str, Any], Ts: float) -> Any:
    if not registry.get(name).bank:
        return lambda t, s, thr, hold: stats.kf_threshold_levels(t, s, thr, hold, Ts=Ts)
    clear = float(tr["clear"])
    return lambda t, s, thr, hold: stats.probability_levels(t, s, thr, hold, clear, Ts=Ts)


def _decimate(x: np.ndarray, n_max: int = 4000) -> np.ndarray:
    step = max(1, int(math.ceil(len(x) / n_max)))
    return x[::step]


# -- metrics -----------------------------------------------------------------------------------
def _relevant(name: str, fault: dict[str, Any] | None) -> bool:
    """The estimator estimates the faulty parameter."""
    return fault is not None and registry.get(name).fault == fault["param"]


def _fault_metrics(
    name: str, tr: dict[str, Any], run: Any, t: np.ndarray, fault: dict[str, Any]
) -> dict[str, Any]:
    """Detection delay, identification error, clear time and isolation of a fault run."""
    onset, end = fault["start"], fault["end"]
    d = stats.detection_delay(t, tr["level"], onset)
    relevant = _relevant(name, fault)
    m: dict[str, Any] = {"delay": d, "missed": stats.missed(d), "relevant": relevant}
    if not relevant:
        return m
    truth = run["pitch_gain"] if fault["param"] == "gain" else run["pitch_delay"]
    alarm = onset + d if math.isfinite(d) else math.nan
    m["id_error"] = stats.identification_error(t, tr["estimate"], truth, alarm, end)
    m["rises"] = stats.rises(t, tr["level"], onset, end)
    if end is not None and math.isfinite(d) and onset + d < end:  # detected while the fault was on
        m["clear_time"] = stats.clear_time(t, tr["level"], end)
    if "probs" in tr:
        m.update(_mode_metrics(tr, t, fault, d))
    return m


def _mode_metrics(
    tr: dict[str, Any], t: np.ndarray, fault: dict[str, Any], d: float
) -> dict[str, Any]:
    """The IMM's true mode, the mode its alarm names and how often the most likely is the true."""
    dist = np.abs(tr["mode_values"] - fault["value"])
    dist[tr["nominal"]] += 1e-9  # a value half-way between modes belongs to the faulty one
    true_mode = int(np.argmin(dist))
    m: dict[str, Any] = {"true_mode": tr["mode_names"][true_mode]}
    if not math.isfinite(d):
        return m
    onset = fault["start"]
    k_alarm = int(np.searchsorted(t, onset + d - 1e-9))
    m["alarm_mode"] = tr["mode_names"][int(tr["named"][k_alarm])]
    m["isolated"] = bool(tr["named"][k_alarm] == true_mode)
    sel = t >= onset + d - 1e-9
    if fault["end"] is not None:
        sel &= t < fault["end"]
    m["mode_correct_fraction"] = (
        float(np.mean(tr["most_likely"][sel] == true_mode)) if np.any(sel) else math.nan
    )
    return m


def estimator_metrics(
    name: str, tr: dict[str, Any], run: Any, cfg: dict[str, Any], job: dict[str, Any]
) -> dict[str, Any]:
    """The metrics of one estimator's trace ``tr`` over ``run``, with the job's detector sweep."""
    t = run.stamps_ns * 1e-9
    Ts = cfg["sample_time"]
    fault = fault_of(cfg)
    onset = fault["start"] if fault else None
    warm = job["warmup"]
    wsel = t >= warm - 1e-9
    lv = tr["level"]
    m: dict[str, Any] = {
        "false_alarms": stats.false_alarms(t, lv, onset, warm),
        "fault_free_hours": stats.fault_free_hours(t, onset, warm, Ts),
        "alarm_times": [float(a) for a in stats.alarm_times(t, lv)],
        "vaf_wind": stats.vaf(run["wind_speed"][wsel], tr["wind"][wsel]),
    }
    if fault is not None:
        m.update(_fault_metrics(name, tr, run, t, fault))
    if job.get("op_bin_width"):
        m["op"] = _op_metrics(name, tr, cfg, t, onset, warm, float(job["op_bin_width"]))
    grid = job["sweep"].get(registry.get(name).detector_family)
    if grid:
        m["sweep"] = stats.sweep_detector(
            t,
            tr["stat"],
            _levels_fn(name, tr, Ts),
            grid["thresholds"],
            grid["holds"],
            onset,
            warm,
        )
    return m


def _op_metrics(
    name: str,
    tr: dict[str, Any],
    cfg: dict[str, Any],
    t: np.ndarray,
    onset: float | None,
    warm: float,
    width: float,
) -> dict[str, Any]:
    """The fault-free time per bin of the local mean wind (:func:`op_points.run_bins`): bias of
    the estimate against the nominal value of its parameter, false alarms, the onset's bin."""
    from hawt_plant_sim.faults import delay_schedule, gain_schedule
    from hawt_plant_sim.wind import mean_profile

    sched = gain_schedule(cfg) if registry.get(name).fault == "gain" else delay_schedule(cfg)
    local = mean_profile(t, cfg["wind"])
    return op_points.run_bins(
        t, tr["estimate"], float(sched.nominal), tr["level"], local, onset, warm,
        cfg["sample_time"], width,
    )  # fmt: skip


# -- the job -----------------------------------------------------------------------------------
def _run_traces(run: Any) -> dict[str, Any]:
    return {
        "t": _decimate(run.stamps_ns * 1e-9),
        "pitch_gain": _decimate(run["pitch_gain"]),
        "pitch_delay": _decimate(run["pitch_delay"]),
        "wind_speed": _decimate(run["wind_speed"]),
        "estimators": {},
    }


def _estimator_traces(tr: dict[str, Any], m: dict[str, Any]) -> dict[str, Any]:
    e = {
        "estimate": _decimate(tr["estimate"]),
        "level": _decimate(tr["level"]),
        "stat": _decimate(tr["stat"]),
        "wind": _decimate(tr["wind"]),
        "alarm_times": m["alarm_times"],
    }
    if "probs" in tr:
        e["probs"] = _decimate(tr["probs"])
        e["mode_names"] = tr["mode_names"]
    return e


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    """Simulate one (scenario, variant, seed) and evaluate every listed estimator on it."""
    from hawt_controller.closed_loop import simulate

    t0 = time.perf_counter()
    cfg = scenario_of(job)
    run = simulate(cfg)
    out: dict[str, Any] = {k: job[k] for k in ("scenario", "variant", "seed")}
    out.update(
        duration=float(cfg["duration"]),
        fault=fault_of(cfg),
        noise=bool(cfg["noise"]["enabled"]),
        estimators={},
    )
    traces = _run_traces(run) if job["representative"] else {}
    for name in job["estimators"]:
        tr = estimator_trace(name, cfg, run)
        m = estimator_metrics(name, tr, run, cfg, job)
        out["estimators"][name] = m
        if job["representative"]:
            traces["estimators"][name] = _estimator_traces(tr, m)
    out["elapsed_s"] = time.perf_counter() - t0
    return {"result": out, "traces": traces}
