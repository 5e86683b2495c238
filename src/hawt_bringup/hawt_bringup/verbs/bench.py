"""``hawt bench NAME|all``: the benchmarks of the repository's ``bench/`` folder.

``bench/`` is not installed (it is lab code, not product): the verb finds it beside the
repository's ``src/`` (:data:`hawt_bringup.cli.REPO`), and says so when it is not there. The
benchmarks and their order are ``bench/bench_suite.py``'s ``BENCHES``; results go to
``bench/results/<name>.json`` and the table to ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from types import ModuleType

from hawt_bringup.cli import REPO, UsageError

BENCH = REPO / "bench"


def bench_suite() -> ModuleType | None:
    """``bench/bench_suite.py`` of the repository, or None (an installed product without it)."""
    if "bench_suite" in sys.modules:
        return sys.modules["bench_suite"]
    path = BENCH / "bench_suite.py"
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location("bench_suite", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_suite"] = module
    spec.loader.exec_module(module)
    return module


def cmd_bench(args: argparse.Namespace) -> int:
    """``hawt bench``: run the chosen benchmarks, write their results and the report."""
    suite = bench_suite()
    if suite is None:
        raise UsageError(
            f"expected the repository's benchmarks in {BENCH}, found no such folder "
            "(they are not installed: run hawt bench in a clone of the repository)"
        )
    if str(BENCH) not in sys.path:  # the benchmarks import each other by module name
        sys.path.append(str(BENCH))
    return int(suite.run(args.what))


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt bench`` (its choices: the repository's benchmarks, when it is there)."""
    suite = bench_suite()
    names = [*suite.BENCHES, "all"] if suite is not None else None
    p = sub.add_parser("bench", help="run benchmarks, write bench/results/*.json")
    p.add_argument(
        "what",
        choices=names,
        metavar="{" + "|".join(names) + "}" if names else "NAME",
        help="a benchmark of bench/bench_suite.py, or all",
    )
    p.set_defaults(func=cmd_bench)
