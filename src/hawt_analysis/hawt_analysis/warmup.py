"""Compile the numba-jitted estimator cores and the nonlinear plant's kernel once, into numba's
on-disk cache.

The first call of a jitted function compiles it (about 25 s for the IMM's cycle on this
machine, a few seconds for the nonlinear plant's RK4 kernel); later processes load the cached
machine code in well under a second. ``make install`` runs this after installing, so that the
first ROS node, replay or ``plant.model: nonlinear`` run after a fresh clone does not stall on
compilation: ``python -m hawt_analysis.warmup``.
"""

from __future__ import annotations

import time

from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.registry import kind_names
from hawt_fdi_common.run import make_estimator, run_estimator

NONLINEAR = ["duration=2", "plant.model=nonlinear", "controller.pitch_min=0"]


def warm_up() -> dict[str, float]:
    """Run the nonlinear plant (hawt_plant_sim.nonlinear) and every estimator kind over short
    simulated runs; returns the seconds each took."""
    t0 = time.perf_counter()
    simulate(load_scenario(None, NONLINEAR))
    took = {"nonlinear_plant": time.perf_counter() - t0}
    cfg = load_scenario(None, ["duration=2"])
    run = simulate(cfg)
    for kind in kind_names():
        t0 = time.perf_counter()
        run_estimator(make_estimator(kind, cfg), run)
        took[kind] = time.perf_counter() - t0
    return took


def main() -> None:
    """Print what each first run took (compilation or cache load)."""
    for kind, seconds in warm_up().items():
        print(f"numba warm-up: {kind} {seconds:.1f} s")


if __name__ == "__main__":
    main()
