"""Every benchmark of the project by name: ``hawt bench NAME|all``, ``python bench/bench_suite.py``.

Each benchmark writes ``bench/results/<name>.json`` (:func:`bench_results.write_results`);
after them :func:`bench_report.write_report` rewrites ``docs/benchmarks.md`` from every results
file. This folder is not installed: it is found next to the repository's ``src/``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable


def _main_of(module: str) -> Callable[[], int]:
    """The benchmark that is ``main()`` of ``bench/<module>.py`` (imported when it runs)."""
    return lambda: importlib.import_module(module).main()


def _sim() -> int:
    from bench_results import write_results
    from bench_sim import bench_sim

    write_results("sim", bench_sim())
    return 0


def _bag() -> int:
    from bench_bag import bench_bag
    from bench_results import write_results

    write_results("bag", bench_bag(50000))
    return 0


def _live() -> int:
    from bench_live import bench_graph, bench_latency
    from bench_results import write_results

    write_results(
        "live",
        {
            "latency_realtime": bench_latency(60.0),
            "latency_realtime_events": bench_latency(60.0, executor="events"),
            "graph_fast": bench_graph(300.0),
        },
    )
    return 0


def _scada() -> int:  # the OPC UA SCADA bridge at 10, 30 and the 100 turbines
    from bench_results import write_results
    from bench_scada import bench_all

    write_results("scada", bench_all())
    return 0


def _farm() -> int:  # the largest real-time farm per layout
    from bench_farm import bench_farm
    from bench_results import write_results

    write_results("farm", bench_farm())
    return 0


# name -> the benchmark; ``all`` runs them in this order (status 1: a benchmark missed a target)
BENCHES: dict[str, Callable[[], int]] = {
    "sim": _sim,
    "kf": _main_of("bench_kf"),
    "imm": _main_of("bench_imm"),
    "bag": _bag,
    "live": _live,
    "scada": _scada,
    "farm": _farm,
    "window": _main_of("bench_window"),
    "sls": _main_of("bench_sls"),
    "plant": _main_of("bench_plant"),  # the nonlinear plant against the linear one
    "diagnosis": _main_of("bench_diagnosis"),  # replay of the diagnosis (issue 21: 5,000/s)
}


def run(what: str) -> int:
    """Run benchmark ``what`` (a key of :data:`BENCHES`, or ``all``), then write the report."""
    from bench_report import write_report

    names = list(BENCHES) if what == "all" else [what]
    status = max((BENCHES[name]() or 0 for name in names), default=0)
    print(f"-> {write_report()}")
    return status


if __name__ == "__main__":
    args = sys.argv[1:]
    if len(args) != 1 or args[0] not in (*BENCHES, "all"):
        raise SystemExit(f"usage: python bench/bench_suite.py {{{'|'.join(BENCHES)}|all}}")
    raise SystemExit(run(args[0]))
