"""``robustness.md``: the robustness campaign per envelope point, against issue 10's targets.

``python studies/robustness_report.py RESULTS [OUT.md [TRADEOFF.json ...]]`` reads the
``results.json`` (RESULTS: the file or its directory) that
``hawt evaluate ros2_ws/config/robustness.yaml --out RESULTS_DIR`` wrote. Per point (a campaign
variant): false alarms per hour of fault-free time, and per fault the median and p90 detection
delay, the missed detections and the identification error; then the targets, each met or missed
by how much.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from hawt_analysis.markdown import fmt, table

ESTIMATORS = ("kf", "imm_gain", "imm_delay")
FAULTS = ("gain_abrupt_0.67", "gain_abrupt_0.5", "gain_incipient", "delay_abrupt_0.4")
FA_PER_HOUR_MAX = 0.1
DEFAULT_POINT = "default"
# (estimator, scenario): median delay bound [s] at the default point, at every point
DELAY_BOUNDS = {
    ("kf", "gain_abrupt_0.67"): (3.0, 10.0),
    ("imm_gain", "gain_abrupt_0.67"): (2.0, 10.0),
    ("imm_delay", "delay_abrupt_0.4"): (20.0, 20.0),
}


def _rows_by(summary: list[dict[str, Any]]) -> dict[tuple[str, str, str], dict[str, Any]]:
    return {(r["variant"], r["scenario"], r["estimator"]): r for r in summary}


def _false_alarms(rows: dict, variant: str, est: str) -> tuple[int, float]:
    """False alarms and fault-free hours of one estimator at one point, over every scenario."""
    n, hours = 0, 0.0
    for (v, _, e), r in rows.items():
        if v == variant and e == est:
            n += int(r["false_alarms"])
            hours += float(r["fault_free_hours"])
    return n, hours


def _point_table(rows: dict, variant: str) -> list[str]:
    out = []
    fa_rows = []
    for est in ESTIMATORS:
        n, hours = _false_alarms(rows, variant, est)
        fa_rows.append([est, n, fmt(hours), fmt(n / hours if hours else float("nan"))])
    out += table(["estimator", "false alarms", "fault-free h", "FA/h"], fa_rows)
    out.append("")
    fault_rows = []
    for sc in FAULTS:
        for est in ESTIMATORS:
            r = rows.get((variant, sc, est))
            if r is None or not r.get("relevant"):
                continue
            d = r["delay"]
            fault_rows.append(
                [
                    sc,
                    est,
                    r["runs"],
                    fmt(d["median"]),
                    fmt(d["p90"]),
                    r["missed"],
                    fmt(r["id_error"]["median"]),
                    r.get("chattering_runs", "–"),
                ]
            )
    out += table(
        [
            "fault",
            "estimator",
            "runs",
            "median delay s",
            "p90 delay s",
            "missed",
            "id error",
            "runs with > 1 rise",
        ],
        fault_rows,
    )
    return out


def _targets(rows: dict, variants: list[str]) -> list[list[Any]]:
    res = []
    for v in variants:
        for est in ESTIMATORS:
            n, hours = _false_alarms(rows, v, est)
            rate = n / hours if hours else float("nan")
            ok = n == 0 or rate <= FA_PER_HOUR_MAX
            verdict = "met" if ok else f"missed by {fmt(rate - FA_PER_HOUR_MAX)}/h"
            res.append([v, est, f"FA/h <= {FA_PER_HOUR_MAX}", fmt(rate), verdict])
        for (est, sc), (at_default, everywhere) in DELAY_BOUNDS.items():
            r = rows.get((v, sc, est))
            if r is None:
                continue
            bound = at_default if v == DEFAULT_POINT else everywhere
            med = r["delay"]["median"]
            missed = r["missed"]
            if med is None or missed:
                verdict = f"missed ({missed} of {r['runs']} runs not detected)"
            else:
                verdict = "met" if med <= bound else f"missed by {fmt(med - bound)} s"
            res.append([v, est, f"{sc} median <= {bound:g} s, 0 missed", fmt(med), verdict])
    return res


def tradeoff_tables(study: dict[str, Any]) -> list[str]:
    """The trade-off of :mod:`tradeoff_study`: per point and estimator, FA/h and
    median delay at each design MTBFA."""
    lines = [
        f"## Trade-off: false alarms against delay, per point ({', '.join(study['points'])})",
        "",
        f"`python studies/tradeoff_study.py` ({study['seeds']} seeds per point: 1800 s "
        "fault-free and a fault at 600 s, replayed through the detector at each design MTBFA). "
        "Each cell: FA/h / median delay [s] (missed).",
        "",
    ]
    header = ["point", "estimator", *(f"{m:g} h" for m in study["mtbfa_hours"])]
    rows = []
    for point, ests in study["points"].items():
        for est, r in ests.items():
            cells = [
                f"{fmt(fa)} / {fmt(d)}" + (f" ({n})" if n else "")
                for fa, d, n in zip(r["fa_per_hour"], r["median_delay"], r["missed"])
            ]
            rows.append([point, est, *cells])
    return lines + table(header, rows)


def report(results: dict[str, Any], studies: list[dict[str, Any]] | None = None) -> str:
    """The markdown of ``results`` (a robustness campaign's ``results.json``) and of the
    trade-off ``studies``."""
    meta = results["meta"]
    rows = _rows_by(results["summary"])
    variants = list(meta["variants"])
    lines = [
        "# Robustness campaign",
        "",
        f"Campaign `{meta['campaign_file']}`: {meta['jobs']} jobs, seeds {meta['seeds']}, "
        f"wall time {fmt(meta['wall_time_s'] / 60.0)} min on this machine "
        f"(CPU {fmt(meta['cpu_time_s'] / 60.0)} min).",
        "",
        "## Targets",
        "",
    ]
    header = ["point", "estimator", "target", "measured", "verdict"]
    lines += table(header, _targets(rows, variants))
    for v in variants:
        over = meta["variants"][v].get("overrides", []) if meta["variants"][v] else []
        lines += ["", f"## {v}: `{' '.join(over) or 'the default scenario'}`", ""]
        lines += _point_table(rows, v)
    for study in studies or []:
        lines += ["", *tradeoff_tables(study)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python studies/robustness_report.py RESULTS_DIR [OUT.md [TRADEOFF.json ...]]``."""
    args = sys.argv[1:] if argv is None else argv
    src = Path(args[0])
    results = json.loads((src / "results.json" if src.is_dir() else src).read_text())
    studies = [json.loads(Path(a).read_text()) for a in args[2:]]
    text = report(results, studies)
    if len(args) > 1:
        Path(args[1]).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
