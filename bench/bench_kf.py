"""Per-step cost of our filter against ``filterpy.kalman.KalmanFilter`` on the same model.

``python bench/bench_kf.py`` (or ``hawt bench kf``) measures it, with the replay
throughput, and writes ``bench/results/kf.json``; it also reports the start-up of the compiled
filter (numba): the first step with an empty cache (compilation) and with the cache filled.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from hawt_common.config import load_scenario
from hawt_fdi_kf.augmented import augment, pieces_for, r_smn
from hawt_fdi_kf.kalman import AugmentedKalman


def _inputs(n_steps: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = 0.02 * rng.standard_normal(n_steps)
    y = np.column_stack(
        [0.006 * rng.standard_normal(n_steps), 0.011 * rng.standard_normal(n_steps)]
    )
    return u, y


def _interleaved_median_block_us(
    steps: list[Callable[[int], None]], n_steps: int, block: int
) -> list[float]:
    """Median microseconds per step of each of ``steps``, run over the same inputs in alternating
    blocks of ``block`` steps (A block, B block, A block, ...), so that a change of machine load
    during the run affects all of them alike."""
    times: list[list[float]] = [[] for _ in steps]
    k = 0
    while k + block <= n_steps:
        for j, step in enumerate(steps):
            t0 = time.perf_counter()
            for i in range(k, k + block):
                step(i)
            times[j].append((time.perf_counter() - t0) / block)
        k += block
    return [float(np.median(t) * 1e6) for t in times]


def bench_filter(
    n_steps: int = 20000, block: int = 100, cfg: dict[str, Any] | None = None
) -> dict[str, float]:
    """Median microseconds per step (over blocks of ``block`` steps) of our filter and filterpy's,
    both on the 12-state wind_sigma MIMO model with A(k), C(k) rebuilt every step from u(k) and the
    same inputs, run in alternating blocks (see :func:`_interleaved_median_block_us`)."""
    from filterpy.kalman import KalmanFilter as FPKalman

    cfg = cfg or load_scenario(None)
    kf = cfg["estimators"]["kf"]
    model = augment(
        pieces_for(cfg).series_d,
        "mimo",
        kf["Q_vw"],
        kf["R_scale"] * r_smn(cfg, "mimo"),
        with_sigma=True,
        Psi=kf["Psi"],
    )
    n = model.n
    P0 = np.diag([kf["P0_x"]] * model.n_plant + [kf["P0_vw"], kf["P0_sigma"]])
    x0 = np.zeros(n)
    x0[model.sigma_index] = 1.0
    u, y = _inputs(n_steps)

    ours = AugmentedKalman(model, x0, P0, (model.wind_index, model.sigma_index))
    ours_y, ours_step = ours.y, ours.step_u
    u_list, y_list = u.tolist(), y.tolist()

    def step_ours(i: int) -> None:  # as KFEstimator.advance does it
        ours_y[0], ours_y[1] = y_list[i]
        ours_step(u_list[i])

    fp = FPKalman(dim_x=n, dim_z=model.C.shape[0])
    fp.x = x0.reshape(n, 1).copy()
    fp.P = P0.copy()
    fp.Q = model.Q.copy()
    fp.R = model.R.copy()
    ys = [row.reshape(-1, 1) for row in y]

    def step_fp(i: int) -> None:
        A, _, C, _ = model.at(u[i])
        fp.H = C
        fp.update(ys[i])
        fp.F = A
        fp.predict()

    step_ours(0)  # compile (or load from the cache) outside the timing
    ours.reset()
    us_ours, us_fp = _interleaved_median_block_us([step_ours, step_fp], n_steps, block)
    diff = float(np.max(np.abs(ours.x - fp.x[:, 0])))
    return {
        "n_steps": float(n_steps),
        "n_states": float(n),
        "us_per_step_ours": us_ours,
        "us_per_step_filterpy": us_fp,
        "speedup": us_fp / us_ours,
        "max_state_difference": diff,
    }


_START = """
import time
t0 = time.perf_counter()
from hawt_common.config import load_scenario
from hawt_fdi_kf.estimator import KFEstimator
est = KFEstimator.from_config(load_scenario(None))
t1 = time.perf_counter()
est.advance(0, 1.0, 0.0, 0.1)
print(t1 - t0, time.perf_counter() - t1)
"""


def bench_start() -> dict[str, float]:
    """Start-up of the compiled filter in a fresh interpreter: import + build, and the first
    :meth:`KFEstimator.advance` with an empty numba cache (compiles) and with the cache filled
    (loads), in seconds."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for name in ("cold", "cached"):
            r = subprocess.run(
                [sys.executable, "-c", _START], env=env, capture_output=True, text=True, check=True
            )
            build, first = (float(v) for v in r.stdout.split())
            out[f"start_{name}_import_build_s"] = build
            out[f"start_{name}_first_step_s"] = first
    return out


def main() -> int:
    """Measure the filter, its start-up and the replay; write ``bench/results/kf.json``."""
    from bench_results import bench_replay, write_results

    data = {
        "filter": {**bench_filter(20000), **bench_start()},
        **bench_replay("kf"),
        "replay_note": (
            "replay in the process that ran the filter benchmark (numba code already loaded); "
            "a fresh process adds filter.start_cached_first_step_s"
        ),
        "targets": {
            "speedup_vs_filterpy": 5.0,
            "us_per_step_ours": 4.0,
            "replay_samples_per_s": 20000,
        },
    }
    write_results("kf", data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
