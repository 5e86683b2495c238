"""Markdown reports with PNG figures: of an evaluation campaign (``hawt evaluate``) and of a bag
(``hawt report BAG``). Figures use matplotlib's Agg backend (no display needed)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hawt_analysis import stats

COLORS = {"kf": "tab:blue", "imm_gain": "tab:orange", "imm_delay": "tab:green"}
LABELS = {"kf": "KF (sigma_hat)", "imm_gain": "IMM gain", "imm_delay": "IMM delay"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _f(x: Any, digits: int = 3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf"
    return f"{x:.{digits}g}"


def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


# -- figures -----------------------------------------------------------------------------------
def _alarm_marks(
    ax, t: np.ndarray, level: np.ndarray, color: str, alarms: list[float], label: str | None = None
) -> None:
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


def run_figure(path: Path, title: str, tr: dict[str, Any], fault: dict[str, Any] | None) -> None:
    """Estimate vs truth with the ERROR periods shaded and alarm onsets dashed; IMM probabilities."""
    plt = _plt()
    ests = tr["estimators"]
    has_gain = any(n in ests for n in ("kf", "imm_gain"))
    has_delay = "imm_delay" in ests
    panels = int(has_gain) + int(has_delay) + 2
    fig, axes = plt.subplots(panels, 1, figsize=(10, 2.4 * panels), sharex=True)
    t = np.asarray(tr["t"])
    i = 0
    if has_gain:
        ax = axes[i]
        i += 1
        ax.plot(t, tr["pitch_gain"], "k", lw=1.5, label="true sigma")
        for n in ("kf", "imm_gain"):
            if n in ests:
                e = ests[n]
                ax.plot(t, e["estimate"], color=COLORS[n], lw=0.9, label=f"{LABELS[n]} estimate")
                _alarm_marks(ax, t, e["level"], COLORS[n], e["alarm_times"], f"{LABELS[n]} ERROR")
        ax.set_ylabel("pitch gain sigma [-]")
        ax.legend(loc="lower left", fontsize=7, ncol=3)
    if has_delay:
        ax = axes[i]
        i += 1
        e = ests["imm_delay"]
        ax.plot(t, tr["pitch_delay"], "k", lw=1.5, label="true delay")
        ax.plot(t, e["estimate"], color=COLORS["imm_delay"], lw=0.9, label="IMM delay estimate")
        _alarm_marks(ax, t, e["level"], COLORS["imm_delay"], e["alarm_times"], "IMM delay ERROR")
        ax.set_ylabel("pitch delay [s]")
        ax.legend(loc="upper left", fontsize=7, ncol=3)
    ax = axes[i]
    i += 1
    for n, e in ests.items():
        if "probs" in e:
            for j, name in enumerate(e["mode_names"]):
                ax.plot(
                    t,
                    np.asarray(e["probs"])[:, j],
                    lw=0.9,
                    color=COLORS[n],
                    ls="-" if j else ":",
                    label=f"{LABELS[n]}: p({name})",
                )
    ax.set_ylabel("mode probability")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="center left", fontsize=7, ncol=2)
    ax = axes[i]
    ax.plot(t, tr["wind_speed"], "k", lw=1.2, label="true wind")
    for n, e in ests.items():
        ax.plot(t, e["wind"], color=COLORS[n], lw=0.7, alpha=0.8, label=f"{LABELS[n]}")
    ax.set_ylabel("wind speed [m/s]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper left", fontsize=7, ncol=4)
    if fault is not None:
        for ax in axes:
            ax.axvline(fault["start"], color="r", lw=0.8, alpha=0.6)
            if fault.get("end") is not None:
                ax.axvline(fault["end"], color="r", lw=0.8, alpha=0.6, ls=":")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def delay_figure(path: Path, rows: list[dict[str, Any]]) -> None:
    """Detection-delay distributions (standard noise), one box per (scenario, estimator)."""
    plt = _plt()
    rows = [r for r in rows if r.get("relevant") and r["variant"] == "standard"]
    fig, ax = plt.subplots(figsize=(10, 0.45 * max(4, len(rows)) + 1.2))
    data, labels, colors = [], [], []
    for r in rows:
        d = [x for x in r["delays"] if x is not None and math.isfinite(x)]
        data.append(d if d else [math.nan])
        labels.append(f"{r['scenario']} / {r['estimator']}  ({r['missed']}/{r['runs']} missed)")
        colors.append(COLORS[r["estimator"]])
    pos = np.arange(len(rows))
    for k, (d, c) in enumerate(zip(data, colors)):
        if d and math.isfinite(d[0]):
            ax.boxplot(
                [d],
                positions=[k],
                orientation="horizontal",
                widths=0.6,
                patch_artist=True,
                boxprops={"facecolor": c, "alpha": 0.35},
                medianprops={"color": "k"},
            )
            ax.plot(
                d,
                np.full(len(d), k) + np.random.default_rng(k).uniform(-0.15, 0.15, len(d)),
                ".",
                color=c,
                ms=3,
            )
    ax.set_yticks(pos)
    ax.set_yticklabels(labels, fontsize=7)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel("detection delay [s] (first ERROR after the onset; symlog scale)")
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _pareto(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    pts = sorted(p for p in points if math.isfinite(p[0]) and math.isfinite(p[1]))
    front, best = [], math.inf
    for x, y in pts:
        if y < best:
            front.append((x, y))
            best = y
    return front


def tradeoff_figure(
    path: Path, sweep: dict[str, Any], defaults: dict[str, tuple[float, float]]
) -> None:
    """False alarms per hour vs median detection delay over threshold x hold, a curve per estimator
    (its Pareto front; every grid point faint; the configured default as a star)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    for name, s in sweep.items():
        pts = []
        for i, _thr in enumerate(s["thresholds"]):
            for j, _hold in enumerate(s["holds"]):
                pts.append((s["false_alarms_per_hour"][i][j], s["median_delay"][i][j]))
        fin = [
            (x, y)
            for x, y in pts
            if x is not None and y is not None and math.isfinite(x) and math.isfinite(y)
        ]
        if fin:
            ax.plot([p[0] for p in fin], [p[1] for p in fin], ".", color=COLORS[name], alpha=0.35)
        front = _pareto(fin)
        if front:
            ax.plot(
                [p[0] for p in front],
                [p[1] for p in front],
                "-o",
                color=COLORS[name],
                ms=4,
                label=f"{LABELS[name]} on {s['delay_scenario']}",
            )
        if name in defaults:
            dx, dy = defaults[name]
            if dx is not None and dy is not None and math.isfinite(dx) and math.isfinite(dy):
                ax.plot([dx], [dy], "*", color=COLORS[name], ms=14, mec="k")
    ax.set_xscale("symlog", linthresh=0.01)
    ax.set_xlim(left=0.0)
    ax.set_yscale("log")
    ax.set_xlabel("false alarms per hour of fault-free operation (symlog; 0 = none observed)")
    ax.set_ylabel("median detection delay [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        "Trade-off over detection threshold x hold time (star: configured default)", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- campaign report ---------------------------------------------------------------------------
TARGET_TEXT = {
    "median_delay": "median detection delay [s]",
    "missed": "missed detections",
    "isolated": "fraction of detections isolated to the true mode",
    "false_alarms": "false alarms in fault-free operation",
}


def _default_point(
    name: str, s: dict[str, Any], defaults_cfg: dict[str, Any]
) -> tuple[float, float] | None:
    d = defaults_cfg.get(name)
    if not d:
        return None
    try:
        i = [round(x, 9) for x in s["thresholds"]].index(round(d[0], 9))
        j = [round(x, 9) for x in s["holds"]].index(round(d[1], 9))
    except ValueError:
        return None
    return s["false_alarms_per_hour"][i][j], s["median_delay"][i][j]


def _variant_observations(summary: list[dict[str, Any]]) -> list[str]:
    std = {(r["scenario"], r["estimator"]): r for r in summary if r["variant"] == "standard"}
    out = []
    for r in summary:
        if r["variant"] == "standard" or not r.get("relevant"):
            continue
        s = std.get((r["scenario"], r["estimator"]))
        if s is None:
            continue
        if (
            r["missed"] != 0
            or s["missed"] != 0
            or abs((r["median_delay"] or 0) - (s["median_delay"] or 0)) > 1.0
        ):
            out.append(
                f"* `{r['variant']}` {r['scenario']} / {r['estimator']}: {r['missed']} of {r['runs']} missed, median delay "
                f"{_f(r['median_delay'])} s (standard: {s['missed']} of {s['runs']} missed, {_f(s['median_delay'])} s)"
            )
    return out


def write_campaign_report(doc: dict[str, Any], traces: dict[Any, Any], out: Path) -> None:
    from hawt_common.config import defaults

    out = Path(out)
    meta = doc["meta"]
    est_cfg = meta.get("estimator_config") or defaults()["estimators"]
    kf_rule = est_cfg["kf"].get("detector", "threshold")
    imm_rule = {n: est_cfg[n].get("detector", "probability") for n in ("imm_gain", "imm_delay")}
    default_rules = {
        n: (est_cfg[n]["threshold_raise"], est_cfg[n]["hold"])
        for n in imm_rule
        if imm_rule[n] == "probability"
    }
    if kf_rule == "threshold":
        default_rules["kf"] = (est_cfg["kf"]["threshold_raise"], est_cfg["kf"]["hold"])
    L = [f"# Evaluation of the fault estimators: campaign `{meta['campaign']}`", ""]
    L += [
        f"Generated by `hawt evaluate {meta['campaign_file']} --jobs {meta['jobs']}` "
        f"(wall time {meta['wall_time_s'] / 60:.1f} min, CPU time {meta['cpu_time_s'] / 60:.1f} min). "
        "Every run is a seeded closed-loop simulation (`hawt_controller.closed_loop.simulate`) with the KF "
        "(`KFEstimator`) and the IMMs (`IMMEstimator`, gain and delay banks) stepped over it sample by sample, "
        "exactly as the nodes do; the alarm levels are the estimators' own (default detector configuration).",
        "",
    ]
    if meta.get("note"):
        L += [f"**{meta['note']}**", ""]
    kf = est_cfg["kf"]
    kf_desc = {
        "threshold": f"threshold: sigma_hat < {kf['threshold_raise']} held {kf['hold']} s",
        "derivative": f"derivative: d sigma_hat/dt < {kf.get('derivative_threshold')} 1/s",
    }.get(
        kf_rule, f"{kf_rule}: target mean time between false alarms {kf.get('cusum_mtbfa_hours')} h"
    )
    L += [
        "Estimator configuration (base scenario, snapshotted when the campaign started): "
        f"KF detector **{kf_desc}** (clear above {kf['threshold_clear']}); "
        + "; ".join(
            f"{LABELS[n]}: "
            + (
                f"1 - mu_nominal > {est_cfg[n]['threshold_raise']} held {est_cfg[n]['hold']} s"
                if imm_rule[n] == "probability"
                else f"**likelihood-ratio CUSUM of the modes, h = {est_cfg[n].get('cusum_h')}** "
                f"(clear: 1 - mu_nominal < {est_cfg[n]['threshold_clear']} for {est_cfg[n]['hold']} s)"
            )
            + f", pi11 {est_cfg[n]['pi11']}"
            for n in ("imm_gain", "imm_delay")
        )
        + ".",
        "",
    ]
    L += ["## Targets", ""]
    rows = []
    for tg in doc["targets"]:
        measured, goal = tg["measured"], tg["value"]
        what = f"{LABELS[tg['estimator']]}: {TARGET_TEXT.get(tg['metric'], tg['metric'])}" + (
            f" on `{tg['scenario']}`" if tg.get("scenario") else ""
        )
        if tg["status"] == "met":
            by = "-"
        elif tg["status"] == "not verified":
            by = f"{tg['note'].split('; ')[-1]}"
        elif measured is None or (isinstance(measured, float) and math.isinf(measured)):
            by = (
                "not measurable (half or more of the runs missed)"
                if tg["metric"] == "median_delay"
                else "not measured"
            )
        else:
            by = f"by {_f(abs(measured - goal))}" + (
                f" ({_f(100 * abs(measured - goal) / goal, 3)} % of the target)" if goal else ""
            )
        rows.append(
            [what, f"{tg['op']} {_f(goal)}", _f(measured), f"**{tg['status']}**", by, tg["note"]]
        )
    L += _table(["target", "required", "measured", "status", "missed by", "basis"], rows)
    L += [
        "",
        "Median delays count missed detections as infinitely late. Standard noise, default wind, seeds as listed below.",
        "",
    ]

    L += ["## Results per scenario", ""]
    rows = []
    for r in doc["summary"]:
        if r["scenario"] != "fault_free" and not r.get("relevant"):
            continue
        d = r.get("delay") or {}
        idd = r.get("id_error") or {}
        ct = r.get("clear_time") or {}
        rows.append(
            [
                r["scenario"],
                r["variant"],
                r["estimator"],
                r["runs"],
                f"{r['missed']}" if "missed" in r else "-",
                f"{_f(d.get('median'))} [{_f(d.get('p10'))}, {_f(d.get('p90'))}]" if d else "-",
                _f(idd.get("median")) if idd else "-",
                (_f(r.get("isolated")) + f" ({r.get('true_mode')})") if "isolated" in r else "-",
                (f"{_f(ct.get('median'))} ({r.get('never_cleared', 0)} never)" if ct else "-"),
                r["false_alarms"],
                f"{r['fault_free_hours']:.2f}",
                _f(r["false_alarms_per_hour"]),
                _f((r.get("vaf_wind") or {}).get("median"), 4),
            ]
        )
    L += _table(
        [
            "scenario",
            "variant",
            "estimator",
            "runs",
            "missed",
            "delay median [p10, p90] s",
            "id. error median",
            "isolated",
            "clear time median s",
            "false alarms",
            "fault-free h",
            "FA/h",
            "wind VAF median %",
        ],
        rows,
    )
    L += [""]
    tot = doc["false_alarm_totals"]
    L += [
        "False alarms over all standard-noise fault-free time (fault-free runs plus the time before the onset of every fault run):",
        "",
    ]
    L += _table(
        ["estimator", "false alarms", "fault-free hours", "per hour"],
        [
            [
                LABELS[k],
                v["false_alarms"],
                f"{v['fault_free_hours']:.1f}",
                _f(v["false_alarms_per_hour"]),
            ]
            for k, v in tot.items()
        ],
    )
    L += [""]

    obs = _variant_observations(doc["summary"])
    if obs:
        L += (
            ["Variants compared with standard noise (same scenarios, fewer seeds):", ""]
            + obs
            + [""]
        )
    L += ["## Trade-off: false alarms vs detection delay", ""]
    sweep = doc["sweep"]
    defaults_pts = {
        n: p for n, s in sweep.items() if (p := _default_point(n, s, default_rules)) is not None
    }
    tradeoff_figure(out / "tradeoff.png", sweep, defaults_pts)
    L += [
        "Detection threshold and hold time swept offline on the stored per-sample detection statistic "
        "(KF: sigma_hat < threshold, clear above threshold + 0.1, `ThresholdDetector`; IMM: 1 - mu_nominal > threshold, "
        "clear below the configured clear threshold, `HoldHysteresis`). False alarms: all standard-noise fault-free time; "
        "delay: the scenario named in the legend. No re-simulation."
        + (
            ""
            if kf_rule == "threshold"
            else f" The KF's configured detector is `{kf_rule}`, not the threshold rule swept here, so the KF curve "
            "has no star and its points are not the alarms of the tables above."
        )
        + "".join(
            f" The {LABELS[n]} detector is the likelihood-ratio CUSUM, not the probability rule swept here (no star)."
            for n in imm_rule
            if imm_rule[n] == "cusum"
        ),
        "",
        "![trade-off](tradeoff.png)",
        "",
    ]
    for name, s in sweep.items():
        L += [
            f"**{LABELS[name]}** (delay on `{s['delay_scenario']}`, {s['runs']} runs; {s['fault_free_hours']:.1f} fault-free h): "
            "median delay [s] / false alarms per hour; rows threshold, columns hold [s]",
            "",
        ]
        hdr = ["threshold"] + [f"hold {h:g}" for h in s["holds"]]
        rr = []
        for i, thr in enumerate(s["thresholds"]):
            rr.append(
                [f"{thr:g}"]
                + [
                    f"{_f(s['median_delay'][i][j])} / {_f(s['false_alarms_per_hour'][i][j])}"
                    for j in range(len(s["holds"]))
                ]
            )
        L += _table(hdr, rr) + [""]

    L += ["## Detection-delay distributions", "", "![delays](delays.png)", ""]
    delay_figure(out / "delays.png", doc["summary"])

    L += [
        "## Representative runs (first seed of each scenario, standard noise)",
        "",
        "Black: truth; coloured: estimates; shaded: ERROR; dashed: alarm (rising edge into ERROR); red lines: fault start / end.",
        "",
    ]
    faults = {(r["scenario"], r["variant"]): r["fault"] for r in doc["runs"]}
    for (sc, var), tr in sorted(traces.items()):
        if var != "standard":
            continue
        fn = f"run_{sc}.png".replace("/", "_")
        desc = meta["scenarios"].get(sc, {}).get("description") or sc
        seed = min(r["seed"] for r in doc["runs"] if r["scenario"] == sc and r["variant"] == var)
        run_figure(out / fn, f"{sc} ({var}, seed {seed}): {desc}", tr, faults.get((sc, var)))
        L += [f"### {sc}", "", desc, "", f"![{sc}]({fn})", ""]

    L += ["## Campaign", ""]
    L += _table(
        ["scenario", "duration s", "estimators", "overrides"],
        [
            [
                k,
                _f(v.get("duration") or 300.0),
                ", ".join(v.get("estimators") or []),
                "`" + " ".join(v.get("overrides") or []) + "`",
            ]
            for k, v in meta["scenarios"].items()
        ],
    )
    L += [
        "",
        "Variants: "
        + "; ".join(
            f"`{k}` ({', '.join((v or {}).get('overrides') or []) or 'standard noise'}"
            f"{', seeds ' + str(v['seeds']) if (v or {}).get('seeds') else ''}"
            f"{', at most ' + _f(v['max_duration']) + ' s' if (v or {}).get('max_duration') else ''})"
            for k, v in meta["variants"].items()
        )
        + f". Seeds per scenario: {meta['seeds']}. "
        f"Warm-up excluded from false alarms and VAF: {meta['warmup']} s.",
        "",
    ]
    L += [
        "## Definitions",
        "",
        "* **alarm**: a rising edge of the estimator's alarm level into ERROR;",
        "* **detection delay**: first sample in ERROR at or after the fault onset, minus the onset; none = **missed**;",
        "* **false alarm**: an alarm raised while the plant is fault-free (whole fault-free runs, and before the onset in fault runs); "
        "per hour of that time;",
        "* **identification error**: mean |estimate - truth| from the alarm to the end of the fault (or of the run); "
        "KF: sigma_hat, IMM: the combined estimate (7.9); **isolated**: the mode the alarm names "
        "(probability rule: the most probable faulty mode; CUSUM: the mode of the largest CUSUM) is the bank mode nearest the true value "
        "(with one faulty mode, as in the two-mode banks, every detection is isolated);",
        "* **clear time**: intermittent fault detected while on, time from its end until the level leaves ERROR "
        '("never": still in ERROR at the end of the run);',
        "* **wind VAF**: 100 (1 - var(v - v_hat) / var(v)) % of the rotor-effective wind estimate over the whole run.",
        "",
        "Full numbers per run: `results.json`.",
    ]
    (out / "report.md").write_text("\n".join(L) + "\n")


# -- bag report --------------------------------------------------------------------------------
def _bag_series(bag: Path) -> dict[str, Any]:
    from hawt_bag import BagReader
    from hawt_bag.cdr import decode_float64_multi_array

    from hawt_analysis.bag_summary import decode_diagnostic_level, topic_series

    with BagReader(bag) as r:
        topics = dict(r.topics())
    s: dict[str, Any] = {"topics": topics}
    for key in (
        "truth/pitch_gain",
        "truth/pitch_delay",
        "truth/wind_speed",
        "fdi/kf/pitch_gain",
        "fdi/kf/wind_speed",
        "fdi/imm/pitch_gain",
        "fdi/imm/pitch_delay",
        "fdi/imm/gain/wind_speed",
        "fdi/imm/delay/wind_speed",
        "measurements/rotor_speed",
    ):
        t, v = topic_series(bag, key)
        if len(t):
            s[key] = (t, v)
    probs_topics = [n for n in topics if n.endswith("mode_probabilities")]
    alarm_topics = [n for n in topics if n.endswith("/alarm")]
    probs: dict[str, Any] = {n: ([], [], None) for n in probs_topics}
    alarms: dict[str, Any] = {n: ([], []) for n in alarm_topics}
    if probs_topics or alarm_topics:
        with BagReader(bag) as r:
            for topic, _mt, t, data in r.messages(probs_topics + alarm_topics):
                if topic in probs:
                    vals, dims, _ = decode_float64_multi_array(data)
                    probs[topic][0].append(t)
                    probs[topic][1].append(vals)
                    if probs[topic][2] is None and dims:
                        probs[topic] = (probs[topic][0], probs[topic][1], dims[0][0])
                else:
                    lvl, _kv = decode_diagnostic_level(data)
                    alarms[topic][0].append(t)
                    alarms[topic][1].append(lvl)
    s["probs"] = {k: (np.array(v[0], dtype=np.int64), v[1], v[2]) for k, v in probs.items() if v[0]}
    s["alarms"] = {
        k: (np.array(v[0], dtype=np.int64), np.array(v[1], dtype=int))
        for k, v in alarms.items()
        if v[0]
    }
    return s


def _level_at(alarm: tuple[np.ndarray, np.ndarray], t_ns: np.ndarray) -> np.ndarray:
    """Alarm level (latched, last published) at each time of ``t_ns``."""
    at, al = alarm
    idx = np.searchsorted(at, t_ns, side="right") - 1
    return np.where(idx >= 0, al[np.clip(idx, 0, None)], 0)


def bag_report(bag: str | Path, out: str | Path) -> dict[str, Any]:
    """Figures (estimates vs truth with alarms, mode probabilities) and a summary of a bag."""
    bag = Path(bag)
    if not bag.exists():
        raise FileNotFoundError(f"bag {str(bag)!r}: no such file or directory")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = _bag_series(bag)
    starts = [v[0][0] for k, v in s.items() if isinstance(v, tuple) and len(v[0])]
    t0 = min(starts) if starts else 0

    def rel(t):
        return (np.asarray(t) - t0) * 1e-9

    lines: list[str] = [f"bag {bag}: {len(s['topics'])} topics"]
    L = [
        f"# Report of bag `{bag.name}`",
        "",
        f"Generated by `hawt report {bag}`. Time axis: seconds from the first message; estimates and truth are paired by log time (interpolated).",
        "",
    ]
    # alarms and detection
    rows = []
    onset = None
    for key, kind in (("truth/pitch_gain", "gain"), ("truth/pitch_delay", "delay")):
        if key in s:
            t, v = s[key]
            dev = np.flatnonzero(np.abs(v - v[0]) > 1e-9)
            if dev.size:
                onset = (kind, float(rel(t[dev[0]])), float(v[dev[0]]))
                break
    for topic, (at, al) in sorted(s["alarms"].items()):
        tl = rel(at)
        edges = [float(x) for x in stats.alarm_times(tl, al)]
        delay = stats.detection_delay(tl, al, onset[1]) if onset else math.nan
        fa = stats.false_alarms(tl, al, onset[1] if onset else None)
        rows.append(
            [
                f"`{topic}`",
                len(edges),
                ", ".join(f"{x:.1f}" for x in edges[:8]) + (" ..." if len(edges) > 8 else ""),
                _f(delay) if onset else "n/a",
                fa,
                {0: "OK", 1: "WARN", 2: "ERROR"}.get(int(al[-1]), al[-1]),
            ]
        )
        tail = f", delay {_f(delay)} s after the {onset[0]} fault onset" if onset else ""
        lines.append(f"{topic}: {len(edges)} alarm(s) at {[round(x, 1) for x in edges[:8]]}{tail}")
    L += ["## Fault and alarms", ""]
    L += [
        f"True fault: **{onset[0]}** fault from t = {onset[1]:.1f} s (value {onset[2]:.4g})."
        if onset
        else (
            "No fault in the recorded truth."
            if "truth/pitch_gain" in s
            else "No truth topics in the bag (not a simulation recording)."
        ),
        "",
    ]
    if rows:
        L += _table(
            [
                "alarm topic",
                "alarms",
                "alarm times s",
                "detection delay s",
                "alarms before onset",
                "final level",
            ],
            rows,
        ) + [""]
    else:
        L += ["No alarm topics in the bag.", ""]
    # identification and VAF
    rows = []
    pairs = (
        ("fdi/kf/pitch_gain", "truth/pitch_gain"),
        ("fdi/imm/pitch_gain", "truth/pitch_gain"),
        ("fdi/imm/pitch_delay", "truth/pitch_delay"),
        ("fdi/kf/wind_speed", "truth/wind_speed"),
        ("fdi/imm/gain/wind_speed", "truth/wind_speed"),
        ("fdi/imm/delay/wind_speed", "truth/wind_speed"),
    )
    for key, truth_key in pairs:
        if key in s and truth_key in s:
            te, ve = s[key]
            tt, vt = s[truth_key]
            truth_i = np.interp(te, tt, vt)
            if "wind" in key:
                rows.append([f"`{key}`", "wind VAF %", _f(stats.vaf(truth_i, ve), 4)])
            else:
                sel = rel(te) >= (onset[1] if onset else 0.0)
                err = float(np.mean(np.abs(ve[sel] - truth_i[sel]))) if sel.any() else None
                rows.append(
                    [
                        f"`{key}`",
                        "mean abs error after the onset" if onset else "mean abs error",
                        _f(err),
                    ]
                )
    if rows:
        L += ["## Estimation quality", ""] + _table(["topic", "metric", "value"], rows) + [""]
        lines += [f"{r[0].strip('`')}: {r[1]} {r[2]}" for r in rows]
    # figures
    plt = _plt()
    panels = [
        p
        for p in ("gain", "delay", "probs", "wind")
        if (
            p == "gain"
            and any(k in s for k in ("fdi/kf/pitch_gain", "fdi/imm/pitch_gain", "truth/pitch_gain"))
        )
        or (p == "delay" and any(k in s for k in ("fdi/imm/pitch_delay", "truth/pitch_delay")))
        or (p == "probs" and s["probs"])
        or (p == "wind" and any(k.endswith("wind_speed") for k in s if isinstance(s[k], tuple)))
    ]
    if panels:
        fig, axes = plt.subplots(
            len(panels), 1, figsize=(10, 2.4 * len(panels)), sharex=True, squeeze=False
        )
        colors = {"kf": "tab:blue", "imm/gain": "tab:orange", "imm/delay": "tab:green"}
        for ax, p in zip(axes[:, 0], panels):
            if p in ("gain", "delay"):
                tk = f"truth/pitch_{p}"
                if tk in s:
                    ax.plot(rel(s[tk][0]), s[tk][1], "k", lw=1.5, label=tk)
                for key in (f"fdi/kf/pitch_{p}", f"fdi/imm/pitch_{p}"):
                    if key in s:
                        ax.plot(
                            rel(s[key][0]),
                            s[key][1],
                            lw=0.9,
                            label=key,
                            color=colors["kf" if "/kf/" in key else f"imm/{p}"],
                        )
                for topic, (at, al) in s["alarms"].items():
                    src = (
                        "kf"
                        if "/kf/" in topic
                        else (
                            "imm/gain"
                            if "/gain/" in topic
                            else ("imm/delay" if "/delay/" in topic else None)
                        )
                    )
                    if src is None or (p == "gain") != (src in ("kf", "imm/gain")):
                        continue
                    tl = rel(at)
                    for i, a in enumerate(stats.alarm_times(tl, al)):
                        ax.axvline(
                            a,
                            color=colors[src],
                            ls="--",
                            lw=1.0,
                            label=f"{topic} ERROR" if i == 0 else None,
                        )
                ax.set_ylabel("sigma [-]" if p == "gain" else "delay [s]")
            elif p == "probs":
                for topic, (pt, pv, _label) in s["probs"].items():
                    arr = np.array([list(v) for v in pv], dtype=float)
                    for j in range(arr.shape[1]):
                        ax.plot(rel(pt), arr[:, j], lw=0.9, label=f"{topic.split('/')[-2]} p_{j}")
                ax.set_ylabel("mode probability")
                ax.set_ylim(-0.05, 1.05)
            else:
                for key in (
                    "truth/wind_speed",
                    "fdi/kf/wind_speed",
                    "fdi/imm/gain/wind_speed",
                    "fdi/imm/delay/wind_speed",
                ):
                    if key in s:
                        ax.plot(
                            rel(s[key][0]),
                            s[key][1],
                            "k" if key.startswith("truth") else "-",
                            lw=1.2 if key.startswith("truth") else 0.7,
                            label=key,
                        )
                ax.set_ylabel("wind [m/s]")
            if onset:
                ax.axvline(onset[1], color="r", lw=0.8, alpha=0.6)
            ax.legend(fontsize=7, loc="best", ncol=2)
        axes[-1, 0].set_xlabel("time [s]")
        fig.suptitle(f"bag {bag.name}", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "bag_estimates.png", dpi=90)
        plt.close(fig)
        L += [
            "## Figures",
            "",
            "Black: truth; dashed: alarms (rising edge into ERROR); red: fault onset.",
            "",
            "![estimates](bag_estimates.png)",
            "",
        ]
    L += ["## Topics", ""] + _table(
        ["topic", "type"], [[f"`{k}`", v] for k, v in sorted(s["topics"].items())]
    )
    (out / "report.md").write_text("\n".join(L) + "\n")
    return {"lines": lines, "onset": onset}
