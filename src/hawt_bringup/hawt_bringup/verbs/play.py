"""``hawt play BAG``: publish a recorded bag's topics (and /clock) (:mod:`hawt_bringup.player`)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt play``."""
    from hawt_bringup.player import add_play_arguments, run_play

    p = sub.add_parser("play", help="publish a recorded bag's topics (and /clock)")
    add_play_arguments(p)
    p.set_defaults(func=run_play)
