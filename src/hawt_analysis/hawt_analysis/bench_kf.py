"""Per-step cost of our filter against ``filterpy.kalman.KalmanFilter`` on the same model."""

from __future__ import annotations

import time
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


def _median_block_us(step, n_steps: int, block: int) -> float:
    times = []
    k = 0
    while k + block <= n_steps:
        t0 = time.perf_counter()
        for i in range(k, k + block):
            step(i)
        times.append((time.perf_counter() - t0) / block)
        k += block
    return float(np.median(times) * 1e6)


def _interleaved_median_block_us(steps, n_steps: int, block: int) -> list[float]:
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

    ours = AugmentedKalman(model, x0, P0)

    def step_ours(i: int) -> None:
        ours.step(u[i], y[i])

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
