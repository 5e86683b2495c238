"""The ``hawt`` command: one entry point for the project's tools.

Every verb is one module whose ``register(sub)`` adds its sub-command; :data:`VERBS` is the one
table of them. A scenario is given the same way to every verb, ``--scenario FILE``. Errors a
user can cause (a bad scenario, bag or argument: every :class:`hawt_common.errors.HawtError`)
print one line ``hawt <verb>: <message>`` and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path
from typing import Any

from hawt_common.config import load_scenario
from hawt_common.errors import HawtError

REPO = Path(__file__).resolve().parents[3]
DEFAULT_SCENARIO = REPO / "ros2_ws" / "config" / "default.yaml"

# verb -> the module that defines it (its ``register(sub)``), in the order of ``hawt --help``
VERBS: dict[str, str] = {
    "launch": "hawt_bringup.verbs.launch",
    "demo": "hawt_bringup.verbs.demo",
    "model": "hawt_bringup.verbs.model",
    "simulate": "hawt_bringup.verbs.simulate",
    "replay": "hawt_analysis.replay_cli",
    "play": "hawt_bringup.verbs.play",
    "recover": "hawt_bringup.verbs.recover",
    "report": "hawt_analysis.report_bag",
    "identify": "hawt_analysis.identify",
    "fit-actuator": "hawt_analysis.actuator_fit_cli",
    "analyze": "hawt_analysis.closed_loop_analysis",
    "evaluate": "hawt_analysis.evaluate",
    "scada": "hawt_scada.cli",
    "view": "hawt_bringup.verbs.view",
    "experiment": "hawt_thesis.experiments",  # a development package: no product depends on it
    "bench": "hawt_bringup.verbs.bench",  # runs the repository's bench/ (not installed)
}


class UsageError(HawtError):
    """A command-line problem to report in one line."""


def scenario_args(p: argparse.ArgumentParser, *, seed: bool = True) -> None:
    """``--scenario FILE``, ``--set KEY=VALUE`` and (``seed``) ``--seed N`` of a verb."""
    p.add_argument(
        "--scenario",
        metavar="FILE",
        default=None,
        help="scenario YAML (default: ros2_ws/config/default.yaml)",
    )
    if seed:
        p.add_argument("--seed", type=int, default=None, help="wind and noise seed")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field",
    )


def scenario_from_args(args: argparse.Namespace, extra: list[str] | None = None) -> dict[str, Any]:
    """The validated scenario of the command line (file, --set, --seed) plus ``extra`` overrides."""
    path = args.scenario or (DEFAULT_SCENARIO if DEFAULT_SCENARIO.exists() else None)
    return load_scenario(path, [*args.overrides, *(extra or [])], getattr(args, "seed", None))


def _not_installed(sub: argparse._SubParsersAction, verb: str, package: str) -> None:
    """A verb whose package is not installed: it is listed, and says so when run."""

    def cmd(_args: argparse.Namespace) -> int:
        raise UsageError(
            f"expected the package {package} to be installed (`make install` in the repository "
            "installs it), found it missing"
        )

    # no option prefix: every argument, "--help" too, is one of the ignored positional args
    p = sub.add_parser(
        verb, help=f"(needs {package}, not installed)", prefix_chars="\0", add_help=False
    )
    p.add_argument("args", nargs="*", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd)


def build_parser(verbs: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``hawt`` argument parser: one sub-command per entry of :data:`VERBS` (or of
    ``verbs`` only: a command line that names its verb imports that verb's module alone)."""
    parser = argparse.ArgumentParser(
        prog="hawt", description="HAWT fault monitoring: simulation, recording, replay, estimation."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for verb, module in VERBS.items():
        if verbs is not None and verb not in verbs:
            continue
        try:
            register = importlib.import_module(module).register
        except ModuleNotFoundError as exc:
            package = module.partition(".")[0]
            if exc.name != package:
                raise
            _not_installed(sub, verb, package)
            continue
        register(sub)
        if verb not in sub.choices:
            raise RuntimeError(f"{module}.register: expected it to add {verb!r}, found none")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Console script ``hawt``: run a sub-command; user errors exit 2 with one line."""
    argv = sys.argv[1:] if argv is None else argv
    # the verb first (the usual case): build its sub-command only (``hawt --help``: all of them)
    args = build_parser(argv[:1] if argv and argv[0] in VERBS else None).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HawtError as exc:
        text = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
        print(f"hawt {args.command}: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
