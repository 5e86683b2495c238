"""A campaign's per-run metrics pooled per (scenario, variant, estimator), and the detector
sweep pooled per estimator."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hawt_fdi_common.registry import kind_names

from hawt_analysis import stats
from hawt_fdi_common import registry


def median_with_missed(delays: list[float]) -> float:
    """Median with missed detections (NaN) counted as infinitely late; inf if half or more
    missed."""
    if not delays:
        return math.nan
    v = np.array([d if math.isfinite(d) else math.inf for d in delays])
    return float(np.median(v)) if np.sum(np.isinf(v)) * 2 < len(v) else math.inf


def _groups(results: list[dict[str, Any]]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in results:
        for name, m in r["estimators"].items():
            groups.setdefault((r["scenario"], r["variant"], name), []).append(
                {**m, "seed": r["seed"], "fault": r["fault"], "duration": r["duration"]}
            )
    return groups


def _fault_row(ms: list[dict[str, Any]]) -> dict[str, Any]:
    """Detection delays of a fault scenario; for the relevant estimator identification,
    clear time and isolation."""
    delays = [m["delay"] for m in ms]
    row: dict[str, Any] = {
        "relevant": bool(ms[0].get("relevant")),
        "delay": stats.summarize(delays),
        "delays": delays,
        "median_delay": median_with_missed(delays),
        "missed": int(sum(1 for d in delays if not math.isfinite(d))),
    }
    if not row["relevant"]:
        return row
    row["id_error"] = stats.summarize([m.get("id_error", math.nan) for m in ms])
    rises = [m["rises"] for m in ms if "rises" in m]
    if rises:  # alarm rises per fault episode: 1 = no chattering
        row["rises_max"] = int(max(rises))
        row["chattering_runs"] = int(sum(1 for r in rises if r > 1))
    if ms[0]["fault"].get("end") is not None:
        cleared = [m["clear_time"] for m in ms if "clear_time" in m]
        row["clear_time"] = stats.summarize(cleared)
        row["never_cleared"] = int(sum(1 for c in cleared if not math.isfinite(c)))
    iso = [m["isolated"] for m in ms if "isolated" in m]
    if iso:
        row["isolated"] = float(np.mean(iso))
        row["mode_correct_fraction"] = stats.summarize(
            [m.get("mode_correct_fraction", math.nan) for m in ms]
        )
        row["true_mode"] = ms[0].get("true_mode")
    return row


def _row(sc: str, var: str, name: str, ms: list[dict[str, Any]]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "scenario": sc,
        "variant": var,
        "estimator": name,
        "runs": len(ms),
        "false_alarms": int(sum(m["false_alarms"] for m in ms)),
        "fault_free_hours": float(sum(m["fault_free_hours"] for m in ms)),
        "vaf_wind": stats.summarize([m["vaf_wind"] for m in ms]),
    }
    row["false_alarms_per_hour"] = stats.false_alarms_per_hour(
        row["false_alarms"], row["fault_free_hours"]
    )
    if ms[0]["fault"] is not None:
        row.update(_fault_row(ms))
    return row


def _false_alarm_totals(table: list[dict[str, Any]]) -> dict[str, Any]:
    """Per estimator: false alarms over all standard-noise fault-free time."""
    totals = {}
    for name in kind_names():
        rows = [r for r in table if r["estimator"] == name and r["variant"] == "standard"]
        if rows:
            fa, h = sum(r["false_alarms"] for r in rows), sum(r["fault_free_hours"] for r in rows)
            totals[name] = {
                "false_alarms": fa,
                "fault_free_hours": h,
                "false_alarms_per_hour": stats.false_alarms_per_hour(fa, h),
            }
    return totals


def aggregate(campaign: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary table, the false-alarm totals and the pooled sweep of a campaign's results;
    with ``operating_points``, the per-(variant, bin) rows (:mod:`hawt_analysis.op_points`)."""
    table = [_row(sc, var, name, ms) for (sc, var, name), ms in sorted(_groups(results).items())]
    out = {
        "table": table,
        "false_alarm_totals": _false_alarm_totals(table),
        "sweep": aggregate_sweep(campaign, results),
    }
    if campaign.get("operating_points") is not None:
        from hawt_analysis.op_points import op_rows

        out["operating_points"] = op_rows(campaign, results)
    return out


def _sweep_of(
    grid: dict[str, Any], dsc: str | None, ms: list[tuple[dict[str, Any], dict[str, Any]]]
) -> dict[str, Any]:
    nt, nh = len(grid["thresholds"]), len(grid["holds"])
    fa = np.zeros((nt, nh))
    hours = sum(m["fault_free_hours"] for _, m in ms)
    delays: list[list[list[float]]] = [[[] for _ in range(nh)] for _ in range(nt)]
    for r, m in ms:
        fa += np.array(m["sweep"]["false_alarms"], dtype=float)
        if r["scenario"] == dsc:
            for i in range(nt):
                for j in range(nh):
                    delays[i][j].append(m["sweep"]["delay"][i][j])
    return {
        "thresholds": list(grid["thresholds"]),
        "holds": list(grid["holds"]),
        "delay_scenario": dsc,
        "fault_free_hours": hours,
        "false_alarms": fa.astype(int).tolist(),
        "false_alarms_per_hour": (fa / hours if hours > 0 else fa * math.nan).tolist(),
        "median_delay": [[median_with_missed(d) for d in row] for row in delays],
        "missed": [[int(sum(1 for x in d if not math.isfinite(x))) for d in row] for row in delays],
        "runs": len(delays[0][0]) if nt and nh else 0,
    }


def aggregate_sweep(campaign: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, Any]:
    """Per estimator: false alarms per hour (all standard-noise fault-free time) and the median
    detection delay on its delay scenario, per (threshold, hold)."""
    sw = campaign.get("sweep") or {}
    out = {}
    for name in kind_names():
        grid = sw.get(registry.get(name).detector_family)
        dsc = (sw.get("delay_scenario") or {}).get(name)
        ms = [
            (r, r["estimators"][name])
            for r in results
            if r["variant"] == "standard"
            and name in r["estimators"]
            and "sweep" in r["estimators"][name]
        ]
        if grid and ms:
            out[name] = _sweep_of(grid, dsc, ms)
    return out
