"""``hawt evaluate CAMPAIGN.yaml``: offline evaluation of the estimators over a campaign.

:func:`evaluate` runs a campaign (:mod:`hawt_analysis.campaign`, one job per (scenario, variant,
seed): :mod:`hawt_analysis.campaign_job`), pools the results (:mod:`hawt_analysis.aggregate`),
checks the targets (:mod:`hawt_analysis.targets`) and writes ``results.json``, ``report.md`` and
the figures (:mod:`hawt_analysis.report_campaign`) to ``--out`` (default ``docs/evaluation/``).
The jobs run on a local process pool (``--jobs``) or on a Dask cluster (``--scheduler``:
:mod:`hawt_analysis.cluster`, imported only then; docs/cluster.md).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path
from typing import Any

from hawt_analysis.aggregate import aggregate, aggregate_sweep, median_with_missed
from hawt_analysis.campaign import CampaignError, Progress, load_campaign, plan, run_campaign
from hawt_analysis.campaign_job import run_job, scenario_of
from hawt_analysis.jsonable import json_default, json_safe
from hawt_analysis.targets import check_targets

__all__ = [
    "DEFAULT_OUT",
    "CampaignError",
    "Progress",
    "aggregate",
    "aggregate_sweep",
    "check_targets",
    "evaluate",
    "json_safe",
    "load_campaign",
    "median_with_missed",
    "plan",
    "register",
    "run_campaign",
    "run_job",
    "scenario_of",
]

REPO = Path(__file__).resolve().parents[3]
DEFAULT_OUT = REPO / "docs" / "evaluation"


def _meta(
    camp: dict[str, Any],
    jobs: int | None,
    wall_s: float,
    results: list[Any],
    scheduler: str | None = None,
) -> dict:
    return {
        "campaign": camp["name"],
        "campaign_file": os.path.relpath(camp["path"], REPO)
        if Path(camp["path"]).is_absolute()
        else camp["path"],
        "note": camp.get("note", ""),
        "jobs": jobs or os.cpu_count(),
        "wall_time_s": wall_s,
        "cpu_time_s": float(sum(r["elapsed_s"] for r in results)),
        "seeds": camp["seeds"],
        "warmup": camp["warmup"],
        "scenarios": {
            k: {kk: v.get(kk) for kk in ("description", "duration", "overrides", "estimators")}
            for k, v in camp["scenarios"].items()
        },
        "variants": camp["variants"],
        "estimator_config": _estimator_config(camp),
        **_axes_meta(camp),
        **({"scheduler": scheduler} if scheduler is not None else {}),
    }


def evaluate(
    campaign_path: str | Path,
    out: str | Path = DEFAULT_OUT,
    jobs: int | None = None,
    progress: bool = True,
    figures: bool = True,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Run a campaign and write results.json, report.md and the figures into ``out``; with
    ``scheduler`` (``tcp://HOST:PORT``) the jobs run on that Dask cluster, not on ``jobs``
    local processes."""
    camp = load_campaign(campaign_path)
    t0 = time.monotonic()
    results, traces = run_campaign(camp, jobs, progress, scheduler=scheduler)
    agg = aggregate(camp, results)
    targets = check_targets(camp, agg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "meta": _meta(camp, jobs, time.monotonic() - t0, results, scheduler),
        "targets": targets,
        "summary": agg["table"],
        "false_alarm_totals": agg["false_alarm_totals"],
        "sweep": agg["sweep"],
        "runs": results,
    }
    if "operating_points" in agg:
        doc["operating_points"] = agg["operating_points"]
    (out / "results.json").write_text(
        json.dumps(json_safe(doc), indent=1, default=json_default) + "\n"
    )
    if figures:
        from hawt_analysis.report_campaign import write_campaign_report

        write_campaign_report(doc, traces, out)
    return doc


def _axes_meta(camp: dict[str, Any]) -> dict[str, Any]:
    """The axes, exclusions and operating-point settings of a campaign that has them."""
    if camp.get("axes") is None:
        return {}
    return {
        "axes": camp["axes"],
        "exclude": camp.get("exclude") or [],
        "operating_points": camp.get("operating_points") or {},
    }


def _estimator_config(camp: dict[str, Any]) -> dict[str, Any]:
    """The estimators' configuration the campaign ran with (base scenario, before overrides)."""
    from hawt_common.config import validate

    return validate(dict(camp["base_data"]))["estimators"]


# -- commands ----------------------------------------------------------------------------------
def _fmt(x: Any) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return "inf" if math.isinf(x) else ("n/a" if math.isnan(x) else f"{x:.3g}")
    return str(x)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``hawt evaluate``: run the campaign, print the targets."""
    doc = evaluate(
        args.campaign, args.out, args.jobs, progress=not args.quiet, scheduler=args.scheduler
    )  # CampaignError, ClusterError: exit 2
    for tg in doc["targets"]:
        where = tg.get("scenario", "fault-free")
        if "cells" in tg:
            where += f" [{tg['variant']}]"
        goal = f"{tg['metric']:13s} {tg['op']} {tg['value']:g}"
        print(
            f"{tg['status']:>12}: {tg['estimator']:9s} {where:18s} {goal}: "
            f"measured {_fmt(tg['measured'])} ({tg['note']})"
        )
    print(f"results -> {Path(args.out) / 'results.json'}, report -> {Path(args.out) / 'report.md'}")
    return 0


def register(sub: Any) -> None:
    """Add ``hawt evaluate`` to the ``hawt`` sub-command parser."""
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
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)"
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the jobs on the Dask cluster of this scheduler (tcp://HOST:8786) instead; "
        "its workers run from this virtualenv (docs/cluster.md)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_evaluate)
