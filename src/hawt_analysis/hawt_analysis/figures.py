"""The figures of the campaign report (matplotlib's Agg backend, no display needed): a
representative run, the detection-delay distributions and the false alarm / delay trade-off."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hawt_fdi_common import registry


def color(name: str) -> str:
    """A fixed colour per registered estimator kind (matplotlib's cycle, in registry order)."""
    return f"C{registry.kind_names().index(name) % 10}"


def label(name: str) -> str:
    """The display name of a registered estimator kind."""
    return registry.get(name).label


def _estimating(ests: dict[str, Any], fault: str) -> list[str]:
    """The estimators of a run that estimate the actuator's ``fault`` ('gain' | 'delay')."""
    return [n for n in ests if registry.get(n).fault == fault]


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def alarm_marks(
    ax: Any,
    t: np.ndarray,
    level: np.ndarray,
    color: str,
    alarms: list[float],
    label: str | None = None,
) -> None:
    """ERROR periods shaded, alarm onsets dashed."""
    err = np.asarray(level) >= 2
    if err.any():
        ax.fill_between(
            t,
            0,
            1,
            where=err,
            transform=ax.get_xaxis_transform(),
            color=color,
            alpha=0.12,
            step="post",
            linewidth=0,
        )
    for i, a in enumerate(alarms):
        ax.axvline(a, color=color, ls="--", lw=1.0, label=label if i == 0 else None)


# -- a representative run ----------------------------------------------------------------------
def _gain_panel(ax: Any, t: np.ndarray, tr: dict[str, Any]) -> None:
    ests = tr["estimators"]
    ax.plot(t, tr["pitch_gain"], "k", lw=1.5, label="true sigma")
    for n in _estimating(ests, "gain"):
        e, c, lab = ests[n], color(n), label(n)
        ax.plot(t, e["estimate"], color=c, lw=0.9, label=f"{lab} estimate")
        alarm_marks(ax, t, e["level"], c, e["alarm_times"], f"{lab} ERROR")
    ax.set_ylabel("pitch gain sigma [-]")
    ax.legend(loc="lower left", fontsize=7, ncol=3)


def _delay_panel(ax: Any, t: np.ndarray, tr: dict[str, Any]) -> None:
    ests = tr["estimators"]
    ax.plot(t, tr["pitch_delay"], "k", lw=1.5, label="true delay")
    for n in _estimating(ests, "delay"):
        e, c, lab = ests[n], color(n), label(n)
        ax.plot(t, e["estimate"], color=c, lw=0.9, label=f"{lab} estimate")
        alarm_marks(ax, t, e["level"], c, e["alarm_times"], f"{lab} ERROR")
    ax.set_ylabel("pitch delay [s]")
    ax.legend(loc="upper left", fontsize=7, ncol=3)


def _probs_panel(ax: Any, t: np.ndarray, tr: dict[str, Any]) -> None:
    for n, e in tr["estimators"].items():
        if "probs" in e:
            for j, name in enumerate(e["mode_names"]):
                ax.plot(
                    t,
                    np.asarray(e["probs"])[:, j],
                    lw=0.9,
                    color=color(n),
                    ls="-" if j else ":",
                    label=f"{label(n)}: p({name})",
                )
    ax.set_ylabel("mode probability")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="center left", fontsize=7, ncol=2)


def _wind_panel(ax: Any, t: np.ndarray, tr: dict[str, Any]) -> None:
    ax.plot(t, tr["wind_speed"], "k", lw=1.2, label="true wind")
    for n, e in tr["estimators"].items():
        ax.plot(t, e["wind"], color=color(n), lw=0.7, alpha=0.8, label=label(n))
    ax.set_ylabel("wind speed [m/s]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper left", fontsize=7, ncol=4)


def run_figure(path: Path, title: str, tr: dict[str, Any], fault: dict[str, Any] | None) -> None:
    """Estimates vs truth, ERROR periods shaded, alarm onsets dashed; IMM mode probabilities."""
    plt = pyplot()
    ests = tr["estimators"]
    panels = []
    if _estimating(ests, "gain"):
        panels.append(_gain_panel)
    if _estimating(ests, "delay"):
        panels.append(_delay_panel)
    panels += [_probs_panel, _wind_panel]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.4 * len(panels)), sharex=True)
    t = np.asarray(tr["t"])
    for ax, panel in zip(axes, panels):
        panel(ax, t, tr)
    if fault is not None:
        for ax in axes:
            ax.axvline(fault["start"], color="r", lw=0.8, alpha=0.6)
            if fault.get("end") is not None:
                ax.axvline(fault["end"], color="r", lw=0.8, alpha=0.6, ls=":")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- detection delays --------------------------------------------------------------------------
def delay_figure(path: Path, rows: list[dict[str, Any]]) -> None:
    """Detection-delay distributions (standard noise), one box per (scenario, estimator)."""
    plt = pyplot()
    rows = [r for r in rows if r.get("relevant") and r["variant"] == "standard"]
    fig, ax = plt.subplots(figsize=(10, 0.45 * max(4, len(rows)) + 1.2))
    labels = []
    for k, r in enumerate(rows):
        d = [x for x in r["delays"] if x is not None and math.isfinite(x)]
        labels.append(f"{r['scenario']} / {r['estimator']}  ({r['missed']}/{r['runs']} missed)")
        if not d:
            continue
        c = color(r["estimator"])
        ax.boxplot(
            [d],
            positions=[k],
            orientation="horizontal",
            widths=0.6,
            patch_artist=True,
            boxprops={"facecolor": c, "alpha": 0.35},
            medianprops={"color": "k"},
        )
        jitter = np.random.default_rng(k).uniform(-0.15, 0.15, len(d))
        ax.plot(d, np.full(len(d), k) + jitter, ".", color=c, ms=3)
    ax.set_yticks(np.arange(len(rows)))
    ax.set_yticklabels(labels, fontsize=7)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel("detection delay [s] (first ERROR after the onset; symlog scale)")
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- trade-off ---------------------------------------------------------------------------------
def _finite(x: float | None, y: float | None) -> bool:
    return x is not None and y is not None and math.isfinite(x) and math.isfinite(y)


def _pareto(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    pts = sorted(p for p in points if math.isfinite(p[0]) and math.isfinite(p[1]))
    front, best = [], math.inf
    for x, y in pts:
        if y < best:
            front.append((x, y))
            best = y
    return front


def _sweep_curve(ax: Any, name: str, s: dict[str, Any]) -> None:
    """Every grid point of one estimator's sweep, faint, and its Pareto front."""
    pts = [
        (s["false_alarms_per_hour"][i][j], s["median_delay"][i][j])
        for i in range(len(s["thresholds"]))
        for j in range(len(s["holds"]))
    ]
    fin = [(x, y) for x, y in pts if _finite(x, y)]
    if fin:
        ax.plot([p[0] for p in fin], [p[1] for p in fin], ".", color=color(name), alpha=0.35)
    front = _pareto(fin)
    if front:
        ax.plot(
            [p[0] for p in front],
            [p[1] for p in front],
            "-o",
            color=color(name),
            ms=4,
            label=f"{label(name)} on {s['delay_scenario']}",
        )


def tradeoff_figure(
    path: Path, sweep: dict[str, Any], defaults: dict[str, tuple[float, float]]
) -> None:
    """False alarms per hour vs median detection delay over threshold x hold, a curve per estimator
    (its Pareto front; every grid point faint; the configured default as a star)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 5))
    for name, s in sweep.items():
        _sweep_curve(ax, name, s)
        if name in defaults and _finite(*defaults[name]):
            dx, dy = defaults[name]
            ax.plot([dx], [dy], "*", color=color(name), ms=14, mec="k")
    ax.set_xscale("symlog", linthresh=0.01)
    ax.set_xlim(left=0.0)
    ax.set_yscale("log")
    ax.set_xlabel("false alarms per hour of fault-free operation (symlog; 0 = none observed)")
    ax.set_ylabel("median detection delay [s]")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:  # a campaign without a sweep has no curve
        ax.legend(fontsize=8)
    ax.set_title(
        "Trade-off over detection threshold x hold time (star: configured default)", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- per operating point -----------------------------------------------------------------------
def _op_points(bins: dict[int, dict[str, Any]], name: str, key: str, sc: str | None) -> Any:
    xs, ys = [], []
    for b in bins.values():
        e = b.get(name)
        if e is None:
            continue
        y = e[key] if sc is None else (e["faults"].get(sc) or {}).get("median_delay", math.nan)
        if y is not None and math.isfinite(y):
            xs.append(0.5 * (b["bin"][0] + b["bin"][1]))
            ys.append(y)
    return xs, ys


def op_figure(
    path: Path,
    lines: dict[str, dict[int, dict[str, Any]]],
    faults: dict[str, str],
    limits: dict[str, float],
    estimators: list[str],
) -> None:
    """Fault-free bias (top) and detection delay (bottom) against the mean wind: a colour per
    line (``lines``: name -> bin -> pooled estimators), a line style per estimator (in the
    order of ``estimators``)."""
    plt = pyplot()
    fig, (ax_b, ax_d) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    styles = ["-o", "--s", ":^", "-.v"]
    for i, (key, bins) in enumerate(lines.items()):
        c = f"C{i % 10}"
        for j, n in enumerate(estimators):
            sty = styles[j % len(styles)]
            if registry.get(n).fault == "gain":
                xs, ys = _op_points(bins, n, "bias", None)
                ax_b.plot(xs, ys, sty, color=c, ms=4, label=f"{key}: {n}")
            xs, ys = _op_points(bins, n, "", faults.get(registry.get(n).fault))
            ax_d.plot(xs, ys, sty, color=c, ms=4, label=f"{key}: {n}")
    if "bias" in limits:
        for s in (-1, 1):
            ax_b.axhline(s * limits["bias"], color="k", lw=0.8, ls=":")
    for k in ("gain_delay", "delay_delay"):
        if k in limits:
            ax_d.axhline(limits[k], color="k", lw=0.8, ls=":")
    ax_b.axhline(0.0, color="k", lw=0.5)
    ax_b.set_ylabel("fault-free bias of the estimate [-]")
    ax_d.set_ylabel("detection delay, median [s]")
    ax_d.set_xlabel("mean wind (bin centre) [m/s]")
    fault_text = ", ".join(f"{k}: {v}" for k, v in faults.items())
    ax_d.set_title(f"detection delay ({fault_text})", fontsize=9)
    for ax in (ax_b, ax_d):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
