"""The targets of a campaign checked against its aggregated results."""

from __future__ import annotations

import math
from typing import Any

from hawt_analysis.campaign import CampaignError


def _false_alarms(tg: dict[str, Any], agg: dict[str, Any]) -> tuple[float, str, float]:
    """(false alarms, note, fault-free hours) of the target's estimator."""
    tot = agg["false_alarm_totals"].get(tg["estimator"])
    measured = float(tot["false_alarms"]) if tot else math.nan
    hours = tot["fault_free_hours"] if tot else 0.0
    note = f"{hours:.1f} h fault-free (standard noise)"
    if tg.get("min_hours") and hours < tg["min_hours"]:
        note += f"; only {hours:.1f} of the required {tg['min_hours']:.0f} h observed"
    return measured, note, hours


def _scenario_metric(tg: dict[str, Any], agg: dict[str, Any]) -> tuple[float, str]:
    """(measured value, note) of a per-scenario target."""
    metric = tg["metric"]
    key = (tg["estimator"], tg["scenario"], tg.get("variant", "standard"))
    row = next(
        (r for r in agg["table"] if (r["estimator"], r["scenario"], r["variant"]) == key),
        None,
    )
    if row is None:
        return math.nan, "not run"
    if metric == "median_delay":
        return row["median_delay"], f"{row['runs']} runs, {row['missed']} missed"
    if metric == "missed":
        return float(row["missed"]), f"of {row['runs']} runs"
    if metric == "isolated":
        note = f"detected runs whose mode at the alarm is {row.get('true_mode')}"
        return row.get("isolated", math.nan), note
    raise CampaignError(f"targets: unknown metric {metric!r}")


def check_target(tg: dict[str, Any], agg: dict[str, Any]) -> dict[str, Any]:
    """Measured value, status (met, missed, not verified), margin and note of target ``tg``."""
    op, goal = tg.get("op", "<="), float(tg["value"])
    res: dict[str, Any] = dict(tg)
    short_of_hours = False
    if tg["metric"] == "false_alarms":
        measured, note, res["hours"] = _false_alarms(tg, agg)
        short_of_hours = bool(tg.get("min_hours")) and res["hours"] < tg["min_hours"]
    else:
        measured, note = _scenario_metric(tg, agg)
    ok = (
        (measured <= goal if op == "<=" else measured >= goal)
        if not math.isnan(measured)
        else False
    )
    status = "not verified" if ok and short_of_hours else ("met" if ok else "missed")
    res.update(
        measured=measured,
        status=status,
        margin=(measured - goal) if math.isfinite(measured) else measured,
        note=note,
    )
    return res


def _status(
    measured: float, op: str, goal: float, short_of_hours: bool
) -> tuple[str, float]:
    ok = (
        (measured <= goal if op == "<=" else measured >= goal)
        if not math.isnan(measured)
        else False
    )
    status = "not verified" if ok and short_of_hours else ("met" if ok else "missed")
    return status, (measured - goal) if math.isfinite(measured) else measured


def check_on_rows(tg: dict[str, Any], rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Target ``tg`` measured on per-operating-point rows (one cell's, or one bin's):
    :func:`hawt_analysis.op_points.measure`."""
    from hawt_analysis.op_points import measure

    try:
        measured, hours, note = measure(tg, rows)
    except ValueError as exc:
        raise CampaignError(str(exc)) from None
    short = bool(tg.get("min_hours")) and hours < tg["min_hours"]
    if short:
        note += f"; only {hours:.1f} of the required {tg['min_hours']:g} h observed"
    status, margin = _status(measured, tg.get("op", "<="), float(tg["value"]), short)
    return {**tg, "measured": measured, "status": status, "margin": margin, "note": note}


def cell_targets(
    campaign: dict[str, Any], agg: dict[str, Any], tg: dict[str, Any]
) -> list[dict[str, Any]]:
    """A target with ``cells: {axis: level(s)}``, checked on every matching axis cell."""
    from hawt_analysis.axes import matches

    rows = agg.get("operating_points")
    if rows is None:
        raise CampaignError("targets: a target with 'cells' needs an operating_points section")
    out = []
    for cell in campaign.get("cells", []):
        levels = campaign["variants"][cell]["axes"]
        if matches(levels, tg["cells"]):
            res = check_on_rows(tg, [r for r in rows if r["variant"] == cell])
            out.append({**res, "variant": cell, "axes": levels})
    return out


def check_targets(campaign: dict[str, Any], agg: dict[str, Any]) -> list[dict[str, Any]]:
    """Measured value, pass/fail and the margin of every target of the campaign (a target with
    ``cells``: one per matching axis cell)."""
    out = []
    for tg in campaign.get("targets", []):
        if "cells" in tg:
            out += cell_targets(campaign, agg, tg)
        else:
            out.append(check_target(tg, agg))
    return out
