"""``hawt experiment NAME``: the thesis experiments (sections 6.1.2, 6.1.3, 7.4, 7.5) reproduced
offline.

The experiments are in :mod:`hawt_thesis.experiment_catalog`, running them and their metrics
in :mod:`hawt_thesis.experiment_run`, the figures and the results page in
:mod:`hawt_thesis.experiment_report`. :func:`run_experiment` returns a JSON-able dict;
:func:`run_all` runs every experiment and can write the figures (one PNG per experiment, seed of
the first run) and ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hawt_common.errors import HawtError

from hawt_thesis.experiment_catalog import DURATION, EXPERIMENTS, Experiment, scenario
from hawt_thesis.experiment_report import markdown_table, print_text, write_markdown
from hawt_thesis.experiment_run import run_experiment, run_once

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "markdown_table",
    "register",
    "run_all",
    "run_experiment",
    "run_once",
    "scenario",
    "write_markdown",
]


def run_all(
    seeds: int | list[int] = 5,
    *,
    out: str | Path | None = None,
    markdown: str | Path | None = None,
    names: list[str] | None = None,
    duration: float = DURATION,
) -> dict[str, dict[str, Any]]:
    """Every experiment (or ``names``); optional figures in ``out`` and a results page
    ``markdown``."""
    from hawt_thesis.experiment_catalog import FIGURE_EXPERIMENTS
    from hawt_thesis.thesis_figures import run_figure_experiment

    results = {
        n: run_figure_experiment(n, seeds, out)
        if n in FIGURE_EXPERIMENTS
        else run_experiment(n, seeds, out=out, duration=duration)
        for n in (names or [*EXPERIMENTS, *FIGURE_EXPERIMENTS])
    }
    if markdown is not None:
        write_markdown(results, markdown)
    return results


class ExperimentError(HawtError, ValueError):
    """A thesis experiment cannot run with the given arguments."""


def cmd_experiment(args: argparse.Namespace) -> int:
    """``hawt experiment NAME``: run, print the metrics (text or JSON)."""
    from hawt_thesis.experiment_catalog import FIGURE_EXPERIMENTS

    if args.seeds < 1:
        raise ExperimentError(f"--seeds: expected a positive integer, found {args.seeds}")
    if args.duration is not None and args.name in FIGURE_EXPERIMENTS:
        raise ExperimentError(
            f"--duration: expected an experiment of {list(EXPERIMENTS)} (or all), found the "
            f"figure {args.name!r}, whose runs are the thesis's"
        )
    names = None if args.name == "all" else [args.name]
    duration = DURATION if args.duration is None else args.duration
    results = run_all(
        args.seeds, out=args.out, markdown=args.markdown, names=names, duration=duration
    )
    if args.json:
        print(json.dumps(results if args.name == "all" else results[args.name], indent=1))
    else:
        for res in results.values():
            print_text(res)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt experiment NAME [--seeds N] [--out DIR] [--json]``."""
    from hawt_thesis.experiment_catalog import FIGURE_EXPERIMENTS

    p = sub.add_parser(
        "experiment",
        help="reproduce a thesis experiment (KF 6.1, IMM 7.4/7.5) offline and report its metrics",
    )
    p.add_argument(
        "name",
        choices=[*EXPERIMENTS, *FIGURE_EXPERIMENTS, "all"],
        metavar="NAME",
        help=f"one of: {', '.join([*EXPERIMENTS, *FIGURE_EXPERIMENTS])}, all",
    )
    p.add_argument(
        "--seeds", type=int, default=5, metavar="N", help="run seeds 1..N and summarize (default 5)"
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write one PNG per experiment (first seed) to DIR",
    )
    p.add_argument(
        "--markdown", default=None, metavar="FILE", help="write the results tables to FILE"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help=f"simulated seconds of the experiments (default {DURATION:g}; the figures' are fixed)",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=cmd_experiment)
