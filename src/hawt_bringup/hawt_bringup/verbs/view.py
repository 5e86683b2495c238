"""``hawt view``: serve a running graph's or farm's topics to Foxglove over WebSocket
(:mod:`hawt_bringup.foxglove_view`)."""

from __future__ import annotations

import argparse

# (here, not in hawt_bringup.foxglove_view, so that the command line imports neither rclpy nor
# foxglove: hawt launch --foxglove uses them too)
DEFAULT_HOST = "127.0.0.1"  # loopback: only this machine's clients
DEFAULT_PORT = 8765  # Foxglove's usual WebSocket port


def add_view_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``hawt view`` and of ``python -m hawt_bringup.foxglove_view``."""
    p.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"address to serve on (default {DEFAULT_HOST}, this machine only; 0.0.0.0: every "
        "interface, without authentication)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        metavar="N",
        help=f"WebSocket port (default {DEFAULT_PORT}; 0: any free port, printed at start)",
    )
    p.add_argument(
        "--namespaces",
        nargs="+",
        default=None,
        metavar="NS",
        help="turbine namespaces to serve, with /clock and /diagnostics (default: every topic)",
    )
    p.add_argument(
        "--discovery-period",
        type=float,
        default=1.0,
        metavar="S",
        help="look for new topics every S seconds (default 1)",
    )


def cmd_view(args: argparse.Namespace) -> int:
    """``hawt view``: serve until Ctrl-C or SIGTERM."""
    from hawt_bringup.foxglove_view import run

    return run(args)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt view``."""
    p = sub.add_parser(
        "view", help="serve a running graph's (or farm's) topics to Foxglove (live view)"
    )
    add_view_arguments(p)
    p.set_defaults(func=cmd_view)
