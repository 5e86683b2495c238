"""The thesis experiments (sections 6.1.2, 6.1.3, 7.4, 7.5), reproduced offline: ``hawt experiment NAME``.

Each experiment is a scenario (the built-in default plus dotted overrides), one closed-loop run per
seed (:func:`hawt_controller.closed_loop.simulate`) and one estimator over the recorded
measurements (the streaming KF or IMM estimator, sample by sample, as the nodes run it). The
metrics are those the thesis quotes:

* ``wind_vaf``: VAF(v_w, v_w_hat) = 100 (1 - var(v_w - v_w_hat) / var(v_w)) [%], whole run,
* ``sigma_vaf``: the same for the pitch actuator gain (gain-fault experiments),
* ``samples_to_0p8``: samples from the fault (k = 500) until sigma_hat < 0.8 first,
* ``samples_to_identify``: samples from the fault until |sigma_hat - 2/3| <= 0.05 first,
* ``dsigma_argmin_k``: the sample k >= 500 where the numerical derivative (6.16) of sigma_hat is most negative,
* ``mu_true_late`` / ``mu_true_min_late``: mean / minimum probability of the true mode for k > 600 (IMM),
* ``mu_late[mode]``, ``mu_fault_early``: mean mode probabilities for k > 600, mean faulty-mode probability for k < 400,
* ``estimate_late``: mean sigma_hat or delay_hat for k > 600,
* ``alarm_s``: time of the first ERROR of the estimator's own detector [s] (None: never).

Sample k is the k-th row of the run (k = 0 at t = 0, k = 500 at t = 50 s, the first faulty sample);
the thesis counts from 1 in Matlab, so its k = 501 is our k = 500 or 501 depending on convention.
With several seeds every scalar metric is summarized as mean, std, min and max over the seeds
(metrics that are None for a seed, e.g. no alarm, are left out of that seed's contribution and
``n`` says how many seeds gave a value).

:func:`run_experiment` returns a JSON-able dict; :func:`run_all` runs every experiment and can
write the figures (one PNG per experiment, seed of the first run) and ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["EXPERIMENTS", "register", "run_all", "run_experiment", "vaf", "write_markdown"]

K_FAULT = 500  # abrupt gain fault sigma 1 -> 2/3 at k = 500 (t = 50 s)
DURATION = 120.0  # [s] = 1200 samples at Ts = 0.1 s
K_EARLY, K_LATE = 400, 600
IDENTIFY_TOL = 0.05
REPO = Path(__file__).resolve().parents[3]


def vaf(a: np.ndarray, b: np.ndarray) -> float:
    """Variance accounted for, VAF(a, b) = 100 (1 - var(a - b) / var(a)) [%]; NaN if var(a) = 0."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    va = float(np.var(a))
    if not va > 0.0:
        return float("nan")
    return 100.0 * (1.0 - float(np.var(a - b)) / va)


def _num(v: float) -> str:
    """A float as a YAML 1.1 scalar the scenario parser reads as a number (no bare '1e-4')."""
    return np.format_float_positional(float(v), trim="-")


# -- the experiments -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    name: str
    estimator: str  # 'kf' | 'imm-gain' | 'imm-delay'
    section: str
    title: str
    overrides: tuple[str, ...]
    thesis: dict[str, Any] = field(
        default_factory=dict
    )  # metric -> value the thesis reports (number or text)
    variant: bool = False  # not an experiment of the thesis: a sensitivity check of ours

    @property
    def gain_fault(self) -> bool:
        return not any(o == "faults.gain.kind=none" for o in self.overrides)


NO_NOISE = ("noise.enabled=false",)
NO_GAIN_FAULT = ("faults.gain.kind=none",)


def _kf_wind(meas: str, noise: bool, Q_vw: float) -> tuple[str, ...]:
    r = "1" if noise else "0.01"
    return (
        *(() if noise else NO_NOISE),
        *NO_GAIN_FAULT,
        "estimators.kf.config=wind",
        f"estimators.kf.measurements={meas}",
        f"estimators.kf.Q_vw={_num(Q_vw)}",
        f"estimators.kf.R_scale={r}",
    )


def _kf_sigma(noise: bool, Q_vw: float, Psi: float) -> tuple[str, ...]:
    r = "1" if noise else "0.01"
    return (
        *(() if noise else NO_NOISE),
        "estimators.kf.config=wind_sigma",
        "estimators.kf.measurements=mimo",
        f"estimators.kf.Q_vw={_num(Q_vw)}",
        f"estimators.kf.Psi={_num(Psi)}",
        f"estimators.kf.R_scale={r}",
        "estimators.kf.detector=threshold",
    )  # the thesis's sigma_hat < 0.8 (6.1.3), not the project's default CUSUM


def _imm_gain(noise: bool, pi11: float, Q_vw: float) -> tuple[str, ...]:
    r = "1" if noise else "0.01"
    return (
        *(() if noise else NO_NOISE),
        "estimators.imm_gain.values=[1.0,0.6666666666666666]",
        f"estimators.imm_gain.pi11={_num(pi11)}",
        f"estimators.imm_gain.Q_vw={_num(Q_vw)}",
        f"estimators.imm_gain.R_scale={r}",
        "estimators.imm_gain.measurements=mimo",
        "estimators.imm_gain.detector=probability",
    )  # the thesis's rule (7.3), not the project's default CUSUM


def _imm_delay(
    noise: bool, true_delay: float, bank: tuple[float, ...], pi11: float, Q_vw: float
) -> tuple[str, ...]:
    r = "1" if noise else "0.01"
    fault = (
        ("faults.delay.kind=none",)
        if true_delay == 0.2
        else (
            "faults.delay.kind=abrupt",
            f"faults.delay.value={_num(true_delay)}",
            "faults.delay.start=0",
        )
    )
    vals = ",".join(_num(v) for v in bank)
    return (
        *(() if noise else NO_NOISE),
        *NO_GAIN_FAULT,
        *fault,
        "actuator.delay=0.2",
        f"estimators.imm_delay.values=[{vals}]",
        f"estimators.imm_delay.pi11={_num(pi11)}",
        f"estimators.imm_delay.Q_vw={_num(Q_vw)}",
        f"estimators.imm_delay.R_scale={r}",
        "estimators.imm_delay.measurements=mimo",
    )


_LIST = [
    Experiment(
        "kf-wind-siso-nonoise",
        "kf",
        "6.1.2",
        "KF wind, SISO (Omega_r only), no noise, R = 0.01 R_smn, Q_vw = 5",
        _kf_wind("siso", False, 5.0),
        {"wind_vaf": 94.8},
    ),
    Experiment(
        "kf-wind-mimo-nonoise",
        "kf",
        "6.1.2",
        "KF wind, MIMO, no noise, R = 0.01 R_smn, Q_vw = 5",
        _kf_wind("mimo", False, 5.0),
        {"wind_vaf": 100.0},
    ),
    Experiment(
        "kf-wind-siso-noise",
        "kf",
        "6.1.2",
        "KF wind, SISO, standard noise, R = R_smn, Q_vw = 0.1",
        _kf_wind("siso", True, 0.1),
        {"wind_vaf": 81.7},
    ),
    Experiment(
        "kf-wind-mimo-noise",
        "kf",
        "6.1.2",
        "KF wind, MIMO, standard noise, R = R_smn, Q_vw = 5",
        _kf_wind("mimo", True, 5.0),
        {"wind_vaf": 99.0},
    ),
    Experiment(
        "kf-sigma-nonoise",
        "kf",
        "6.1.3",
        "KF wind + sigma, no noise, R = 0.01 R_smn, Q_vw = 25, Psi = 1e-4 (Q_vw^1/2 = 5, Psi^1/2 = 0.01)",
        _kf_sigma(False, 25.0, 1e-4),
        {"wind_vaf": 99.98, "sigma_vaf": 99.23, "samples_to_identify": 20, "dsigma_argmin_k": 501},
    ),
    Experiment(
        "kf-sigma-noise",
        "kf",
        "6.1.3",
        "KF wind + sigma, standard noise, R = R_smn, Q_vw = 0.08, Psi = 2e-4",
        _kf_sigma(True, 0.08, 2e-4),
        {"wind_vaf": 99.0, "sigma_vaf": 90.0, "samples_to_0p8": 20},
    ),
    Experiment(
        "imm-gain-nonoise",
        "imm-gain",
        "7.4",
        "IMM sigma in {1, 2/3}, no noise, R = 0.01 R_smn, pi11 = 0.999, Q_vw = 5",
        _imm_gain(False, 0.999, 5.0),
        {"wind_vaf": 99.5, "sigma_vaf": 95.6, "dsigma_argmin_k": 510},
    ),
    Experiment(
        "imm-gain-noise",
        "imm-gain",
        "7.4",
        "IMM sigma in {1, 2/3}, standard noise, R = R_smn, pi11 = 0.999, Q_vw = 0.1",
        _imm_gain(True, 0.999, 0.1),
        {"wind_vaf": 98.2, "sigma_vaf": 96.2, "dsigma_argmin_k": 520},
    ),
    Experiment(
        "imm-delay-02-nonoise",
        "imm-delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.2 (nominal), no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.2, (0.2, 0.4), 0.997, 5.0),
        {"wind_vaf": 99.5, "mu_true_min_late": "> 0.93 for all k"},
    ),
    Experiment(
        "imm-delay-04-nonoise",
        "imm-delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.4 from k = 0, no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.4, (0.2, 0.4), 0.997, 5.0),
        {"wind_vaf": 99.4, "mu_true_min_late": "> 0.93 for k > 600"},
    ),
    Experiment(
        "imm-delay-03-nonoise",
        "imm-delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.3 from k = 0, no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.3, (0.2, 0.4), 0.997, 5.0),
        {
            "wind_vaf": 99.5,
            "mu_fault_early": "~0 (no detection for k < 400)",
            "mu_late": "~0.5 / 0.5, 0.4 s favoured a little",
        },
    ),
    Experiment(
        "imm-delay-03-bank3-nonoise",
        "imm-delay",
        "7.5",
        "IMM delay bank {0.2, 0.3, 0.4}, true 0.3 from k = 0, no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.3, (0.2, 0.3, 0.4), 0.997, 5.0),
        {},
    ),
    Experiment(
        "imm-delay-04-noise",
        "imm-delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.4 from k = 0, standard noise, R = R_smn, pi11 = 0.9995, Q_vw = 0.5",
        _imm_delay(True, 0.4, (0.2, 0.4), 0.9995, 0.5),
        {"wind_vaf": 98.2, "mu_true_late": "identified, noisier mu"},
    ),
    # sensitivity variants (ours, not the thesis's)
    Experiment(
        "kf-sigma-nonoise-psi0.01",
        "kf",
        "6.1.3 (variant)",
        "as kf-sigma-nonoise but Psi = 0.01 (the printed 0.01 read as the variance)",
        _kf_sigma(False, 25.0, 1e-2),
        {"wind_vaf": 99.98, "sigma_vaf": 99.23, "samples_to_identify": 20, "dsigma_argmin_k": 501},
        variant=True,
    ),
    Experiment(
        "imm-gain-nonoise-q0.1",
        "imm-gain",
        "7.4 (variant)",
        "as imm-gain-nonoise but Q_vw = 0.1 (the noisy experiment's random walk)",
        _imm_gain(False, 0.999, 0.1),
        {"wind_vaf": 99.5, "sigma_vaf": 95.6, "dsigma_argmin_k": 510},
        variant=True,
    ),
]
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in _LIST}


def scenario(exp: Experiment, seed: int, duration: float = DURATION) -> dict[str, Any]:
    from hawt_common.config import load_scenario

    base = [
        f"duration={_num(duration)}",
        "faults.gain.kind=abrupt",
        f"faults.gain.start={_num(K_FAULT * 0.1)}",
        "faults.gain.value=0.6666666666666666",
        "faults.delay.kind=none",
    ]
    return load_scenario(None, [*base, *exp.overrides], seed)


# -- one run --------------------------------------------------------------------------------------
def _estimate(exp: Experiment, cfg: dict[str, Any], run) -> dict[str, Any]:
    """Step the estimator over the run: arrays wind, estimate (sigma or delay), mu (n x modes), level."""
    from hawt_fdi_common.alarm import ERROR
    from hawt_fdi_common.estimator import Sample
    from hawt_fdi_kf.estimator import KFEstimator

    rs, acc, cmd = (
        run["rotor_speed"].tolist(),
        run["acc_nodding"].tolist(),
        run["pitch_command"].tolist(),
    )
    stamps = run.stamps_ns.tolist()
    n = len(stamps)
    wind, est, level = np.empty(n), np.empty(n), np.zeros(n, dtype=int)
    if exp.estimator == "kf":
        f = KFEstimator.from_config(cfg)
        key, names, values, mu = "pitch_gain", (), None, None
    else:
        from hawt_fdi_imm.estimator import IMMEstimator

        f = IMMEstimator.from_config(cfg, exp.estimator.split("-")[1])
        key, names, values = f.estimate_key, f.mode_names, np.array(f.bank.values, dtype=float)
        mu = np.empty((n, len(names)))
    for k in range(n):
        o = f.step(Sample(stamps[k], rs[k], acc[k], cmd[k]))
        wind[k] = o.values["wind_speed"]
        est[k] = o.values[key]
        level[k] = o.alarm.level
        if mu is not None:
            mu[k] = [o.values[f"p_{j}"] for j in range(len(names))]
    alarm = np.flatnonzero(level >= ERROR)
    return {
        "wind": wind,
        "estimate": est,
        "key": key,
        "mu": mu,
        "names": names,
        "values": values,
        "alarm_s": float(run["time"][alarm[0]]) if alarm.size else None,
    }


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _metrics(exp: Experiment, cfg: dict[str, Any], run, e: dict[str, Any]) -> dict[str, Any]:
    Ts = cfg["sample_time"]
    m: dict[str, Any] = {"wind_vaf": vaf(run["wind_speed"], e["wind"]), "alarm_s": e["alarm_s"]}
    n = len(e["wind"])
    late = slice(K_LATE + 1, n)
    sig_hat = e["estimate"]
    if e["key"] == "pitch_gain" and exp.gain_fault:
        truth = run["pitch_gain"]
        m["sigma_vaf"] = vaf(truth, sig_hat)
        after = np.arange(n) >= K_FAULT
        k08 = _first(after & (sig_hat < 0.8))
        kid = _first(after & (np.abs(sig_hat - truth) <= IDENTIFY_TOL))
        m["samples_to_0p8"] = None if k08 is None else k08 - K_FAULT
        m["samples_to_identify"] = None if kid is None else kid - K_FAULT
        d = np.diff(sig_hat) / Ts  # d[k-1] = (s[k] - s[k-1]) / Ts
        m["dsigma_argmin_k"] = int(K_FAULT + np.argmin(d[K_FAULT - 1 :]))
        m["dsigma_min"] = float(np.min(d[K_FAULT - 1 :]))
    has_late = n > K_LATE + 1
    if exp.estimator == "kf" and exp.gain_fault and has_late:
        m["estimate_late"] = float(np.mean(sig_hat[late]))
    if e["mu"] is not None and has_late:
        mu, values = e["mu"], e["values"]
        truth = run["pitch_gain"] if e["key"] == "pitch_gain" else run["pitch_delay"]
        m["estimate_late"] = float(np.mean(sig_hat[late]))
        tv = float(np.mean(truth[late]))
        j = int(np.argmin(np.abs(values - tv)))
        if abs(values[j] - tv) < 1e-6 and np.all(np.abs(truth[late] - tv) < 1e-9):
            m["mu_true_late"] = float(np.mean(mu[late, j]))
            m["mu_true_min_late"] = float(np.min(mu[late, j]))
        nominal = int(
            np.argmin(
                np.abs(values - (1.0 if e["key"] == "pitch_gain" else cfg["actuator"]["delay"]))
            )
        )
        m["mu_fault_early"] = float(np.mean(1.0 - mu[:K_EARLY, nominal]))
        for jj, name in enumerate(e["names"]):
            m[f"mu_late[{name}]"] = float(np.mean(mu[late, jj]))
    return m


def run_once(
    exp: Experiment, seed: int, duration: float = DURATION
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One seed: (metrics, traces for plotting)."""
    from hawt_controller.closed_loop import simulate

    cfg = scenario(exp, seed, duration)
    run = simulate(cfg)
    e = _estimate(exp, cfg, run)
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
    return _metrics(exp, cfg, run, e), traces


def _summary(per_seed: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    keys: list[str] = []
    for m in per_seed:
        keys += [k for k in m if k not in keys]
    out = {}
    for k in keys:
        vals = [m.get(k) for m in per_seed]
        xs = np.array([v for v in vals if v is not None and math.isfinite(v)], dtype=float)
        if xs.size == 0:
            out[k] = {"mean": None, "std": None, "min": None, "max": None, "n": 0}
        else:
            out[k] = {
                "mean": float(xs.mean()),
                "std": float(xs.std(ddof=1)) if xs.size > 1 else 0.0,
                "min": float(xs.min()),
                "max": float(xs.max()),
                "n": int(xs.size),
            }
    return out


def run_experiment(
    name: str,
    seeds: int | list[int] = 5,
    *,
    out: str | Path | None = None,
    duration: float = DURATION,
) -> dict[str, Any]:
    """Run experiment ``name`` over ``seeds`` (a count: seeds 1..N, or a list); with ``out`` write
    ``<out>/<name>.png`` (first seed) and return the result dict (JSON-able)."""
    if name not in EXPERIMENTS:
        raise KeyError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    exp = EXPERIMENTS[name]
    seed_list = (
        list(range(1, int(seeds) + 1)) if isinstance(seeds, int) else [int(s) for s in seeds]
    )
    if not seed_list:
        raise ValueError("at least one seed is needed")
    per_seed, first = [], None
    for s in seed_list:
        m, tr = run_once(exp, s, duration)
        per_seed.append(m)
        if first is None:
            first = tr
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
        "summary": _summary(per_seed),
        "thesis": dict(exp.thesis),
        "figure": None,
    }
    if out is not None:
        res["figure"] = str(plot(exp, first, Path(out), seed_list[0]))
    from hawt_analysis.evaluate import json_safe

    return json_safe(res)


def run_all(
    seeds: int | list[int] = 5,
    *,
    out: str | Path | None = None,
    markdown: str | Path | None = None,
    names: list[str] | None = None,
    duration: float = DURATION,
) -> dict[str, dict[str, Any]]:
    """Every experiment (or ``names``); optional figures in ``out`` and a results page ``markdown``."""
    results = {
        n: run_experiment(n, seeds, out=out, duration=duration)
        for n in (names or list(EXPERIMENTS))
    }
    if markdown is not None:
        write_markdown(results, markdown)
    return results


# -- figures --------------------------------------------------------------------------------------
def plot(exp: Experiment, tr: dict[str, Any], out: Path, seed: int) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    k = tr["k"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 4.4), sharex=True)
    a1.plot(k, tr["wind"], color="0.3", lw=0.9, label="true $v_w$")
    a1.plot(k, tr["wind_hat"], color="C0", lw=0.8, ls="--", label=r"$\hat v_w$")
    a1.set_ylabel("wind [m/s]")
    a1.legend(loc="upper right", fontsize=7, ncol=2)
    if tr["mu"] is not None and tr["key"] == "pitch_delay":
        for j, nm in enumerate(tr["names"]):
            a2.plot(k, tr["mu"][:, j], lw=0.9, label=rf"$\mu$ {nm}")
        a2.set_ylabel("mode probability")
        a2.set_ylim(-0.05, 1.05)
        a2.set_title(f"true delay {tr['truth'][-1]:g} s", fontsize=8)
    elif tr["key"] == "pitch_gain" and exp.gain_fault:
        a2.plot(k, tr["truth"], color="0.3", lw=0.9, label=r"true $\sigma$")
        a2.plot(k, tr["estimate"], color="C1", lw=0.9, label=r"$\hat\sigma$")
        if tr["mu"] is not None:
            a2.plot(
                k, tr["mu"][:, 1], color="C2", lw=0.7, alpha=0.7, label=rf"$\mu$ {tr['names'][1]}"
            )
        a2.set_ylabel("pitch gain")
    else:
        a2.plot(k, tr["wind_hat"] - tr["wind"], color="C3", lw=0.8, label=r"$\hat v_w - v_w$")
        a2.set_ylabel("error [m/s]")
    a2.legend(loc="best", fontsize=7)
    a2.set_xlabel("sample k (Ts = 0.1 s)")
    fig.suptitle(f"{exp.name} (seed {seed})", fontsize=9)
    fig.tight_layout()
    path = out / f"{exp.name}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


# -- results page ---------------------------------------------------------------------------------
METRIC_LABELS = {
    "wind_vaf": "wind VAF [%]",
    "sigma_vaf": "sigma VAF [%]",
    "samples_to_0p8": "samples until sigma_hat < 0.8",
    "samples_to_identify": f"samples until abs(sigma_hat - 2/3) <= {IDENTIFY_TOL}",
    "dsigma_argmin_k": "k of min d sigma_hat/dt (6.16)",
    "dsigma_min": "min d sigma_hat/dt [1/s]",
    "estimate_late": "mean estimate, k > 600",
    "mu_true_late": "mean mu(true mode), k > 600",
    "mu_true_min_late": "min mu(true mode), k > 600",
    "mu_fault_early": "mean mu(faulty modes), k < 400",
    "alarm_s": "first ERROR alarm [s]",
}


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, int) or float(v).is_integer() and abs(v) >= 10:
        return f"{v:g}"
    return f"{v:.{digits}f}" if abs(v) >= 0.01 or v == 0 else f"{v:.2e}"


def markdown_table(res: dict[str, Any]) -> str:
    thesis = res["thesis"]
    mu_late_text = thesis.get("mu_late")
    lines = [
        f"| metric | thesis | ours: mean ± std [min, max] (n seeds) | ours, seed {res['seeds'][0]} |",
        "|---|---|---|---|",
    ]
    first = res["per_seed"][0]
    for key, s in res["summary"].items():
        label = METRIC_LABELS.get(
            key, key.replace("mu_late[", "mean mu(").replace("]", "), k > 600")
        )
        th = thesis.get(key)
        if th is None and key.startswith("mu_late[") and mu_late_text:
            th, mu_late_text = mu_late_text, None
        if s["n"] == 0:
            ours = "never" if key == "alarm_s" else "-"
        else:
            ours = f"{_fmt(s['mean'])} ± {_fmt(s['std'])} [{_fmt(s['min'])}, {_fmt(s['max'])}] ({s['n']})"
        lines.append(
            f"| {label} | {_fmt(th)} | {ours} | {_fmt(first.get(key)) if first.get(key) is not None else ('never' if key == 'alarm_s' else '-')} |"
        )
    return "\n".join(lines)


def write_markdown(
    results: dict[str, dict[str, Any]],
    path: str | Path,
    intro: str | None = None,
    notes: dict[str, str] | None = None,
) -> Path:
    """The results page: one table per experiment, thesis numbers beside ours."""
    path = Path(path)
    parts = [intro or "# Thesis experiments reproduced\n"]
    for name, res in results.items():
        parts.append(
            f"\n## `{name}` (section {res['section']}{', our variant' if res['variant'] else ''})\n"
        )
        parts.append(
            f"{res['title']}. {res['samples']} samples, seeds {res['seeds'][0]}..{res['seeds'][-1]}.\n\n"
        )
        parts.append(f"Overrides: `{' '.join(res['overrides'])}`\n\n")
        parts.append(markdown_table(res) + "\n")
        if res.get("figure"):
            fig = Path(res["figure"])
            try:
                rel = fig.resolve().relative_to(path.resolve().parent)
            except ValueError:
                rel = fig
            parts.append(f"\n![{name}]({rel.as_posix()})\n")
        if notes and name in notes:
            parts.append(f"\n{notes[name]}\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(parts))
    return path


# -- command line ---------------------------------------------------------------------------------
def _print_text(res: dict[str, Any]) -> None:
    print(f"{res['name']} (section {res['section']}): {res['title']}")
    print(f"  {res['samples']} samples, seeds {res['seeds']}")
    for key, s in res["summary"].items():
        th = res["thesis"].get(key)
        ours = (
            "-"
            if s["n"] == 0
            else f"{_fmt(s['mean'])} ± {_fmt(s['std'])} [{_fmt(s['min'])}, {_fmt(s['max'])}] (n={s['n']})"
        )
        print(f"  {METRIC_LABELS.get(key, key):44s} ours {ours:40s} thesis {_fmt(th)}")
    if res.get("figure"):
        print(f"  figure: {res['figure']}")


def cmd_experiment(args: argparse.Namespace) -> int:
    from hawt_bringup.cli import UsageError

    if args.seeds < 1:
        raise UsageError(f"--seeds: expected a positive integer, found {args.seeds}")
    names = list(EXPERIMENTS) if args.name == "all" else [args.name]
    results = run_all(
        args.seeds, out=args.out, markdown=args.markdown, names=names, duration=args.duration
    )
    if args.json:
        print(json.dumps(results if args.name == "all" else results[args.name], indent=1))
    else:
        for res in results.values():
            _print_text(res)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt experiment NAME [--seeds N] [--out DIR] [--json]``."""
    p = sub.add_parser(
        "experiment",
        help="reproduce a thesis experiment (KF 6.1, IMM 7.4/7.5) offline and report its metrics",
    )
    p.add_argument(
        "name",
        choices=[*EXPERIMENTS, "all"],
        metavar="NAME",
        help=f"one of: {', '.join(EXPERIMENTS)}, all",
    )
    p.add_argument(
        "--seeds", type=int, default=5, metavar="N", help="run seeds 1..N and summarize (default 5)"
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write one PNG per experiment (first seed) to DIR",
    )
    p.add_argument(
        "--markdown", default=None, metavar="FILE", help="write the results tables to FILE"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=DURATION,
        metavar="S",
        help=f"simulated seconds (default {DURATION:g})",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=cmd_experiment)
