"""``hawt scada``: the sub-command of the ``hawt`` command (registered as a plugin)."""

from __future__ import annotations

import argparse


def cmd_scada(args: argparse.Namespace) -> int:
    """``hawt scada``: run the OPC UA bridge until Ctrl-C (or print a password hash)."""
    from hawt_scada.node import run

    return run(args)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt scada`` to the ``hawt`` parser."""
    from hawt_scada.node import add_arguments

    p = sub.add_parser("scada", help="serve the FDI state and alarms over OPC UA (SCADA bridge)")
    add_arguments(p)
    p.set_defaults(func=cmd_scada)
