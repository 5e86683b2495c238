"""``hawt launch``: run the ROS 2 node graph of a scenario (one turbine or a farm)."""

from __future__ import annotations

import argparse
from typing import Any

from hawt_bringup.cli import UsageError, scenario_args, scenario_from_args
from hawt_bringup.farm_config import FARM_LAYOUTS


def launch_cfg(args: argparse.Namespace) -> dict[str, Any]:
    """The scenario of ``hawt launch``'s (or ``hawt demo``'s) command line."""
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
    if args.scada:
        extra.append("scada.enabled=true")
    cfg = scenario_from_args(args, extra)
    n = cfg["farm"]["turbines"]
    if args.namespace and n > 1:
        raise UsageError(
            f"--namespace: expected one turbine (a farm's are /wt01 ... /wtNN), found {n} turbines"
        )
    if args.foxglove_port is not None and not args.foxglove:
        raise UsageError("--foxglove-port: expected --foxglove with it")
    if args.foxglove_port is not None and not 0 <= args.foxglove_port <= 65535:
        raise UsageError(
            f"--foxglove-port: expected a port in [0, 65535], found {args.foxglove_port}"
        )
    if args.foxglove and n > 1:  # (a farm starts no view yet: hawt view beside it serves it)
        raise UsageError(
            f"--foxglove: expected one turbine, found {n} turbines (run hawt view beside the farm)"
        )
    farm_flag = "--layout" if args.layout is not None else "--bag-per-turbine"
    if (args.layout is not None or args.bag_per_turbine) and n == 1:
        raise UsageError(f"{farm_flag}: expected a farm (--turbines N > 1), found one turbine")
    return cfg


def cmd_launch(args: argparse.Namespace) -> int:
    """``hawt launch``: run the node graph, print its summary (exit 130 when interrupted)."""
    from hawt_bringup.launch import launch
    from hawt_bringup.summary import print_summary

    cfg = launch_cfg(args)
    port = None
    if args.foxglove:
        from hawt_bringup.verbs.view import DEFAULT_PORT

        port = DEFAULT_PORT if args.foxglove_port is None else args.foxglove_port
    res = launch(
        cfg, record=args.record, in_process=args.in_process, quiet=not args.verbose, foxglove=port
    )
    print_summary(cfg, res)
    return 130 if res.interrupted else 0


def add_launch_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``hawt launch`` (and ``hawt demo``)."""
    scenario_args(p)
    p.add_argument(
        "--record", metavar="DIR", default=None, help="record every topic to a new MCAP bag DIR"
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
        choices=FARM_LAYOUTS,
        default=None,
        help="a farm's processes: per_node (default), shared_fdi (one process per estimator for "
        "every turbine), shared (one per node kind) (farm.layout)",
    )
    p.add_argument(
        "--scada",
        action="store_true",
        help="start the OPC UA SCADA bridge with the graph (settings: the scenario's scada block)",
    )
    _add_view_arguments(p)


def _add_view_arguments(p: argparse.ArgumentParser) -> None:
    """``--foxglove`` and ``--foxglove-port``: the live view beside the graph."""
    p.add_argument(
        "--foxglove",
        action="store_true",
        help="start the live view with the graph: every topic to Foxglove over WebSocket on "
        "127.0.0.1 (hawt view; docs/foxglove.md)",
    )
    p.add_argument(
        "--foxglove-port",
        type=int,
        default=None,
        metavar="N",
        help="port of --foxglove's WebSocket server (default 8765, as hawt view's)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt launch``."""
    p = sub.add_parser("launch", help="run the ROS 2 node graph of a scenario")
    add_launch_arguments(p)
    p.set_defaults(func=cmd_launch)
