"""Compile the numba-jitted estimator cores once, into numba's on-disk cache.

The first call of a jitted function compiles it (about 25 s for the IMM's cycle on this
machine); later processes load the cached machine code in well under a second. ``make install``
runs this after installing, so that the first ROS node or replay after a fresh clone does not
stall on compilation: ``python -m hawt_analysis.warmup``.
"""

from __future__ import annotations

import time

from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.registry import kind_names
from hawt_fdi_common.run import make_estimator, run_estimator


def warm_up() -> dict[str, float]:
    """Run every estimator kind over a short simulated run; returns the seconds each took."""
    cfg = load_scenario(None, ["duration=2"])
    run = simulate(cfg)
    took = {}
    for kind in kind_names():
        t0 = time.perf_counter()
        run_estimator(make_estimator(kind, cfg), run)
        took[kind] = time.perf_counter() - t0
    return took


def main() -> None:
    """Print what each estimator's first run took (compilation or cache load)."""
    for kind, seconds in warm_up().items():
        print(f"numba warm-up: {kind} {seconds:.1f} s")


if __name__ == "__main__":
    main()
