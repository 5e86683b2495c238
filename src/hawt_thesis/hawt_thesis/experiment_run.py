"""The thesis experiments run offline: one closed-loop run per seed
(:func:`hawt_controller.closed_loop.simulate`) and the experiment's estimator stepped over it by
:func:`hawt_fdi_common.run.run_estimator`, as the nodes run it. The metrics are those the thesis
quotes:

* ``wind_vaf``: VAF(v_w, v_w_hat) (:func:`hawt_analysis.stats.vaf`) [%], whole run,
* ``sigma_vaf``: the same for the pitch actuator gain (gain-fault experiments),
* ``samples_to_0p8``: samples from the fault (k = 500) until sigma_hat < 0.8 first,
* ``samples_to_identify``: samples from the fault until |sigma_hat - 2/3| <= 0.05 first,
* ``dsigma_argmin_k``: the sample k >= 500 where the numerical derivative of sigma_hat is most
  negative,
* ``mu_true_late`` / ``mu_true_min_late``: mean / minimum probability of the true mode for
  k > 600 (IMM),
* ``mu_late[mode]``, ``mu_fault_early``: mean mode probabilities for k > 600, mean faulty-mode
  probability for k < 400,
* ``estimate_late``: mean sigma_hat or delay_hat for k > 600,
* ``sigma_bias_early`` / ``sigma_bias_late`` / ``sigma_std_late``: mean of sigma_hat - sigma for
  w <= k < 500 and k > 600, and its std for k > 600 (window KF 6.3.2 and SLS 6.4.2: "biased"
  or "noisy"),
* ``sigma_upper_bound_share``: share of the samples (window full) with sigma_hat on the upper
  bound of the search (SLS, 6.4.2: "sometimes lies on the upper boundary"),
* ``alarm_s``: time of the first ERROR of the estimator's own detector [s] (None: never).

Sample k is the k-th row of the run (k = 0 at t = 0, k = 500 at t = 50 s, the first faulty
sample); the thesis counts from 1 in Matlab, so its k = 501 is our k = 500 or 501 depending on
convention. With several seeds every scalar metric is summarized as mean, std, min and max over
the seeds (metrics that are None for a seed, e.g. no alarm, are left out of that seed's
contribution and ``n`` says how many seeds gave a value).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from hawt_analysis.jsonable import json_safe
from hawt_analysis.stats import vaf
from hawt_fdi_common.run import make_estimator, run_estimator

from hawt_thesis.experiment_catalog import DURATION, EXPERIMENTS, K_FAULT, Experiment, scenario

K_EARLY, K_LATE = 400, 600
SIGMA_ESTIMATORS = ("kf", "window", "sls")  # estimate sigma directly (no mode probabilities)
IDENTIFY_TOL = 0.05


def estimate(exp: Experiment, cfg: dict[str, Any], run: Any) -> dict[str, Any]:
    """The estimator of ``exp`` over ``run``: wind, estimate (sigma or delay), mu (n x modes),
    the mode names and values, and the time of the first ERROR."""
    from hawt_fdi_common.alarm import ERROR

    est = make_estimator(exp.estimator, cfg)
    out = run_estimator(est, run)
    if exp.estimator in SIGMA_ESTIMATORS:
        key, names, values, mu = "pitch_gain", (), None, None
    else:
        key, names, values = est.estimate_key, est.mode_names, np.array(est.values, dtype=float)
        mu = np.column_stack([out.column(f"p_{j}") for j in range(len(names))])
    alarm = np.flatnonzero(out.level >= ERROR)
    return {
        "wind": out.column("wind_speed"),
        "estimate": out.column(key),
        "key": key,
        "mu": mu,
        "names": names,
        "values": values,
        "alarm_s": float(run["time"][alarm[0]]) if alarm.size else None,
    }


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _gain_metrics(run: Any, sig_hat: np.ndarray, Ts: float) -> dict[str, Any]:
    """Identification of the abrupt gain fault at k = K_FAULT by sigma_hat."""
    n = len(sig_hat)
    truth = run["pitch_gain"]
    after = np.arange(n) >= K_FAULT
    k08 = _first(after & (sig_hat < 0.8))
    kid = _first(after & (np.abs(sig_hat - truth) <= IDENTIFY_TOL))
    # the thesis's numerical derivative (6.16): d[k-1] = (s[k] - s[k-1]) / Ts
    d = np.diff(sig_hat) / Ts
    return {
        "sigma_vaf": vaf(truth, sig_hat),
        "samples_to_0p8": None if k08 is None else k08 - K_FAULT,
        "samples_to_identify": None if kid is None else kid - K_FAULT,
        "dsigma_argmin_k": int(K_FAULT + np.argmin(d[K_FAULT - 1 :])),
        "dsigma_min": float(np.min(d[K_FAULT - 1 :])),
    }


def _mode_metrics(cfg: dict[str, Any], run: Any, e: dict[str, Any]) -> dict[str, Any]:
    """Mode probabilities of the IMM late (k > K_LATE) and early (k < K_EARLY) in the run."""
    late = slice(K_LATE + 1, len(e["wind"]))
    mu, values, gain = e["mu"], e["values"], e["key"] == "pitch_gain"
    truth = run["pitch_gain"] if gain else run["pitch_delay"]
    m: dict[str, Any] = {"estimate_late": float(np.mean(e["estimate"][late]))}
    tv = float(np.mean(truth[late]))
    j = int(np.argmin(np.abs(values - tv)))
    if abs(values[j] - tv) < 1e-6 and np.all(np.abs(truth[late] - tv) < 1e-9):
        m["mu_true_late"] = float(np.mean(mu[late, j]))
        m["mu_true_min_late"] = float(np.min(mu[late, j]))
    nominal = int(np.argmin(np.abs(values - (1.0 if gain else cfg["actuator"]["delay"]))))
    m["mu_fault_early"] = float(np.mean(1.0 - mu[:K_EARLY, nominal]))
    for jj, name in enumerate(e["names"]):
        m[f"mu_late[{name}]"] = float(np.mean(mu[late, jj]))
    return m


def _sls_metrics(cfg: dict[str, Any], sig_hat: np.ndarray) -> dict[str, Any]:
    """SLS (6.4.2): how often sigma-hat lies on the upper bound of (6.56) ("sometimes")."""
    sc = cfg["estimators"]["sls"]
    full = sig_hat[sc["w"] - 1 :]  # after the window has filled
    return {"sigma_upper_bound_share": float(np.mean(full >= sc["sigma_max"] - 1e-3))}


def metrics(exp: Experiment, cfg: dict[str, Any], run: Any, e: dict[str, Any]) -> dict[str, Any]:
    """The thesis's metrics of one run (module docstring)."""
    m: dict[str, Any] = {"wind_vaf": vaf(run["wind_speed"], e["wind"]), "alarm_s": e["alarm_s"]}
    has_late = len(e["wind"]) > K_LATE + 1
    if e["key"] == "pitch_gain" and exp.gain_fault:
        m.update(_gain_metrics(run, e["estimate"], cfg["sample_time"]))
    if exp.estimator in SIGMA_ESTIMATORS and exp.gain_fault and has_late:
        m["estimate_late"] = float(np.mean(e["estimate"][K_LATE + 1 :]))
    if exp.estimator in ("window", "sls") and exp.gain_fault and has_late:
        w = cfg["estimators"][exp.estimator]["w"]  # sigma-hat is held at 1 while the window fills
        err = e["estimate"] - run["pitch_gain"]
        m["sigma_bias_early"] = float(np.mean(err[w:K_FAULT]))
        m["sigma_bias_late"] = float(np.mean(err[K_LATE + 1 :]))
        m["sigma_std_late"] = float(np.std(err[K_LATE + 1 :]))
    if exp.estimator == "sls":
        m.update(_sls_metrics(cfg, e["estimate"]))
    if e["mu"] is not None and has_late:
        m.update(_mode_metrics(cfg, run, e))
    return m


def run_once(
    exp: Experiment, seed: int, duration: float = DURATION
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One seed: (metrics, traces for plotting)."""
    from hawt_controller.closed_loop import simulate

    cfg = scenario(exp, seed, duration)
    run = simulate(cfg)
    e = estimate(exp, cfg, run)
    truth = run["pitch_gain"] if e["key"] == "pitch_gain" else run["pitch_delay"]
    traces = {
        "k": np.arange(len(e["wind"])),
        "wind": run["wind_speed"],
        "wind_hat": e["wind"],
        "truth": truth,
        "estimate": e["estimate"],
        "key": e["key"],
        "mu": e["mu"],
        "names": e["names"],
    }
    return metrics(exp, cfg, run, e), traces


def _stats_of(vals: list[Any]) -> dict[str, Any]:
    xs = np.array([v for v in vals if v is not None and math.isfinite(v)], dtype=float)
    if xs.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    return {
        "mean": float(xs.mean()),
        "std": float(xs.std(ddof=1)) if xs.size > 1 else 0.0,
        "min": float(xs.min()),
        "max": float(xs.max()),
        "n": int(xs.size),
    }


def summary(per_seed: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Mean, std, min, max and count over the seeds of every metric."""
    keys: list[str] = []
    for m in per_seed:
        keys += [k for k in m if k not in keys]
    return {k: _stats_of([m.get(k) for m in per_seed]) for k in keys}


def run_experiment(
    name: str,
    seeds: int | list[int] = 5,
    *,
    out: str | Path | None = None,
    duration: float = DURATION,
) -> dict[str, Any]:
    """Run experiment ``name`` over ``seeds`` (a count: seeds 1..N, or a list); with ``out`` write
    ``<out>/<name>.png`` (first seed) and return the result dict (JSON-able)."""
    from hawt_thesis.experiment_report import plot

    if name not in EXPERIMENTS:
        raise KeyError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    exp = EXPERIMENTS[name]
    seed_list = (
        list(range(1, int(seeds) + 1)) if isinstance(seeds, int) else [int(s) for s in seeds]
    )
    if not seed_list:
        raise ValueError("at least one seed is needed")
    runs = [run_once(exp, s, duration) for s in seed_list]
    per_seed, first = [m for m, _ in runs], runs[0][1]
    res: dict[str, Any] = {
        "name": name,
        "section": exp.section,
        "title": exp.title,
        "estimator": exp.estimator,
        "variant": exp.variant,
        "overrides": list(exp.overrides),
        "samples": int(len(first["k"])),
        "seeds": seed_list,
        "per_seed": per_seed,
        "summary": summary(per_seed),
        "thesis": dict(exp.thesis),
        "figure": None,
    }
    if out is not None:
        res["figure"] = str(plot(exp, first, Path(out), seed_list[0]))
    return json_safe(res)
