"""The ``hawt`` command: one entry point for the project's tools.

Errors a user can cause (bad scenario, bad bag, bad arguments) print one line naming the
problem and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hawt_common.config import ConfigError, load_scenario

if TYPE_CHECKING:
    import numpy as np

REPO = Path(__file__).resolve().parents[3]
DEFAULT_SCENARIO = REPO / "ros2_ws" / "config" / "default.yaml"


class UsageError(Exception):
    """A command-line problem to report in one line."""


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario YAML (default: ros2_ws/config/default.yaml)",
    )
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
    return load_scenario(path, [*args.overrides, *(extra or [])], args.seed)


# -- hawt model ------------------------------------------------------------------------------
def model_report(delay: float, cfg: dict[str, Any]) -> dict[str, Any]:
    """G0 (continuous and discrete) for pitch delay ``delay`` [s]: matrices, modes, signals."""
    from hawt_common.config import turbine_parameters
    from hawt_plant_sim.model import build_pieces, modes, series_with_delay

    pieces = build_pieces(turbine_parameters(cfg), cfg["sample_time"], delay)
    cont = series_with_delay(pieces.plant_c, pieces.delay_c)
    disc = pieces.series_d

    def rows(M: np.ndarray) -> list[list[float]]:
        return [[float(v) for v in r] for r in M]

    ms = modes(cont.A)
    return {
        "A": rows(cont.A),
        "B": rows(cont.B),
        "C": rows(cont.C),
        "D": rows(cont.D),
        "Ad": rows(disc.A),
        "Bd": rows(disc.B),
        "Cd": rows(disc.C),
        "Dd": rows(disc.D),
        "eigenvalues": [[m.eigenvalue.real, m.eigenvalue.imag] for m in ms],
        "natural_frequencies": [m.natural_frequency for m in ms],
        "damping": [m.damping for m in ms],
        "inputs": list(cont.inputs),
        "outputs": list(cont.outputs),
        "states": list(cont.states),
        "Ts": cfg["sample_time"],
        "delay": delay,
        "state_scaling": [float(v) for v in pieces.plant_c.T.diagonal()] + [1.0, 1.0],
    }


def cmd_model(args: argparse.Namespace) -> int:
    """``hawt model``: print the linear model (or its JSON report)."""
    cfg = scenario_from_args(args)
    delay = args.delay if args.delay is not None else cfg["actuator"]["delay"]
    rep = model_report(delay, cfg)
    if args.json:
        print(json.dumps(rep, indent=1))
        return 0
    import numpy as np

    np.set_printoptions(precision=4, linewidth=160, suppress=False)
    print(f"Linear HAWT model G0 = G0* . d0 (delay {delay} s), states {rep['states']}")
    print(f"inputs {rep['inputs']}, outputs {rep['outputs']}, Ts = {rep['Ts']} s")
    for key in ("A", "B", "C", "D", "Ad", "Bd", "Cd", "Dd"):
        print(f"{key} =\n{np.array(rep[key])}")
    print("continuous modes:   eigenvalue            wn [rad/s]   f [Hz]    damping")
    for (re, im), wn, z in zip(rep["eigenvalues"], rep["natural_frequencies"], rep["damping"]):
        print(f"  {re:+11.5f} {im:+11.5f}j   {wn:10.4f}  {wn / 6.283185307:8.4f}  {z:+8.5f}")
    return 0


# -- hawt simulate ---------------------------------------------------------------------------
def cmd_simulate(args: argparse.Namespace) -> int:
    """``hawt simulate``: run the closed loop offline and save the signals to an .npz file."""
    from hawt_analysis.preflight import preflight
    from hawt_controller.closed_loop import simulate

    cfg = scenario_from_args(args, [f"duration={args.duration}"] if args.duration else None)
    preflight(cfg)
    run = simulate(cfg)
    run.save(args.out)
    om = run["rotor_speed"]
    print(
        f"simulated {len(om)} steps -> {args.out}; "
        f"rotor speed {om.min():.4f} .. {om.max():.4f} rad/s"
    )
    return 0


# -- hawt launch / demo ----------------------------------------------------------------------
def _launch_cfg(args: argparse.Namespace) -> dict[str, Any]:
    extra = []
    if args.duration is not None:
        extra.append(f"duration={args.duration}")
    if args.realtime:
        extra.append("pacing=realtime")
    if args.namespace:
        extra.append(f"namespace={args.namespace}")
    if args.domain is not None:
        extra.append(f"ros.domain_id={args.domain}")
    if args.turbines is not None:  # a farm (hawt_bringup.farm)
        extra.append(f"farm.turbines={args.turbines}")
    if args.bag_per_turbine:
        extra.append("farm.bag_per_turbine=true")
    if args.layout is not None:
        extra.append(f"farm.layout={args.layout}")
    if getattr(args, "scada", False):
        extra.append("scada.enabled=true")
    return scenario_from_args(args, extra)


def cmd_launch(args: argparse.Namespace) -> int:
    """``hawt launch``: run the node graph, print its summary (exit 130 when interrupted)."""
    from hawt_bringup.launch import launch
    from hawt_bringup.summary import print_summary

    cfg = _launch_cfg(args)
    res = launch(cfg, record=args.record, in_process=args.in_process, quiet=not args.verbose)
    print_summary(cfg, res)
    return 130 if res.interrupted else 0


def cmd_demo(args: argparse.Namespace) -> int:
    """``hawt demo``: launch and record to bags/<timestamp>/."""
    args.record = str(REPO / "bags" / _dt.datetime.now().strftime("%Y%m%d-%H%M%S"))
    return cmd_launch(args)


def _launch_args(p: argparse.ArgumentParser) -> None:
    _scenario_args(p)
    p.add_argument(
        "--record",
        metavar="DIR",
        default=None,
        help="record every topic to a new MCAP bag directory",
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="simulated seconds")
    p.add_argument(
        "--realtime", action="store_true", help="pace at the sample rate (10 Hz wall clock)"
    )
    p.add_argument(
        "--namespace", default=None, metavar="NS", help="turbine namespace (default /wt01)"
    )
    p.add_argument(
        "--domain",
        type=int,
        default=None,
        metavar="N",
        help="ROS_DOMAIN_ID of the nodes (default: the scenario's ros.domain_id, else the "
        "environment's); discovery is localhost-only unless ROS_AUTOMATIC_DISCOVERY_RANGE is set",
    )
    p.add_argument(
        "--in-process", action="store_true", help="all nodes in one process on one executor"
    )
    p.add_argument("--verbose", action="store_true", help="show the nodes' log output")
    p.add_argument(
        "--turbines",
        type=int,
        default=None,
        metavar="N",
        help="a farm of N turbines /wt01 ... /wtNN on one clock (scenario field farm.turbines)",
    )
    p.add_argument(
        "--bag-per-turbine",
        action="store_true",
        help="a farm records one bag per turbine, DIR/wtNN (farm.bag_per_turbine)",
    )
    p.add_argument(
        "--layout",
        choices=("per_node", "shared_fdi", "shared"),
        default=None,
        help="a farm's processes: per_node (default), shared_fdi (one process per estimator for "
        "every turbine), shared (one per node kind) (farm.layout)",
    )
    p.add_argument(
        "--scada",
        action="store_true",
        help="start the OPC UA SCADA bridge with the graph (settings: the scenario's scada block)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``hawt`` argument parser with its own and the plugins' sub-commands."""
    parser = argparse.ArgumentParser(
        prog="hawt", description="HAWT fault monitoring: simulation, recording, replay, estimation."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("launch", help="run the ROS 2 node graph of a scenario")
    _launch_args(p)
    p.set_defaults(func=cmd_launch)
    p = sub.add_parser(
        "demo", help="launch the default scenario and record it to bags/<timestamp>/"
    )
    _launch_args(p)
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("model", help="print the linear model (continuous and discrete)")
    _scenario_args(p)
    p.add_argument("--delay", type=float, default=None, help="pitch actuator delay [s]")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_model)
    p = sub.add_parser("simulate", help="run the closed loop offline (no ROS)")
    _scenario_args(p)
    p.add_argument("--out", required=True, metavar="FILE.npz")
    p.add_argument("--duration", type=float, default=None)
    p.set_defaults(func=cmd_simulate)
    for register in _plugins():
        register(sub)
    __import__("hawt_analysis.identify", fromlist=["register"]).register(sub)
    __import__("hawt_analysis.closed_loop_analysis", fromlist=["register"]).register(sub)
    return parser


def _plugins() -> list[Callable[[argparse._SubParsersAction], None]]:
    """Sub-commands contributed by other modules (replay, play, bench, experiment, ...)."""
    import importlib

    out = []
    for name in (
        "hawt_bringup.cli_tools",
        "hawt_analysis.experiments",
        "hawt_analysis.evaluate",
        "hawt_scada.cli",  # hawt scada (the OPC UA SCADA bridge)
    ):
        try:
            out.append(importlib.import_module(name).register)
        except ImportError as exc:
            if exc.name != name:
                raise
    return out


def main(argv: list[str] | None = None) -> int:
    """Console script ``hawt``: run a sub-command; user errors exit 2 with one line."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, UsageError) as exc:
        print(f"hawt {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # errors of the domain carry their own message
        from hawt_bringup.errors import user_errors

        if isinstance(exc, user_errors()):
            print(f"hawt {args.command}: {exc}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    raise SystemExit(main())
