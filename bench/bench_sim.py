"""Closed-loop steps/s offline and as a ROS graph (``hawt bench sim``, bench/results/sim.json)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any


def bench_sim(duration: float = 300.0) -> dict[str, Any]:
    """Closed-loop steps/s offline and as a ROS graph (processes, in-process; with recording)."""
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    from hawt_bag import BagReader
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
