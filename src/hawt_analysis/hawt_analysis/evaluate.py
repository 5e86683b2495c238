"""``hawt evaluate CAMPAIGN.yaml`` and ``hawt report BAG``: offline evaluation of the estimators.

A campaign (``ros2_ws/config/campaign.yaml``) lists scenarios (overrides of a base scenario),
variants (standard noise, no noise, ...), seeds and the estimators to run on each. One job is one
(scenario, variant, seed): a closed-loop simulation (:func:`hawt_controller.closed_loop.simulate`)
and every listed estimator stepped over it with the nodes' cores
(:class:`hawt_fdi_kf.estimator.KFEstimator`, :class:`hawt_fdi_imm.estimator.IMMEstimator`).
Jobs run on a process pool; a progress bar with the estimated time left goes to stderr. Each job
returns its metrics (:mod:`hawt_analysis.stats`), the threshold x hold sweep of its stored
detection statistic, and for the first seed the traces used by the figures. ``results.json``,
``report.md`` and the figures are written to ``--out`` (default ``docs/evaluation/``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hawt_analysis import stats

REPO = Path(__file__).resolve().parents[3]
DEFAULT_OUT = REPO / "docs" / "evaluation"
ESTIMATORS = ("kf", "imm_gain", "imm_delay")
COST = {
    "sim": 0.7,
    "kf": 1.0,
    "imm_gain": 2.0,
    "imm_delay": 2.0,
}  # relative cost per step (for the ETA)


class CampaignError(ValueError):
    """A campaign file does not describe a valid campaign."""


# -- campaign ----------------------------------------------------------------------------------
def load_campaign(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except OSError as exc:
        raise CampaignError(f"campaign {str(p)!r}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise CampaignError(f"campaign {str(p)!r}: not valid YAML: {exc}") from None
    if (
        not isinstance(data, dict)
        or not isinstance(data.get("scenarios"), dict)
        or not data["scenarios"]
    ):
        raise CampaignError(
            f"campaign {str(p)!r}: expected a mapping with a non-empty 'scenarios' mapping"
        )
    base = data.get("base")
    data["base_path"] = str((p.parent / base).resolve()) if base else None
    # snapshot of the base scenario: every job uses the same configuration even if the file is
    # edited while the campaign runs
    data["base_data"] = _read_base(data["base_path"])
    data["path"] = str(p)
    data.setdefault("name", p.stem)
    data.setdefault("seeds", 20)
    data.setdefault("warmup", 0.0)
    data.setdefault("variants", {"standard": {"overrides": []}})
    data.setdefault("defaults", {})
    data.setdefault("sweep", {})
    data.setdefault("targets", [])
    for name, sc in data["scenarios"].items():
        if not isinstance(sc, dict):
            raise CampaignError(f"scenarios.{name}: expected a mapping")
        bad = [e for e in sc.get("estimators", []) if e not in ESTIMATORS]
        if bad or not sc.get("estimators"):
            raise CampaignError(
                f"scenarios.{name}.estimators: expected a non-empty list of {list(ESTIMATORS)}, found {sc.get('estimators')!r}"
            )
        for v in sc.get("variants", list(data["variants"])):
            if v not in data["variants"]:
                raise CampaignError(
                    f"scenarios.{name}.variants: unknown variant {v!r}; expected one of {sorted(data['variants'])}"
                )
    return data


def _read_base(path: str | None) -> dict[str, Any]:
    from hawt_common.config import load_scenario

    if path is None:
        return {}
    load_scenario(path)  # validate now: a bad base is refused before any job starts
    return yaml.safe_load(Path(path).read_text()) or {}


def scenario_of(job: dict[str, Any]) -> dict[str, Any]:
    """The validated scenario of a job: the snapshotted base with the job's overrides and seed."""
    from hawt_common.config import apply_overrides, validate

    data = apply_overrides(job["base_data"], job["overrides"])
    data["seed"] = job["seed"]
    return validate(data)


def _seeds(spec: Any) -> list[int]:
    if isinstance(spec, int):
        return list(range(1, spec + 1))
    return [int(s) for s in spec]


def plan(campaign: dict[str, Any]) -> list[dict[str, Any]]:
    """One job per (scenario, variant, seed)."""
    jobs = []
    for name, sc in campaign["scenarios"].items():
        for vname in sc.get("variants", list(campaign["variants"])):
            var = campaign["variants"][vname] or {}
            dur = float(sc.get("duration", campaign["defaults"].get("duration", 300.0)))
            if var.get("max_duration") is not None:
                dur = min(dur, float(var["max_duration"]))
            seeds = _seeds(sc.get("seeds", var.get("seeds", campaign["seeds"])))
            for i, seed in enumerate(seeds):
                jobs.append(
                    {
                        "scenario": name,
                        "variant": vname,
                        "seed": seed,
                        "representative": i == 0,
                        "base_data": campaign["base_data"],
                        "overrides": [
                            *sc.get("overrides", []),
                            *var.get("overrides", []),
                            f"duration={dur}",
                        ],
                        "estimators": list(sc["estimators"]),
                        "warmup": float(campaign["warmup"]),
                        "sweep": campaign["sweep"],
                        "cost": dur * (COST["sim"] + sum(COST[e] for e in sc["estimators"])),
                    }
                )
    return jobs


# -- one job -----------------------------------------------------------------------------------
def _fault_of(cfg: dict[str, Any]) -> dict[str, Any] | None:
    """The scenario's active fault: kind, parameter, start, end of the faulty window, value."""
    from hawt_plant_sim.faults import delay_schedule, gain_schedule

    for param, sched in (("gain", gain_schedule(cfg)), ("delay", delay_schedule(cfg))):
        if sched.kind != "none":
            end = sched.end if sched.kind == "intermittent" and sched.period is None else None
            return {
                "param": param,
                "kind": sched.kind,
                "start": sched.start,
                "end": end,
                "value": sched.value,
                "nominal": sched.nominal,
            }
    return None


def _run_estimator(name: str, cfg: dict[str, Any], run: Any) -> dict[str, np.ndarray]:
    from hawt_fdi_common.estimator import Sample
    from hawt_fdi_kf.estimator import KFEstimator

    rs, acc, cmd = (
        run["rotor_speed"].tolist(),
        run["acc_nodding"].tolist(),
        run["pitch_command"].tolist(),
    )
    stamps = run.stamps_ns.tolist()
    n = len(stamps)
    level = np.empty(n, dtype=np.int8)
    est = np.empty(n)
    wind = np.empty(n)
    if name == "kf":
        kf = KFEstimator.from_config(cfg)
        for k in range(n):
            o = kf.step(Sample(stamps[k], rs[k], acc[k], cmd[k]))
            level[k] = o.alarm.level
            est[k] = o.values["pitch_gain"]
            wind[k] = o.values["wind_speed"]
        return {"level": level, "estimate": est, "stat": est, "wind": wind}
    from hawt_fdi_imm.estimator import IMMEstimator

    imm = IMMEstimator.from_config(cfg, name.split("_", 1)[1])
    key = imm.estimate_key
    nm = len(imm.mode_names)
    probs = np.empty((n, nm))
    named = np.full(n, -1, dtype=np.int8)  # the mode the alarm names
    pkeys = [f"p_{j}" for j in range(nm)]
    for k in range(n):
        o = imm.step(Sample(stamps[k], rs[k], acc[k], cmd[k]))
        v = o.values
        level[k] = o.alarm.level
        est[k] = v[key]
        wind[k] = v["wind_speed"]
        probs[k] = [v[p] for p in pkeys]
        if imm.alarm_mode is not None:
            named[k] = imm.alarm_mode
    most = np.argmax(probs, axis=1)
    return {
        "level": level,
        "estimate": est,
        "stat": 1.0 - probs[:, imm.nominal],
        "wind": wind,
        "probs": probs,
        "mode_values": np.array(imm.values, dtype=float),
        "mode_names": list(imm.mode_names),
        "most_likely": most,
        "named": named,
        "clear": imm.threshold_clear,
        "nominal": imm.nominal,
    }


def _levels_fn(name: str, tr: dict[str, Any], Ts: float):
    if name == "kf":
        return lambda t, s, thr, hold: stats.kf_threshold_levels(t, s, thr, hold, Ts=Ts)
    clear = float(tr["clear"])
    return lambda t, s, thr, hold: stats.probability_levels(t, s, thr, hold, clear, Ts=Ts)


def _decimate(x: np.ndarray, n_max: int = 4000) -> np.ndarray:
    step = max(1, int(math.ceil(len(x) / n_max)))
    return x[::step]


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    """Simulate one (scenario, variant, seed) and evaluate every listed estimator on it."""
    from hawt_controller.closed_loop import simulate

    t0 = time.perf_counter()
    cfg = scenario_of(job)
    run = simulate(cfg)
    t = run.stamps_ns * 1e-9
    Ts = cfg["sample_time"]
    fault = _fault_of(cfg)
    onset = fault["start"] if fault else None
    warm = job["warmup"]
    wsel = t >= warm - 1e-9
    out: dict[str, Any] = {k: job[k] for k in ("scenario", "variant", "seed")}
    out.update(
        duration=float(cfg["duration"]),
        fault=fault,
        noise=bool(cfg["noise"]["enabled"]),
        estimators={},
    )
    traces: dict[str, Any] = {}
    if job["representative"]:
        traces = {
            "t": _decimate(t),
            "pitch_gain": _decimate(run["pitch_gain"]),
            "pitch_delay": _decimate(run["pitch_delay"]),
            "wind_speed": _decimate(run["wind_speed"]),
            "estimators": {},
        }
    for name in job["estimators"]:
        tr = _run_estimator(name, cfg, run)
        lv = tr["level"]
        m: dict[str, Any] = {
            "false_alarms": stats.false_alarms(t, lv, onset, warm),
            "fault_free_hours": stats.fault_free_hours(t, onset, warm, Ts),
            "alarm_times": [float(a) for a in stats.alarm_times(t, lv)],
            "vaf_wind": stats.vaf(run["wind_speed"][wsel], tr["wind"][wsel]),
        }
        relevant = fault is not None and (
            name == "kf" and fault["param"] == "gain" or name == f"imm_{fault['param']}"
        )
        if fault is not None:
            d = stats.detection_delay(t, lv, onset)
            m["delay"] = d
            m["missed"] = stats.missed(d)
            truth = run["pitch_gain"] if fault["param"] == "gain" else run["pitch_delay"]
            m["relevant"] = relevant
            if relevant:
                m["id_error"] = stats.identification_error(
                    t,
                    tr["estimate"],
                    truth,
                    onset + d if math.isfinite(d) else math.nan,
                    fault["end"],
                )
                if (
                    fault["end"] is not None and math.isfinite(d) and onset + d < fault["end"]
                ):  # detected while the fault was on
                    m["clear_time"] = stats.clear_time(t, lv, fault["end"])
                if "probs" in tr:
                    vals = tr["mode_values"]
                    dist = np.abs(vals - fault["value"])
                    dist[tr["nominal"]] += (
                        1e-9  # a value half-way between modes belongs to the faulty one
                    )
                    true_mode = int(np.argmin(dist))
                    m["true_mode"] = tr["mode_names"][true_mode]
                    if math.isfinite(d):
                        k_alarm = int(np.searchsorted(t, onset + d - 1e-9))
                        m["alarm_mode"] = tr["mode_names"][int(tr["named"][k_alarm])]
                        m["isolated"] = bool(tr["named"][k_alarm] == true_mode)
                        sel = t >= onset + d - 1e-9
                        if fault["end"] is not None:
                            sel &= t < fault["end"]
                        m["mode_correct_fraction"] = (
                            float(np.mean(tr["most_likely"][sel] == true_mode))
                            if np.any(sel)
                            else math.nan
                        )
        grid_name = "kf" if name == "kf" else "imm"
        grid = job["sweep"].get(grid_name)
        if grid:
            m["sweep"] = stats.sweep_detector(
                t,
                tr["stat"],
                _levels_fn(name, tr, Ts),
                grid["thresholds"],
                grid["holds"],
                onset,
                warm,
            )
        out["estimators"][name] = m
        if job["representative"]:
            e = {
                "estimate": _decimate(tr["estimate"]),
                "level": _decimate(tr["level"]),
                "stat": _decimate(tr["stat"]),
                "wind": _decimate(tr["wind"]),
                "alarm_times": m["alarm_times"],
            }
            if "probs" in tr:
                e["probs"] = _decimate(tr["probs"])
                e["mode_names"] = tr["mode_names"]
            traces["estimators"][name] = e
    out["elapsed_s"] = time.perf_counter() - t0
    return {"result": out, "traces": traces}


# -- progress ----------------------------------------------------------------------------------
def _fmt_s(s: float) -> str:
    s = max(0, int(round(s)))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Progress:
    """A one-line progress bar on stderr weighted by the jobs' estimated cost, with ETA."""

    def __init__(self, total_cost: float, n_jobs: int, stream=None, width: int = 30) -> None:
        self.total, self.n, self.width = total_cost, n_jobs, width
        self.done_cost, self.done = 0.0, 0
        self.t0 = time.monotonic()
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_print = -1.0

    def update(self, cost: float, label: str = "") -> None:
        self.done_cost += cost
        self.done += 1
        el = time.monotonic() - self.t0
        frac = self.done_cost / self.total if self.total > 0 else 1.0
        eta = el * (1.0 - frac) / frac if frac > 0 else float("nan")
        fill = int(round(frac * self.width))
        line = f"[{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.n} jobs {100 * frac:5.1f}% elapsed {_fmt_s(el)} ETA {_fmt_s(eta)} {label}"
        if self.tty:
            self.stream.write("\r" + line[:150].ljust(150))
            if self.done == self.n:
                self.stream.write("\n")
        elif self.done == self.n or el - self._last_print >= 10.0:
            self._last_print = el
            self.stream.write(line + "\n")
        self.stream.flush()


def run_campaign(
    campaign: dict[str, Any], jobs: int | None = None, progress: bool = True
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Run every job (in a pool of ``jobs`` processes; 1: in this process). -> (results, traces)."""
    todo = sorted(plan(campaign), key=lambda j: -j["cost"])  # longest first: better load balance
    n = jobs or os.cpu_count() or 1
    bar = Progress(sum(j["cost"] for j in todo), len(todo)) if progress else None
    results, traces = [], {}

    def take(job, res):
        results.append(res["result"])
        if res["traces"]:
            traces[(job["scenario"], job["variant"])] = res["traces"]
        if bar:
            bar.update(job["cost"], f"{job['scenario']}/{job['variant']}/seed {job['seed']}")

    if n <= 1 or len(todo) <= 1:
        for job in todo:
            take(job, run_job(job))
    else:
        import multiprocessing as mp

        with mp.get_context("fork" if sys.platform.startswith("linux") else None).Pool(
            min(n, len(todo))
        ) as pool:
            for idx, res in pool.imap_unordered(_indexed, list(enumerate(todo))):
                take(todo[idx], res)
    results.sort(key=lambda r: (r["scenario"], r["variant"], r["seed"]))
    return results, traces


def _indexed(item):
    i, job = item
    return i, run_job(job)


# -- aggregation -------------------------------------------------------------------------------
def json_safe(x: Any) -> Any:
    """``x`` with NaN and infinities as None and numpy scalars as Python numbers, for JSON."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.generic):
        return json_safe(x.item())
    return x


def median_with_missed(delays: list[float]) -> float:
    """Median with missed detections (NaN) counted as infinitely late; inf if half or more missed."""
    if not delays:
        return math.nan
    v = np.array([d if math.isfinite(d) else math.inf for d in delays])
    return float(np.median(v)) if np.sum(np.isinf(v)) * 2 < len(v) else math.inf


def aggregate(campaign: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, Any]:
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in results:
        for name, m in r["estimators"].items():
            groups.setdefault((r["scenario"], r["variant"], name), []).append(
                {**m, "seed": r["seed"], "fault": r["fault"], "duration": r["duration"]}
            )
    table = []
    for (sc, var, name), ms in sorted(groups.items()):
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
            delays = [m["delay"] for m in ms]
            row["relevant"] = bool(ms[0].get("relevant"))
            row["delay"] = stats.summarize(delays)
            row["delays"] = delays
            row["median_delay"] = median_with_missed(delays)
            row["missed"] = int(sum(1 for d in delays if not math.isfinite(d)))
            if row["relevant"]:
                row["id_error"] = stats.summarize([m.get("id_error", math.nan) for m in ms])
                if ms[0]["fault"].get("end") is not None:
                    row["clear_time"] = stats.summarize(
                        [m["clear_time"] for m in ms if "clear_time" in m]
                    )
                    row["never_cleared"] = int(
                        sum(
                            1
                            for m in ms
                            if "clear_time" in m and not math.isfinite(m["clear_time"])
                        )
                    )
                iso = [m["isolated"] for m in ms if "isolated" in m]
                if iso:
                    row["isolated"] = float(np.mean(iso))
                    row["mode_correct_fraction"] = stats.summarize(
                        [m.get("mode_correct_fraction", math.nan) for m in ms]
                    )
                    row["true_mode"] = ms[0].get("true_mode")
        table.append(row)
    totals = {}
    for name in ESTIMATORS:
        rows = [r for r in table if r["estimator"] == name and r["variant"] == "standard"]
        if rows:
            fa, h = sum(r["false_alarms"] for r in rows), sum(r["fault_free_hours"] for r in rows)
            totals[name] = {
                "false_alarms": fa,
                "fault_free_hours": h,
                "false_alarms_per_hour": stats.false_alarms_per_hour(fa, h),
            }
    return {
        "table": table,
        "false_alarm_totals": totals,
        "sweep": aggregate_sweep(campaign, results),
    }


def aggregate_sweep(campaign: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, Any]:
    """Per estimator: false alarms per hour (all standard-noise fault-free time) and the median
    detection delay on its delay scenario, per (threshold, hold)."""
    sw = campaign.get("sweep") or {}
    out = {}
    for name in ESTIMATORS:
        grid = sw.get("kf" if name == "kf" else "imm")
        dsc = (sw.get("delay_scenario") or {}).get(name)
        ms = [
            (r, r["estimators"][name])
            for r in results
            if r["variant"] == "standard"
            and name in r["estimators"]
            and "sweep" in r["estimators"][name]
        ]
        if not grid or not ms:
            continue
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
        med = [[median_with_missed(delays[i][j]) for j in range(nh)] for i in range(nt)]
        missed = [
            [int(sum(1 for d in delays[i][j] if not math.isfinite(d))) for j in range(nh)]
            for i in range(nt)
        ]
        out[name] = {
            "thresholds": list(grid["thresholds"]),
            "holds": list(grid["holds"]),
            "delay_scenario": dsc,
            "fault_free_hours": hours,
            "false_alarms": fa.astype(int).tolist(),
            "false_alarms_per_hour": (fa / hours if hours > 0 else fa * math.nan).tolist(),
            "median_delay": med,
            "missed": missed,
            "runs": len(delays[0][0]) if nt and nh else 0,
        }
    return out


def check_targets(campaign: dict[str, Any], agg: dict[str, Any]) -> list[dict[str, Any]]:
    """Measured value, pass/fail and the margin of every target of the campaign."""
    out = []
    for tg in campaign.get("targets", []):
        name, metric, op, goal = (
            tg["estimator"],
            tg["metric"],
            tg.get("op", "<="),
            float(tg["value"]),
        )
        res: dict[str, Any] = dict(tg)
        note = ""
        if metric == "false_alarms":
            tot = agg["false_alarm_totals"].get(name)
            measured = float(tot["false_alarms"]) if tot else math.nan
            hours = tot["fault_free_hours"] if tot else 0.0
            res["hours"] = hours
            note = f"{hours:.1f} h fault-free (standard noise)"
            if tg.get("min_hours") and hours < tg["min_hours"]:
                note += f"; only {hours:.1f} of the required {tg['min_hours']:.0f} h observed"
        else:
            key = (name, tg["scenario"], tg.get("variant", "standard"))
            row = next(
                (r for r in agg["table"] if (r["estimator"], r["scenario"], r["variant"]) == key),
                None,
            )
            if row is None:
                measured = math.nan
                note = "not run"
            elif metric == "median_delay":
                measured = row["median_delay"]
                note = f"{row['runs']} runs, {row['missed']} missed"
            elif metric == "missed":
                measured = float(row["missed"])
                note = f"of {row['runs']} runs"
            elif metric == "isolated":
                measured = row.get("isolated", math.nan)
                note = f"detected runs whose mode at the alarm is {row.get('true_mode')}"
            else:
                raise CampaignError(f"targets: unknown metric {metric!r}")
        ok = (
            (measured <= goal if op == "<=" else measured >= goal)
            if not math.isnan(measured)
            else False
        )
        if (
            ok
            and metric == "false_alarms"
            and tg.get("min_hours")
            and res["hours"] < tg["min_hours"]
        ):
            status = "not verified"
        else:
            status = "met" if ok else "missed"
        res.update(
            measured=measured,
            status=status,
            margin=(measured - goal) if math.isfinite(measured) else measured,
            note=note,
        )
        out.append(res)
    return out


# -- commands ----------------------------------------------------------------------------------
def evaluate(
    campaign_path: str | Path,
    out: str | Path = DEFAULT_OUT,
    jobs: int | None = None,
    progress: bool = True,
    figures: bool = True,
) -> dict[str, Any]:
    """Run a campaign and write results.json, report.md and the figures into ``out``."""
    camp = load_campaign(campaign_path)
    t0 = time.monotonic()
    results, traces = run_campaign(camp, jobs, progress)
    agg = aggregate(camp, results)
    targets = check_targets(camp, agg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "campaign": camp["name"],
        "campaign_file": os.path.relpath(camp["path"], REPO)
        if Path(camp["path"]).is_absolute()
        else camp["path"],
        "note": camp.get("note", ""),
        "jobs": jobs or os.cpu_count(),
        "wall_time_s": time.monotonic() - t0,
        "cpu_time_s": float(sum(r["elapsed_s"] for r in results)),
        "seeds": camp["seeds"],
        "warmup": camp["warmup"],
        "scenarios": {
            k: {kk: v.get(kk) for kk in ("description", "duration", "overrides", "estimators")}
            for k, v in camp["scenarios"].items()
        },
        "variants": camp["variants"],
        "estimator_config": _estimator_config(camp),
    }
    doc = {
        "meta": meta,
        "targets": targets,
        "summary": agg["table"],
        "false_alarm_totals": agg["false_alarm_totals"],
        "sweep": agg["sweep"],
        "runs": results,
    }
    (out / "results.json").write_text(
        json.dumps(json_safe(doc), indent=1, default=_json_default) + "\n"
    )
    if figures:
        from hawt_analysis.report import write_campaign_report

        write_campaign_report(doc, traces, out)
    return doc


def _estimator_config(camp: dict[str, Any]) -> dict[str, Any]:
    """The estimators' configuration the campaign ran with (base scenario, before overrides)."""
    from hawt_common.config import validate

    return validate(dict(camp["base_data"]))["estimators"]


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o).__name__)


def cmd_evaluate(args: argparse.Namespace) -> int:
    try:
        doc = evaluate(args.campaign, args.out, args.jobs, progress=not args.quiet)
    except CampaignError as exc:
        print(f"hawt evaluate: {exc}", file=sys.stderr)
        return 2
    for tg in doc["targets"]:
        where = tg.get("scenario", "fault-free")
        goal = f"{tg['metric']:13s} {tg['op']} {tg['value']:g}"
        print(
            f"{tg['status']:>12}: {tg['estimator']:9s} {where:18s} {goal}: measured {_fmt(tg['measured'])} ({tg['note']})"
        )
    print(f"results -> {Path(args.out) / 'results.json'}, report -> {Path(args.out) / 'report.md'}")
    return 0


def _fmt(x: Any) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return "inf" if math.isinf(x) else ("n/a" if math.isnan(x) else f"{x:.3g}")
    return str(x)


def cmd_report(args: argparse.Namespace) -> int:
    from hawt_analysis.report import bag_report

    out = (
        Path(args.out)
        if args.out
        else Path(args.bag).resolve().parent / (Path(args.bag).resolve().name + "_report")
    )
    try:
        summary = bag_report(args.bag, out)
    except FileNotFoundError as exc:
        print(f"hawt report: {exc}", file=sys.stderr)
        return 2
    for line in summary["lines"]:
        print(line)
    print(f"report -> {out / 'report.md'}")
    return 0


def register(sub: Any) -> None:
    """Add ``hawt evaluate`` and ``hawt report`` to the ``hawt`` sub-command parser."""
    p = sub.add_parser(
        "evaluate", help="run an evaluation campaign offline and write results.json + report.md"
    )
    p.add_argument("campaign", metavar="CAMPAIGN.yaml")
    p.add_argument(
        "--out",
        default=str(DEFAULT_OUT),
        metavar="DIR",
        help="output directory (default docs/evaluation/)",
    )
    p.add_argument(
        "--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_evaluate)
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
