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


def filterpy_imm(models, Pi: np.ndarray, mu0: np.ndarray, P0: np.ndarray):
    """filterpy IMMEstimator with one KalmanFilter per model (D-term handled by :class:`DKalmanFilter`)."""
    from filterpy.kalman import IMMEstimator, KalmanFilter

    class DKalmanFilter(KalmanFilter):
        """KalmanFilter whose update subtracts D u(k) from z (table 7.1's D-term correction)."""

        D = None
        u_meas = 0.0

        def update(self, z, R=None, H=None):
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

    Ours runs :meth:`IMM.cycle`, the estimator's path for a sample with every row valid (for two
    modes the fused cycle, otherwise predict + update_full)."""
    from hawt_common.config import load_scenario

    cfg = cfg or load_scenario(None)
    out: dict[str, Any] = {"n_steps": n_steps}
    for values in (GAIN_VALUES, GAIN_VALUES_3):
        N = len(values)
        bank = build_bank(cfg, "gain", values)
        models = bank.models
        n = models[0].A.shape[0]
        Pi = transition_matrix(N, pi11)
        mu0 = np.full(N, 1.0 / N)
        P0 = np.eye(n)
        u, y = _inputs(n_steps, models[0].C.shape[0])
        ours = IMM(models, transition=Pi, mu0=mu0, P0=P0, prob_floor=0.0)
        ys, us = y.tolist(), u.tolist()
        t0 = time.perf_counter()
        for k in range(n_steps):
            ours.cycle(us[k], ys[k], us[k + 1])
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


def main() -> None:  # pragma: no cover - manual entry point
    import json

    print(json.dumps(bench_imm(), indent=2))


if __name__ == "__main__":  # pragma: no cover
    main()
