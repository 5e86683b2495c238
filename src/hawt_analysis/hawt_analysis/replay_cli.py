"""``hawt replay BAG``: an estimator run on a recorded bag (no DDS), its outputs to a new bag
(:func:`hawt_analysis.replay.replay`)."""

from __future__ import annotations

import argparse

from hawt_bringup.cli import scenario_args, scenario_from_args
from hawt_fdi_common.registry import kind_names


def cmd_replay(args: argparse.Namespace) -> int:
    """``hawt replay``: run an estimator on a bag and report throughput and input problems."""
    from hawt_analysis.replay import replay

    cfg = scenario_from_args(args)
    st = replay(args.bag, args.estimator, cfg, args.out, args.namespace)
    print(
        f"replayed {st.samples} samples ({st.input_messages} messages) through {args.estimator}"
        f" in {st.wall_s:.2f} s"
        f" ({st.samples_per_s:.0f} samples/s) -> {st.out}"
    )
    bad = {
        k: v for k, v in st.counters.items() if v and k not in ("samples", "updates", "released")
    }
    if bad:
        print(f"input problems: {bad}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt replay`` (no ``--seed``: a replay adds no noise)."""
    p = sub.add_parser(
        "replay",
        help="run an estimator on a recorded bag (no DDS) and write its outputs to a new bag",
    )
    p.add_argument("bag")
    p.add_argument("--estimator", required=True, choices=kind_names())
    p.add_argument("--out", default=None, metavar="DIR", help="output bag (default: next to BAG)")
    p.add_argument("--namespace", default=None, help="turbine namespace (default: the first)")
    scenario_args(p, seed=False)
    p.set_defaults(func=cmd_replay)
