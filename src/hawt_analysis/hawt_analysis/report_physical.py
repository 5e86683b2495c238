"""The per-operating-point section of a campaign report (issue 20): per axis cell and bin of the
local mean wind, the fault-free bias, false alarms per hour, detection delays and misses, the
cells' targets met or missed, and the figure of bias and delay against the mean wind."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hawt_analysis.axes import matches
from hawt_analysis.figures import op_figure
from hawt_analysis.markdown import fmt as _f
from hawt_analysis.markdown import table as _table
from hawt_analysis.op_points import finish, pool
from hawt_analysis.targets import check_on_rows
from hawt_fdi_common import registry

METRIC_TEXT = {
    "bias": "abs bias",
    "false_alarms_per_hour": "FA/h",
    "median_delay": "delay",
    "missed": "missed",
}


def _all_estimators(rows: list[dict[str, Any]]) -> list[str]:
    """The estimators of the rows: gain estimators first, sigma estimators before banks."""
    present = {n for r in rows for n in r["estimators"]}
    kinds = [registry.get(n) for n in registry.kind_names() if n in present]
    return [k.kind for k in sorted(kinds, key=lambda k: (k.fault != "gain", k.bank))]


def _estimators(rows: list[dict[str, Any]], fault: str) -> list[str]:
    """The estimators of the rows that estimate ``fault``."""
    return [n for n in _all_estimators(rows) if registry.get(n).fault == fault]


def _delay_text(e: dict[str, Any] | None, sc: str | None) -> str:
    f = (e or {}).get("faults", {}).get(sc or "")
    if not f:
        return "-"
    return f"{_f(f['median_delay'])} ({f['missed']}/{f['runs']})"


def cell_targets(doc: dict[str, Any], levels: dict[str, str]) -> list[dict[str, Any]]:
    """The campaign's ``cells`` targets that apply to the cell of ``levels`` (as written)."""
    seen, out = set(), []
    for tg in doc["targets"]:
        if "cells" not in tg or not matches(levels, tg["cells"]):
            continue
        key = (tg["estimator"], tg["metric"], tg.get("scenario"), tg["value"])
        if key not in seen:
            seen.add(key)
            keep = ("estimator", "metric", "scenario", "op", "value", "cells")
            out.append({k: v for k, v in tg.items() if k in keep})
    return out


def target_label(tg: dict[str, Any]) -> str:
    """``kf delay gain_abrupt_0.6 <= 10``."""
    sc = f" {tg['scenario']}" if tg.get("scenario") else ""
    what = METRIC_TEXT.get(tg["metric"], tg["metric"])
    return f"{tg['estimator']} {what}{sc} {tg.get('op', '<=')} {_f(tg['value'])}"


def row_verdict(doc: dict[str, Any], row: dict[str, Any]) -> str:
    """The cell's targets on this one bin (those it has data for): met, or what it missed."""
    res = [check_on_rows(tg, [row]) for tg in cell_targets(doc, row["axes"])]
    res = [r for r in res if not (isinstance(r["measured"], float) and math.isnan(r["measured"]))]
    if not res:
        return "-"
    missed = [target_label(r) for r in res if r["status"] == "missed"]
    return "met" if not missed else "**missed**: " + "; ".join(missed)


def _header(
    axes: list[str], gain: list[str], ests: list[str], delay: list[str], faults: dict[str, str]
) -> list[str]:
    return [
        *axes,
        "bin m/s",
        "mean wind m/s",
        "fault-free h",
        *(f"{n} bias" for n in gain),
        *(f"{n} FA/h" for n in ests),
        *(f"{n} delay s on {faults.get('gain', '-')} (missed/runs)" for n in gain),
        *(f"{n} delay s on {faults.get('delay', '-')} (missed/runs)" for n in delay),
        "targets on this bin",
    ]


def op_table(doc: dict[str, Any]) -> list[str]:
    """The per-operating-point table: one row per (axis cell, bin of the local mean wind)."""
    rows = doc["operating_points"]
    meta = doc["meta"]
    axes = list(meta.get("axes") or {})
    faults = (meta.get("operating_points") or {}).get("faults") or {}
    gain, delay, ests = _estimators(rows, "gain"), _estimators(rows, "delay"), _all_estimators(rows)
    body = []
    for r in rows:
        e = r["estimators"]
        hours = max((x["hours"] for x in e.values()), default=0.0)
        body.append(
            [
                *(r["axes"].get(a, "-") for a in axes),
                f"[{_f(r['bin'][0])}, {_f(r['bin'][1])})",
                _f(r["wind"]),
                _f(hours),
                *(_f(e[n]["bias"]) if n in e else "-" for n in gain),
                *(_f(e[n]["false_alarms_per_hour"]) if n in e else "-" for n in ests),
                *(_delay_text(e.get(n), faults.get("gain")) for n in gain),
                *(_delay_text(e.get(n), faults.get("delay")) for n in delay),
                row_verdict(doc, r),
            ]
        )
    return _table(_header(axes, gain, ests, delay, faults), body)


def cells_table(doc: dict[str, Any]) -> list[str]:
    """The ``cells`` targets per axis cell, over all its bins: measured (status)."""
    res = [t for t in doc["targets"] if "cells" in t]
    if not res:
        return []
    axes = list(doc["meta"].get("axes") or {})
    labels = list(dict.fromkeys(target_label(t) for t in res))
    by_cell: dict[str, dict[str, Any]] = {}
    for t in res:
        c = by_cell.setdefault(t["variant"], {"axes": t["axes"], "cells": {}})
        c["cells"][target_label(t)] = f"{_f(t['measured'])} ({t['status']})"
    body = [
        [*(c["axes"].get(a, "-") for a in axes), *(c["cells"].get(k, "-") for k in labels)]
        for c in by_cell.values()
    ]
    n_missed = sum(1 for t in res if t["status"] == "missed")
    return [
        f"{len(res) - n_missed} of {len(res)} cell targets met or not verified, {n_missed} "
        "missed. Over all the cell's bins: abs bias the largest of its bins; FA/h and delays "
        "pooled; \"not verified\": met on fewer fault-free hours than the target requires.",
        "",
        *_table([*axes, *labels], body),
        "",
    ]


def _lines(doc: dict[str, Any]) -> dict[str, dict[int, dict[str, Any]]]:
    """Per line (the levels of every axis but the wind's) and bin: the rows pooled."""
    meta = doc["meta"]
    wind_axis = (meta.get("operating_points") or {}).get("wind_axis", "wind")
    groups: dict[str, dict[int, list[dict[str, Any]]]] = {}
    for r in doc["operating_points"]:
        key = "/".join(v for a, v in r["axes"].items() if a != wind_axis) or r["variant"]
        k = int(round(r["bin"][0] / (r["bin"][1] - r["bin"][0])))
        groups.setdefault(key, {}).setdefault(k, []).append(r)
    ests = _all_estimators(doc["operating_points"])
    return {
        key: {
            k: {"bin": rs[0]["bin"], **{n: pool(rs, n) for n in ests}}
            for k, rs in sorted(bins.items())
        }
        for key, bins in sorted(groups.items())
    }


def physical_section(doc: dict[str, Any], out: Path) -> list[str]:
    """The report's section ``Per operating point``, its figure written to ``out``."""
    meta = doc["meta"]
    op = meta.get("operating_points") or {}
    faults = op.get("faults") or {}
    # the rows' rates and medians again from their counts: a results.json has inf as null
    rows = [
        {**r, "estimators": {n: finish(e) for n, e in r["estimators"].items()}}
        for r in doc["operating_points"]
    ]
    doc = {**doc, "operating_points": rows}
    op_figure(
        out / "operating_points.png",
        _lines(doc),
        faults,
        op.get("limits") or {},
        _all_estimators(rows),
    )
    L = ["## Per operating point (axis cell x bin of the local mean wind)", ""]
    L += [
        f"A sample's operating point is its local mean wind (the cell's `wind.mean_profile`, or "
        f"`wind.mean`), binned {_f(op.get('bin_width', 1.0))} m/s wide; a fault run belongs to "
        "the bin of its onset. Bias: mean of (estimate - nominal) over the bin's fault-free "
        "samples after the warm-up (KF: sigma_hat - 1; gain IMM: its combined estimate - 1). "
        "FA/h: alarms (rising edges into ERROR) in fault-free time per hour of it. Delays: "
        "median (missed counted as late; inf: half or more missed). Targets on this bin: the "
        "cell targets below, measured on this bin alone.",
        "",
    ]
    L += op_table(doc) + [""]
    L += ["### Targets per cell", ""] + cells_table(doc)
    L += [
        "![bias and detection delay against the mean wind](operating_points.png)",
        "",
        "One line per combination of the non-wind axes, its wind-profile cells pooled per bin "
        "(x: the bin's centre); a missed median (inf) is not drawn.",
        "",
    ]
    return L
