"""Benchmark results files and the replay benchmark every estimator's benchmark shares.

Results go to ``bench/results/<name>.json`` with the machine they were measured on; the
machines are shared and noisy, so compare figures as ratios within one results file.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parents[1] / "bench" / "results"


def machine() -> dict[str, Any]:
    """The machine a benchmark ran on: Python version, architecture, CPUs, date."""
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d %H:%M"),
    }


def write_results(name: str, data: dict[str, Any]) -> Path:
    """Write bench/results/<name>.json (with the machine), print it and return its path."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps({"machine": machine(), **data}, indent=2) + "\n")
    print(json.dumps(data, indent=2))
    print(f"-> {path}")
    return path


def bench_replay(kind: str, duration: float = 3600.0) -> dict[str, Any]:
    """Replay throughput on a one-hour bag (written from an offline run with the live topics)."""
    from hawt_analysis.replay import replay
    from hawt_analysis.sim_bag import write_run_bag
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    cfg = load_scenario(None, [f"duration={duration}", "faults.gain.start=1800"])
    with tempfile.TemporaryDirectory() as tmp:
        write_run_bag(simulate(cfg), Path(tmp) / "bag")
        st = replay(Path(tmp) / "bag", kind, cfg, Path(tmp) / "out")
    return {
        "replay_samples_per_s": st.samples_per_s,
        "replay_samples": st.samples,
        "replay_output_messages": st.output_messages,
        "replay_wall_s": st.wall_s,
        "replay_bag_hours": duration / 3600,
    }
