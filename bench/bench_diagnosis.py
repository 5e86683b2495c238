"""The diagnosis's throughput (issue 21: replay >= 5,000 samples/s, running every estimator it
fuses): ``python bench/bench_diagnosis.py`` or ``hawt bench diagnosis``.

* ``replay_samples_per_s``: ``hawt replay --estimator diagnosis`` of a one-hour bag written from
  an offline run with the live topics (all five inputs; a pitch gain fault at 30 min);
* ``core_samples_per_s``: :meth:`Diagnoser.advance` alone over the same run;
* ``kf_replay_samples_per_s``: the KF's replay of the same bag, in the same process: the
  diagnosis runs a KF of its own, so ``replay_vs_kf`` is what the rest of it costs.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any


def bench_diagnosis(duration: float = 3600.0) -> dict[str, Any]:
    """Replay and core throughput of the diagnosis, and the KF's replay beside it."""
    from hawt_analysis.replay import replay
    from hawt_analysis.sim_bag import write_run_bag
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate
    from hawt_fdi_common.estimator import warm_up
    from hawt_fdi_common.inputs import INPUTS
    from hawt_fdi_common.run import make_estimator, run_estimator

    cfg = load_scenario(None, [f"duration={duration}", "faults.gain.start=1800"])
    run = simulate(cfg)
    est = make_estimator("diagnosis", cfg)
    warm_up(est, INPUTS)  # its KF's compiled code loaded outside the timing
    t0 = time.perf_counter()
    run_estimator(est, run)
    core = len(run.stamps_ns) / (time.perf_counter() - t0)
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_run_bag(run, Path(tmp) / "bag")
        st = replay(bag, "diagnosis", cfg, Path(tmp) / "out")
        kf = replay(bag, "kf", cfg, Path(tmp) / "out_kf")
    return {
        "replay_samples_per_s": st.samples_per_s,
        "replay_samples": st.samples,
        "replay_wall_s": st.wall_s,
        "core_samples_per_s": core,
        "kf_replay_samples_per_s": kf.samples_per_s,
        "replay_vs_kf": st.samples_per_s / kf.samples_per_s,
        "bag_hours": duration / 3600,
    }


def main() -> int:
    """Measure; write ``bench/results/diagnosis.json`` (status 1: the target missed)."""
    from bench_results import write_results

    data = {**bench_diagnosis(), "targets": {"replay_samples_per_s": 5000}}
    write_results("diagnosis", data)
    return 0 if data["replay_samples_per_s"] >= 5000 else 1


if __name__ == "__main__":
    raise SystemExit(main())
