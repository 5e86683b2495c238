"""``hawt report BAG``: figures and a Markdown summary of a recorded or replayed bag: the alarms
and their delay after the fault onset in the recorded truth, the estimation quality, and the
estimates against the truth over time."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from hawt_analysis import stats
from hawt_analysis.figures import color, pyplot
from hawt_analysis.markdown import fmt as _f
from hawt_analysis.markdown import table as _table
from hawt_fdi_common import registry

TRUTH = {"gain": "truth/pitch_gain", "delay": "truth/pitch_delay", "wind": "truth/wind_speed"}


def _estimates(what: str) -> list[tuple[str, str]]:
    """(topic, kind) of every registered kind's output of ``what``: its estimate of the pitch
    ``gain`` or ``delay`` (``fdi/.../pitch_<what>``), or its ``wind`` speed estimate."""
    end = "/wind_speed" if what == "wind" else f"/pitch_{what}"
    return [(t.name, k.kind) for k in registry.kinds() for t in k.topics if t.name.endswith(end)]


def _series() -> tuple[str, ...]:
    est = [t for what in ("gain", "delay", "wind") for t, _ in _estimates(what)]
    return (*TRUTH.values(), *est, "measurements/rotor_speed")


def _quality_pairs() -> tuple[tuple[str, str], ...]:  # (estimate, truth)
    return tuple((t, TRUTH[w]) for w in ("gain", "delay", "wind") for t, _ in _estimates(w))


ALARM_HEADER = [
    "alarm topic",
    "alarms",
    "alarm times s",
    "detection delay s",
    "alarms before onset",
    "final level",
]


# -- reading -----------------------------------------------------------------------------------
def _probs_and_alarms(bag: Path, topics: dict[str, str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Mode probabilities (stamps, vectors, label) and alarm levels (stamps, levels) per topic."""
    from hawt_bag.cdr import decode_diagnostic_status, decode_float64_multi_array

    from hawt_bag import BagReader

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
                    lvl, _kv = decode_diagnostic_status(data)
                    alarms[topic][0].append(t)
                    alarms[topic][1].append(lvl)
    return (
        {k: (np.array(v[0], dtype=np.int64), v[1], v[2]) for k, v in probs.items() if v[0]},
        {
            k: (np.array(v[0], dtype=np.int64), np.array(v[1], dtype=int))
            for k, v in alarms.items()
            if v[0]
        },
    )


def _bag_series(bag: Path) -> dict[str, Any]:
    from hawt_bag.summary import topic_series

    from hawt_bag import BagReader

    with BagReader(bag) as r:
        topics = dict(r.topics())
    s: dict[str, Any] = {"topics": topics}
    for key in _series():
        t, v = topic_series(bag, key)
        if len(t):
            s[key] = (t, v)
    s["probs"], s["alarms"] = _probs_and_alarms(bag, topics)
    return s


class BagData:
    """The series of a bag with times relative to its first message."""

    def __init__(self, bag: Path) -> None:
        self.bag = bag
        self.s = _bag_series(bag)
        starts = [v[0][0] for v in self.s.values() if isinstance(v, tuple) and len(v[0])]
        self.t0 = min(starts) if starts else 0
        self.onset = self._onset()

    def rel(self, t: Any) -> np.ndarray:
        """Log times [ns] as seconds from the first message."""
        return (np.asarray(t) - self.t0) * 1e-9

    def _onset(self) -> tuple[str, float, float] | None:
        """(fault kind, onset [s], value) of the first change of the recorded truth."""
        for key, kind in (("truth/pitch_gain", "gain"), ("truth/pitch_delay", "delay")):
            if key in self.s:
                t, v = self.s[key]
                dev = np.flatnonzero(np.abs(v - v[0]) > 1e-9)
                if dev.size:
                    return kind, float(self.rel(t[dev[0]])), float(v[dev[0]])
        return None


# -- alarms and quality ------------------------------------------------------------------------
def _alarms(b: BagData, lines: list[str]) -> list[str]:
    s, onset = b.s, b.onset
    rows = []
    for topic, (at, al) in sorted(s["alarms"].items()):
        tl = b.rel(at)
        edges = [float(x) for x in stats.alarm_times(tl, al)]
        delay = stats.detection_delay(tl, al, onset[1]) if onset else math.nan
        rows.append(
            [
                f"`{topic}`",
                len(edges),
                ", ".join(f"{x:.1f}" for x in edges[:8]) + (" ..." if len(edges) > 8 else ""),
                _f(delay) if onset else "n/a",
                stats.false_alarms(tl, al, onset[1] if onset else None),
                {0: "OK", 1: "WARN", 2: "ERROR"}.get(int(al[-1]), al[-1]),
            ]
        )
        tail = f", delay {_f(delay)} s after the {onset[0]} fault onset" if onset else ""
        lines.append(f"{topic}: {len(edges)} alarm(s) at {[round(x, 1) for x in edges[:8]]}{tail}")
    if onset:
        fault = (
            f"True fault: **{onset[0]}** fault from t = {onset[1]:.1f} s (value {onset[2]:.4g})."
        )
    elif "truth/pitch_gain" in s:
        fault = "No fault in the recorded truth."
    else:
        fault = "No truth topics in the bag (not a simulation recording)."
    L = ["## Fault and alarms", "", fault, ""]
    return L + (_table(ALARM_HEADER, rows) + [""] if rows else ["No alarm topics in the bag.", ""])


def _quality(b: BagData, lines: list[str]) -> list[str]:
    s, onset = b.s, b.onset
    rows = []
    for key, truth_key in _quality_pairs():
        if key not in s or truth_key not in s:
            continue
        te, ve = s[key]
        tt, vt = s[truth_key]
        truth_i = np.interp(te, tt, vt)
        if "wind" in key:
            rows.append([f"`{key}`", "wind VAF %", _f(stats.vaf(truth_i, ve), 4)])
        else:
            sel = b.rel(te) >= (onset[1] if onset else 0.0)
            err = float(np.mean(np.abs(ve[sel] - truth_i[sel]))) if sel.any() else None
            what = "mean abs error after the onset" if onset else "mean abs error"
            rows.append([f"`{key}`", what, _f(err)])
    if not rows:
        return []
    lines += [f"{r[0].strip('`')}: {r[1]} {r[2]}" for r in rows]
    return ["## Estimation quality", ""] + _table(["topic", "metric", "value"], rows) + [""]


# -- figure ------------------------------------------------------------------------------------
def _panels(s: dict[str, Any]) -> list[str]:
    wanted = {
        p: any(k in s for k in [TRUTH[p], *(t for t, _ in _estimates(p))])
        for p in ("gain", "delay")
    }
    wanted["probs"] = bool(s["probs"])
    wanted["wind"] = any(k.endswith("wind_speed") for k in s if isinstance(s[k], tuple))
    return [p for p, on in wanted.items() if on]


def _alarm_kind(topic: str) -> str | None:
    """The registered kind whose alarm ``topic`` (absolute) is, if any."""
    for k in registry.kinds():
        if topic.endswith("/" + k.alarm.name):
            return k.kind
    return None


def _parameter_panel(ax: Any, b: BagData, p: str) -> None:
    """Truth, estimates and alarm onsets of the pitch ``p`` (gain or delay)."""
    s = b.s
    tk = TRUTH[p]
    if tk in s:
        ax.plot(b.rel(s[tk][0]), s[tk][1], "k", lw=1.5, label=tk)
    for key, kind in _estimates(p):
        if key in s:
            ax.plot(b.rel(s[key][0]), s[key][1], lw=0.9, label=key, color=color(kind))
    for topic, (at, al) in s["alarms"].items():
        kind = _alarm_kind(topic)
        if kind is None or registry.get(kind).fault != p:
            continue
        for i, a in enumerate(stats.alarm_times(b.rel(at), al)):
            label = f"{topic} ERROR" if i == 0 else None
            ax.axvline(a, color=color(kind), ls="--", lw=1.0, label=label)
    ax.set_ylabel("sigma [-]" if p == "gain" else "delay [s]")


def _probs_panel(ax: Any, b: BagData) -> None:
    for topic, (pt, pv, _label) in b.s["probs"].items():
        arr = np.array([list(v) for v in pv], dtype=float)
        for j in range(arr.shape[1]):
            ax.plot(b.rel(pt), arr[:, j], lw=0.9, label=f"{topic.split('/')[-2]} p_{j}")
    ax.set_ylabel("mode probability")
    ax.set_ylim(-0.05, 1.05)


def _wind_panel(ax: Any, b: BagData) -> None:
    for key in [TRUTH["wind"], *(t for t, _ in _estimates("wind"))]:
        if key in b.s:
            truth = key.startswith("truth")
            ax.plot(
                b.rel(b.s[key][0]),
                b.s[key][1],
                "k" if truth else "-",
                lw=1.2 if truth else 0.7,
                label=key,
            )
    ax.set_ylabel("wind [m/s]")


def _figure(b: BagData, out: Path) -> list[str]:
    panels = _panels(b.s)
    if not panels:
        return []
    plt = pyplot()
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(10, 2.4 * len(panels)), sharex=True, squeeze=False
    )
    for ax, p in zip(axes[:, 0], panels):
        if p in ("gain", "delay"):
            _parameter_panel(ax, b, p)
        elif p == "probs":
            _probs_panel(ax, b)
        else:
            _wind_panel(ax, b)
        if b.onset:
            ax.axvline(b.onset[1], color="r", lw=0.8, alpha=0.6)
        ax.legend(fontsize=7, loc="best", ncol=2)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"bag {b.bag.name}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "bag_estimates.png", dpi=90)
    plt.close(fig)
    return [
        "## Figures",
        "",
        "Black: truth; dashed: alarms (rising edge into ERROR); red: fault onset.",
        "",
        "![estimates](bag_estimates.png)",
        "",
    ]


def bag_report(bag: str | Path, out: str | Path) -> dict[str, Any]:
    """Figures (estimates vs truth with alarms, mode probabilities) and a summary of a bag."""
    bag = Path(bag)
    if not bag.exists():
        raise FileNotFoundError(f"bag {str(bag)!r}: no such file or directory")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    b = BagData(bag)
    lines: list[str] = [f"bag {bag}: {len(b.s['topics'])} topics"]
    L = [
        f"# Report of bag `{bag.name}`",
        "",
        f"Generated by `hawt report {bag}`. Time axis: seconds from the first message; estimates "
        "and truth are paired by log time (interpolated).",
        "",
    ]
    L += _alarms(b, lines) + _quality(b, lines) + _figure(b, out)
    L += ["## Topics", ""] + _table(
        ["topic", "type"], [[f"`{k}`", v] for k, v in sorted(b.s["topics"].items())]
    )
    (out / "report.md").write_text("\n".join(L) + "\n")
    return {"lines": lines, "onset": b.onset}


def cmd_report(args: argparse.Namespace) -> int:
    """``hawt report BAG``: figures and a summary of a bag."""
    bag = Path(args.bag).resolve()
    out = Path(args.out) if args.out else bag.parent / (bag.name + "_report")
    try:
        summary = bag_report(args.bag, out)
    except FileNotFoundError as exc:
        print(f"hawt report: {exc}", file=sys.stderr)
        return 2
    for line in summary["lines"]:
        print(line)
    print(f"report -> {out / 'report.md'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt report BAG`` to the ``hawt`` sub-command parser."""
    p = sub.add_parser(
        "report", help="figures and a summary (report.md) from a recorded or replayed bag"
    )
    p.add_argument("bag", metavar="BAG")
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output directory (default: <bag>_report next to the bag)",
    )
    p.set_defaults(func=cmd_report)
