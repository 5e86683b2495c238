"""``hawt simulate``: the closed loop offline (no ROS), its signals saved to an .npz file."""

from __future__ import annotations

import argparse

from hawt_bringup.cli import scenario_args, scenario_from_args


def cmd_simulate(args: argparse.Namespace) -> int:
    """``hawt simulate``: run the closed loop offline and save the signals to an .npz file."""
    from hawt_controller.closed_loop import simulate

    from hawt_bringup.preflight import preflight

    extra = [f"duration={args.duration}"] if args.duration is not None else None
    cfg = scenario_from_args(args, extra)
    preflight(cfg)
    run = simulate(cfg)
    run.save(args.out)
    om = run["rotor_speed"]
    print(
        f"simulated {len(om)} steps -> {args.out}; "
        f"rotor speed {om.min():.4f} .. {om.max():.4f} rad/s"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt simulate``."""
    p = sub.add_parser("simulate", help="run the closed loop offline (no ROS)")
    scenario_args(p)
    p.add_argument("--out", required=True, metavar="FILE.npz")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="simulated seconds")
    p.set_defaults(func=cmd_simulate)
