"""``hawt replay``, ``hawt play`` and ``hawt bench`` sub-commands."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def cmd_replay(args: argparse.Namespace) -> int:
    """``hawt replay``: run an estimator on a bag and report throughput and input problems."""
    from hawt_analysis.replay import replay

    from hawt_bringup.cli import scenario_from_args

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


def bench_sim(duration: float = 300.0) -> dict[str, Any]:
    """Closed-loop steps/s offline and as a ROS graph (processes, in-process; with recording)."""
    import tempfile

    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    from hawt_bringup.launch import launch

    cfg = load_scenario(None, [f"duration={duration}"])
    t0 = time.perf_counter()
    run = simulate(cfg)
    offline = len(run["time"]) / (time.perf_counter() - t0)
    out: dict[str, Any] = {"offline_steps_per_s": offline, "steps": len(run["time"])}
    for mode, in_process in (("processes", False), ("in_process", True)):
        with tempfile.TemporaryDirectory() as tmp:
            res = launch(cfg, in_process=in_process)
            out[f"ros_{mode}_steps_per_s"] = res.loop_steps_per_s
            out[f"ros_{mode}_launch_overhead_s"] = res.wall_s - res.loop_wall_s
            bag = Path(tmp) / "bag"
            res = launch(cfg, in_process=in_process, record=bag)
            from hawt_bag import BagReader

            with BagReader(bag) as r:
                n = sum((r.counts() or {}).values())
            out[f"ros_{mode}_recording_steps_per_s"] = res.loop_steps_per_s
            out[f"recorder_{mode}_messages_per_s"] = n / res.loop_wall_s
    out["target_ros_steps_per_s"] = 500
    out["note"] = (
        "ROS steps/s over the stepping loop "
        "(start-up and shutdown excluded: see *_launch_overhead_s)"
    )
    return out


def cmd_bench(args: argparse.Namespace) -> int:
    """``hawt bench``: run the chosen benchmarks, write their results and the report."""
    from hawt_analysis.bench_results import write_results

    which = (
        ["sim", "kf", "imm", "bag", "live", "scada", "farm"] if args.what == "all" else [args.what]
    )
    for w in which:
        if w == "bag":
            from hawt_analysis.bench_bag import bench_bag

            write_results("bag", bench_bag(50000))
        if w == "live":
            from hawt_bringup.bench_live import bench_graph, bench_latency

            write_results(
                "live",
                {
                    "latency_realtime": bench_latency(60.0),
                    "latency_realtime_events": bench_latency(60.0, executor="events"),
                    "graph_fast": bench_graph(300.0),
                },
            )
        if w == "scada":  # the OPC UA SCADA bridge (hawt_scada.bench)
            from hawt_scada.bench import bench_all

            write_results("scada", bench_all())  # 10, 30 and the 100 turbines
        if w == "farm":  # the largest real-time farm per layout (hawt_bringup.bench_farm)
            from hawt_bringup.bench_farm import bench_farm

            write_results("farm", bench_farm())
        if w == "sim":
            write_results("sim", bench_sim())
        elif w == "kf":
            from hawt_analysis.bench_kf import main as bench_kf

            bench_kf()
        elif w == "imm":
            from hawt_analysis.bench_imm import main as bench_imm

            bench_imm()
    from hawt_analysis.bench_report import write_report

    print(f"-> {write_report()}")
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    """``hawt recover DIR``: make a killed recorder's bag readable (rosbags, ros2 bag, ours)."""
    from hawt_bag.recover import recover_bag

    repaired = recover_bag(args.bag)
    print(f"{args.bag}: closed {', '.join(repaired) or 'no file (all were complete)'}; "
          "metadata.yaml rewritten")  # fmt: skip
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``replay``, ``play``, ``recover`` and ``bench`` sub-commands to ``hawt``."""
    from hawt_analysis.run import ESTIMATOR_KINDS

    p = sub.add_parser(
        "replay",
        help="run an estimator on a recorded bag (no DDS) and write its outputs to a new bag",
    )
    p.add_argument("bag")
    p.add_argument("--estimator", required=True, choices=ESTIMATOR_KINDS)
    p.add_argument("--out", default=None, metavar="DIR")
    p.add_argument("--namespace", default=None)
    p.add_argument(
        "--scenario",
        dest="scenario",
        default=None,
        help="scenario whose tuning to use (default ros2_ws/config/default.yaml)",
    )
    p.add_argument("--seed", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.set_defaults(func=cmd_replay)
    from hawt_bringup.player import add_play_arguments, run_play

    p = sub.add_parser("play", help="publish a recorded bag's topics (and /clock)")
    add_play_arguments(p)
    p.set_defaults(func=run_play)
    p = sub.add_parser(
        "recover", help="close the MCAP files of a killed recorder's bag, rewrite metadata.yaml"
    )
    p.add_argument("bag", help="bag directory")
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser("bench", help="run benchmarks, write bench/results/*.json")
    p.add_argument("what", choices=["sim", "kf", "imm", "bag", "live", "scada", "farm", "all"])
    p.set_defaults(func=cmd_bench)
