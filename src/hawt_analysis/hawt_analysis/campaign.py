"""An evaluation campaign: its file, its jobs and running them on a process pool.

A campaign (``ros2_ws/config/campaign.yaml``) lists scenarios (overrides of a base scenario),
variants (standard noise, no noise, ...), seeds and the estimators to run on each. One job is one
(scenario, variant, seed), run by :func:`hawt_analysis.campaign_job.run_job`. Jobs run on a
process pool, or on a Dask cluster (``scheduler``: :mod:`hawt_analysis.cluster`); a progress bar
with the estimated time left goes to stderr.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import IO, Any

import yaml
from hawt_common.errors import HawtError
from hawt_fdi_common.registry import kind_names

from hawt_analysis.axes import AxesError, add_cells, plain_variants
from hawt_analysis.campaign_job import run_job

# relative cost per step of the simulation and of an estimator (the ETA; measured: KF 1, IMM 2)
COST_SIM, COST_ESTIMATOR = 0.7, 1.5


class CampaignError(HawtError, ValueError):
    """A campaign file does not describe a valid campaign."""


# -- the campaign file -------------------------------------------------------------------------
def load_campaign(path: str | Path) -> dict[str, Any]:
    """The campaign of ``path`` with its defaults filled in and its base scenario snapshotted."""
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
    # a campaign of axes alone has no plain variant
    data.setdefault("variants", {"standard": {"overrides": []}} if "axes" not in data else {})
    data.setdefault("defaults", {})
    data.setdefault("sweep", {})
    data.setdefault("targets", [])
    try:
        add_cells(data)
    except AxesError as exc:
        raise CampaignError(f"campaign {str(p)!r}: {exc}") from None
    _check_scenarios(data)
    return data


def _check_scenarios(data: dict[str, Any]) -> None:
    for name, sc in data["scenarios"].items():
        if not isinstance(sc, dict):
            raise CampaignError(f"scenarios.{name}: expected a mapping")
        bad = [e for e in sc.get("estimators", []) if e not in kind_names()]
        if bad or not sc.get("estimators"):
            raise CampaignError(
                f"scenarios.{name}.estimators: expected a non-empty list of "
                f"{list(kind_names())}, found {sc.get('estimators')!r}"
            )
        for v in sc.get("variants", []):
            if v not in plain_variants(data):
                raise CampaignError(
                    f"scenarios.{name}.variants: unknown variant {v!r}; "
                    f"expected one of {sorted(plain_variants(data))}"
                )
        if sc.get("axes") and not data["cells"]:
            raise CampaignError(f"scenarios.{name}.axes: the campaign has no axes")


def _read_base(path: str | None) -> dict[str, Any]:
    from hawt_common.config import load_scenario

    if path is None:
        return {}
    load_scenario(path)  # validate now: a bad base is refused before any job starts
    return yaml.safe_load(Path(path).read_text()) or {}


def _seeds(spec: Any) -> list[int]:
    if isinstance(spec, int):
        return list(range(1, spec + 1))
    return [int(s) for s in spec]


def scenario_variants(campaign: dict[str, Any], sc: dict[str, Any]) -> list[str]:
    """The variants a scenario runs on: its ``variants`` (default: every plain variant), then
    every axis cell if it says ``axes: true``."""
    names = list(sc.get("variants", plain_variants(campaign)))
    return names + (list(campaign.get("cells", [])) if sc.get("axes") else [])


def plan(campaign: dict[str, Any]) -> list[dict[str, Any]]:
    """One job per (scenario, variant, seed)."""
    jobs = []
    op = campaign.get("operating_points")
    for name, sc in campaign["scenarios"].items():
        for vname in scenario_variants(campaign, sc):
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
                        "cost": dur * (COST_SIM + COST_ESTIMATOR * len(sc["estimators"])),
                    }
                )
                if op is not None:  # the per-operating-point metrics (hawt_analysis.op_points)
                    jobs[-1]["op_bin_width"] = float(op.get("bin_width", 1.0))
    return jobs


# -- progress ----------------------------------------------------------------------------------
def _fmt_s(s: float) -> str:
    s = max(0, int(round(s)))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Progress:
    """A one-line progress bar on stderr weighted by the jobs' estimated cost, with ETA."""

    def __init__(
        self, total_cost: float, n_jobs: int, stream: IO[str] | None = None, width: int = 30
    ) -> None:
        self.total, self.n, self.width = total_cost, n_jobs, width
        self.done_cost, self.done = 0.0, 0
        self.t0 = time.monotonic()
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_print = -1.0

    def update(self, cost: float, label: str = "") -> None:
        """One more job done, of estimated ``cost``."""
        self.done_cost += cost
        self.done += 1
        el = time.monotonic() - self.t0
        frac = self.done_cost / self.total if self.total > 0 else 1.0
        eta = el * (1.0 - frac) / frac if frac > 0 else float("nan")
        fill = int(round(frac * self.width))
        line = (
            f"[{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.n} jobs "
            f"{100 * frac:5.1f}% elapsed {_fmt_s(el)} ETA {_fmt_s(eta)} {label}"
        )
        if self.tty:
            self.stream.write("\r" + line[:150].ljust(150))
            if self.done == self.n:
                self.stream.write("\n")
        elif self.done == self.n or el - self._last_print >= 10.0:
            self._last_print = el
            self.stream.write(line + "\n")
        self.stream.flush()


# -- running -----------------------------------------------------------------------------------
def run_campaign(
    campaign: dict[str, Any],
    jobs: int | None = None,
    progress: bool = True,
    scheduler: str | None = None,
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Run every job (in a pool of ``jobs`` processes; 1: in this process; ``scheduler``: on the
    Dask cluster of that address, ``jobs`` unused). -> (results, traces)."""
    todo = sorted(plan(campaign), key=lambda j: -j["cost"])  # longest first: better load balance
    check_jobs(todo)
    n = jobs or os.cpu_count() or 1
    bar = Progress(sum(j["cost"] for j in todo), len(todo)) if progress else None
    results: list[dict[str, Any] | None] = [None] * len(todo)  # by job index
    traces = {}

    def take(idx: int, res: dict[str, Any]) -> None:
        job = todo[idx]
        results[idx] = res["result"]
        if res["traces"]:
            traces[(job["scenario"], job["variant"])] = res["traces"]
        if bar:
            bar.update(job["cost"], f"{job['scenario']}/{job['variant']}/seed {job['seed']}")

    if scheduler is not None:
        from hawt_analysis.cluster import run_on_cluster  # imports dask: only with a scheduler

        for idx, res in run_on_cluster(scheduler, todo):
            take(idx, res)
    elif n <= 1 or len(todo) <= 1:
        for idx, job in enumerate(todo):
            take(idx, run_job(job))
    else:
        import multiprocessing as mp

        with mp.get_context("fork" if sys.platform.startswith("linux") else None).Pool(
            min(n, len(todo))
        ) as pool:
            for idx, res in pool.imap_unordered(_indexed, list(enumerate(todo))):
                take(idx, res)
    done = [r for r in results if r is not None]
    if len(done) != len(todo):  # cannot happen: every job is taken, or an error was raised
        raise RuntimeError(f"campaign: {len(todo) - len(done)} of {len(todo)} jobs have no result")
    done.sort(key=lambda r: (r["scenario"], r["variant"], r["seed"]))
    return done, traces


def check_jobs(jobs: list[dict[str, Any]]) -> None:
    """Preflight one scenario of every (scenario, variant) before any job runs."""
    from hawt_bringup.preflight import PreflightError, preflight

    from hawt_analysis.campaign_job import scenario_of

    seen = set()
    for job in jobs:
        key = (job["scenario"], job["variant"])
        if key not in seen:
            seen.add(key)
            try:
                preflight(scenario_of(job))
            except PreflightError as exc:
                raise PreflightError(f"scenario {key[0]!r}, variant {key[1]!r}: {exc}") from None


def _indexed(item: tuple[int, dict[str, Any]]) -> tuple[int, dict[str, Any]]:
    i, job = item
    return i, run_job(job)
