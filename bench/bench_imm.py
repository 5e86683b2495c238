"""Micro-benchmark: our IMM vs filterpy's IMMEstimator on identical models, same run.

Both estimators get the wind-augmented gain bank of the default scenario ({1, 2/3} and
{1, 2/3, 1/3}), the same transition matrix and the same synthetic input/measurement sequence.
filterpy has no D-term, so its filter j is fed y - D_j u (identical arithmetic, see the tests).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from hawt_fdi_imm.banks import GAIN_VALUES, GAIN_VALUES_3, build_bank
from hawt_fdi_imm.imm import IMM, transition_matrix


def filterpy_imm(
    models: Any, Pi: np.ndarray, mu0: np.ndarray, P0: np.ndarray
) -> tuple[Any, list[Any]]:
    """Filterpy IMMEstimator with one KalmanFilter per model (D-term: :class:`DKalmanFilter`)."""
    from filterpy.kalman import IMMEstimator, KalmanFilter

    class DKalmanFilter(KalmanFilter):
        """KalmanFilter whose update subtracts D u(k) from z (table 7.1's D-term correction)."""

        D = None
        u_meas = 0.0

        def update(self, z: Any, R: Any = None, H: Any = None) -> None:
            return super().update(
                np.asarray(z, dtype=float).reshape(-1, 1) - self.D * self.u_meas, R, H
            )

    filters = []
    for m in models:
        n, k = m.A.shape[0], m.C.shape[0]
        kf = DKalmanFilter(dim_x=n, dim_z=k, dim_u=m.B.shape[1])
        kf.F, kf.B, kf.H, kf.Q, kf.R = m.A.copy(), m.B.copy(), m.C.copy(), m.Q.copy(), m.R.copy()
        kf.D = m.D.copy()
        kf.P = P0.copy()
        filters.append(kf)
    return IMMEstimator(filters, mu0.copy(), Pi.copy()), filters


def _inputs(n_steps: int, m: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = 0.02 * np.sin(0.07 * np.arange(n_steps + 1)) + 0.005 * rng.standard_normal(n_steps + 1)
    y = rng.standard_normal((n_steps, m)) * np.array([0.006, 0.011])[:m]
    return u, y


def bench_imm(
    n_steps: int = 5000, cfg: dict[str, Any] | None = None, pi11: float = 0.999
) -> dict[str, Any]:
    """Microseconds per IMM cycle (predict + update) for 2 and 3 modes, ours and filterpy's.

    Ours runs :meth:`IMM.step` (one compiled call per cycle, the estimator's path), filterpy's
    IMMEstimator predict + update on the same models and inputs; ``max_abs_mu_difference`` is
    their largest disagreement in the mode probabilities."""
    from hawt_common.config import load_scenario

    cfg = cfg or load_scenario(None)
    out: dict[str, Any] = {"n_steps": n_steps}
    for values in (GAIN_VALUES, GAIN_VALUES_3):
        N = len(values)
        models = build_bank(cfg, "gain", values).models
        Pi = transition_matrix(N, pi11)
        mu0 = np.full(N, 1.0 / N)
        P0 = np.eye(models[0].A.shape[0])
        u, y = _inputs(n_steps, models[0].C.shape[0])
        ours = IMM(models, transition=Pi, mu0=mu0, P0=P0, prob_floor=0.0)
        ours.step(u[0], y[0], u[1])  # compile (or load the cache) outside the timing
        ours.reset(mu0, None, P0)
        U = [np.array([v]) for v in u.tolist()]
        t0 = time.perf_counter()
        for k in range(n_steps):
            ours.step(U[k], y[k], U[k + 1])
        t_ours = (time.perf_counter() - t0) / n_steps * 1e6
        fp, filters = filterpy_imm(models, Pi, mu0, P0)
        uk = np.zeros((1, 1))
        t0 = time.perf_counter()
        for k in range(n_steps):
            uk[0, 0] = u[k]
            fp.predict(uk)
            for f in filters:
                f.u_meas = u[k + 1]
            fp.update(y[k])
        t_fp = (time.perf_counter() - t0) / n_steps * 1e6
        out[f"{N}_modes"] = {
            "ours_us_per_step": t_ours,
            "filterpy_us_per_step": t_fp,
            "speedup": t_fp / t_ours,
            "max_abs_mu_difference": float(np.max(np.abs(ours.mu - fp.mu))),
        }
    return out


_FIRST_CYCLE = """
import time
t0 = time.perf_counter()
from hawt_common.config import load_scenario
from hawt_fdi_imm.estimator import IMMEstimator
est = IMMEstimator.from_config(load_scenario(None), "gain")
est.advance(0, 1.0, 0.0, 0.1)
est.advance(100_000_000, 1.0, 0.0, 0.1)
print(time.perf_counter() - t0)
"""


def bench_compile() -> dict[str, float]:
    """Seconds from a fresh interpreter to the IMM estimator's second sample: with an empty numba
    cache (the cold compile) and again with the cache it wrote (the usual start-up)."""
    import os
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        run = [sys.executable, "-c", _FIRST_CYCLE]
        cold, cached = (
            float(subprocess.run(run, env=env, check=True, capture_output=True).stdout)
            for _ in range(2)
        )
    return {"numba_cold_start_s": cold, "numba_cached_start_s": cached}


def main() -> int:
    """Measure the IMM cycle against filterpy, its start-up and the gain and delay replay; write
    ``bench/results/imm.json``."""
    from bench_results import bench_replay, write_results

    delay = bench_replay("imm_delay")
    data = {
        "imm": {**bench_imm(3000), **bench_compile()},
        **bench_replay("imm_gain"),
        "delay_replay_samples_per_s": delay["replay_samples_per_s"],
        "targets": {
            "us_per_cycle_2_modes": 20.0,
            "speedup_vs_filterpy": 3.0,
            "replay_samples_per_s": 10000,
        },
    }
    write_results("imm", data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
