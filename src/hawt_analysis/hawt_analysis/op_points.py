"""The campaign per operating point: the local mean wind binned, per axis cell (issue 20).

A campaign with an ``operating_points`` section::

    operating_points:
      bin_width: 1.0       # m/s: a sample's operating point is its local mean wind (the
                           # wind.mean_profile, or wind.mean), binned [k w, (k + 1) w)
      faults: {gain: gain_abrupt_0.6, delay: delay_abrupt_0.4}   # the scenarios of the delays

adds to every run's estimator metrics (:func:`run_bins`), per bin of its fault-free time (after
the warm-up, before any onset): the samples, the sum of (estimate - nominal) over those with a
finite estimate (the bias; KF: sigma_hat - 1, gain IMM: its combined estimate - 1, delay IMM:
its delay estimate - the nominal delay), the false alarms (by the bin of their time) and the
bin of the fault onset. :func:`op_rows` pools them per (variant, bin): the rows of the report's
per-operating-point table (:mod:`hawt_analysis.report_physical`); :func:`measure` evaluates a
target on a set of rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from hawt_analysis import stats
from hawt_analysis.aggregate import median_with_missed


def bin_of(v: float | np.ndarray, width: float) -> Any:
    """The bin index of mean wind ``v``: floor(v / width) (+1e-9: a mean on an edge is its own
    bin's lower edge)."""
    return np.floor(np.asarray(v, dtype=float) / width + 1e-9).astype(int)


def run_bins(
    t: Sequence[float],
    estimate: Sequence[float],
    nominal: float,
    level: Sequence[int],
    local_wind: Sequence[float],
    onset: float | None,
    warmup: float,
    Ts: float,
    width: float,
) -> dict[str, Any]:
    """Per bin of ``local_wind`` over the fault-free time (warmup <= t < onset): samples ``n``,
    ``err_sum`` and ``err_n`` (sum and count of the finite estimate - ``nominal``),
    ``false_alarms``; and ``onset_bin``, the bin of the local mean at the onset (None)."""
    t = np.asarray(t, dtype=float)
    est = np.asarray(estimate, dtype=float)
    lw = np.asarray(local_wind, dtype=float)
    sel = t >= warmup - 1e-9
    if onset is not None:
        sel &= t < onset - 1e-9
    k = bin_of(lw, width)
    alarms = stats.alarm_times(t, level)
    alarms = alarms[(alarms >= warmup - 1e-9) & (alarms < (onset or math.inf) - 1e-9)]
    k_alarm = k[np.searchsorted(t, alarms - 1e-9)] if alarms.size else np.array([], dtype=int)
    bins: dict[str, dict[str, Any]] = {}
    for b in np.unique(k[sel]):
        s = sel & (k == b)
        err = est[s] - nominal
        err = err[np.isfinite(err)]
        bins[str(int(b))] = {
            "n": int(np.count_nonzero(s)),
            "hours": float(np.count_nonzero(s)) * Ts / 3600.0,
            "err_sum": float(np.sum(err)),
            "err_n": int(err.size),
            "wind_sum": float(np.sum(lw[s])),
            "false_alarms": int(np.count_nonzero(k_alarm == b)),
        }
    onset_bin = None
    if onset is not None and t.size:
        onset_bin = int(k[min(int(np.searchsorted(t, onset - 1e-9)), t.size - 1)])
    return {"bins": bins, "onset_bin": onset_bin}


# -- pooled per (variant, bin) -----------------------------------------------------------------
def _empty_est() -> dict[str, Any]:
    return {"n": 0, "hours": 0.0, "err_sum": 0.0, "err_n": 0, "false_alarms": 0, "delays": {}}


def _add_run(rows: dict[tuple[str, int], dict[str, Any]], r: dict[str, Any], width: float) -> None:
    for name, m in r["estimators"].items():
        op = m.get("op")
        if op is None:
            continue
        for b, c in op["bins"].items():
            row = rows.setdefault((r["variant"], int(b)), {"estimators": {}, "wind_sum": 0.0})
            e = row["estimators"].setdefault(name, _empty_est())
            for key in ("n", "hours", "err_sum", "err_n", "false_alarms"):
                e[key] += c[key]
            if name == next(iter(r["estimators"])):  # the wind once per run, not per estimator
                row["wind_sum"] += c["wind_sum"]
                row["wind_n"] = row.get("wind_n", 0) + c["n"]
        if r["fault"] is not None and m.get("relevant") and op["onset_bin"] is not None:
            row = rows.setdefault((r["variant"], op["onset_bin"]), {"estimators": {}})
            row.setdefault("wind_sum", 0.0)
            e = row["estimators"].setdefault(name, _empty_est())
            e["delays"].setdefault(r["scenario"], []).append(m["delay"])


def num(x: Any) -> float:
    """A number of a results document: None (JSON's NaN) as NaN."""
    return math.nan if x is None else float(x)


def finish(e: dict[str, Any]) -> dict[str, Any]:
    """An estimator's pooled counts with bias, false alarms per hour and the per-scenario
    delay summary (runs, missed, median with missed counted as late)."""
    out = dict(e)
    out["delays"] = {sc: [num(x) for x in d] for sc, d in e["delays"].items()}
    out["bias"] = e["err_sum"] / e["err_n"] if e["err_n"] else math.nan
    out["false_alarms_per_hour"] = stats.false_alarms_per_hour(e["false_alarms"], e["hours"])
    out["faults"] = {
        sc: {
            "runs": len(d),
            "missed": int(sum(1 for x in d if not math.isfinite(x))),
            "median_delay": median_with_missed(d),
        }
        for sc, d in out["delays"].items()
    }
    return out


def op_rows(campaign: dict[str, Any], results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The per-(variant, bin) rows: the variant's axis levels, the bin's edges and the mean of
    its local mean wind, and per estimator :func:`finish` of its pooled counts."""
    width = float((campaign.get("operating_points") or {}).get("bin_width", 1.0))
    acc: dict[tuple[str, int], dict[str, Any]] = {}
    for r in results:
        _add_run(acc, r, width)
    rows = []
    for (var, b), row in sorted(acc.items()):
        v = campaign["variants"].get(var) or {}
        rows.append(
            {
                "variant": var,
                "axes": dict(v.get("axes") or {}),
                "bin": [b * width, (b + 1) * width],
                "wind": row["wind_sum"] / row["wind_n"] if row.get("wind_n") else math.nan,
                "estimators": {n: finish(e) for n, e in sorted(row["estimators"].items())},
            }
        )
    return rows


def pool(rows: list[dict[str, Any]], name: str) -> dict[str, Any]:
    """Estimator ``name``'s counts of ``rows`` pooled (:func:`finish` of the sums)."""
    e = _empty_est()
    for row in rows:
        x = row["estimators"].get(name)
        if x is None:
            continue
        for key in ("n", "hours", "err_sum", "err_n", "false_alarms"):
            e[key] += x[key]
        for sc, d in x["delays"].items():
            e["delays"].setdefault(sc, []).extend(d)
    return finish(e)


def measure(tg: dict[str, Any], rows: list[dict[str, Any]]) -> tuple[float, float, str]:
    """(measured value, fault-free hours, note) of target ``tg`` on ``rows`` (one cell's bins,
    or one bin): ``bias`` the largest |bias| over the rows; ``false_alarms_per_hour`` pooled;
    ``median_delay`` and ``missed`` of ``tg['scenario']`` pooled."""
    name, metric = tg["estimator"], tg["metric"]
    p = pool(rows, name)
    if metric == "bias":
        b = [abs(num(r["estimators"][name]["bias"])) for r in rows if name in r["estimators"]]
        b = [x for x in b if math.isfinite(x)]
        return (max(b) if b else math.nan), p["hours"], f"largest |bias| of {len(b)} bins"
    if metric == "false_alarms_per_hour":
        note = f"{p['false_alarms']} in {p['hours']:.2f} h fault-free"
        return p["false_alarms_per_hour"], p["hours"], note
    f = p["faults"].get(tg.get("scenario", ""))
    if f is None:
        return math.nan, p["hours"], "not run"
    if metric == "median_delay":
        return f["median_delay"], p["hours"], f"{f['runs']} runs, {f['missed']} missed"
    if metric == "missed":
        return float(f["missed"]), p["hours"], f"of {f['runs']} runs"
    raise ValueError(f"targets: unknown per-cell metric {metric!r}")
