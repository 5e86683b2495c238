"""``hawt recover DIR``: make a killed recorder's bag readable (rosbags, ros2 bag, ours)."""

from __future__ import annotations

import argparse


def cmd_recover(args: argparse.Namespace) -> int:
    """``hawt recover DIR``: close the bag's MCAP files and rewrite its metadata.yaml."""
    from hawt_bag.recover import recover_bag

    repaired = recover_bag(args.bag)
    print(f"{args.bag}: closed {', '.join(repaired) or 'no file (all were complete)'}; "
          "metadata.yaml rewritten")  # fmt: skip
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt recover``."""
    p = sub.add_parser(
        "recover", help="close the MCAP files of a killed recorder's bag, rewrite metadata.yaml"
    )
    p.add_argument("bag", help="bag directory")
    p.set_defaults(func=cmd_recover)
