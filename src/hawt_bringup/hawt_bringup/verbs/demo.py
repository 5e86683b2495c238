"""``hawt demo``: ``hawt launch`` that always records (by default to bags/<timestamp>/)."""

from __future__ import annotations

import argparse
import datetime as _dt

from hawt_bringup.cli import REPO
from hawt_bringup.verbs.launch import add_launch_arguments, cmd_launch


def cmd_demo(args: argparse.Namespace) -> int:
    """``hawt demo``: launch and record to ``--record DIR`` (default bags/<timestamp>/)."""
    if args.record is None:
        args.record = str(REPO / "bags" / _dt.datetime.now().strftime("%Y%m%d-%H%M%S"))
    return cmd_launch(args)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt demo``."""
    p = sub.add_parser(
        "demo", help="launch a scenario and record it (to --record DIR, default bags/<timestamp>/)"
    )
    add_launch_arguments(p)
    p.set_defaults(func=cmd_demo)
