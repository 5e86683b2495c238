"""Per-sample cost of the SLS estimator (6.4) at w = 30, and its replay.

``python bench/bench_sls.py`` writes ``bench/results/sls.json``:

* ``samples_per_s``: :meth:`SLSEstimator.advance` on the 6.4.2 closed loop (standard noise,
  gain fault at half time), the median of blocks of 200 samples; ``samples_per_s_noise_free``
  the same without noise (sigma-hat moves less, the warm-started search needs fewer steps);
* ``evaluations_per_sample``: J(sigma) evaluations (w Kalman steps each) per sample, and
  ``us_per_evaluation`` one evaluation alone;
* ``dense_ms_per_evaluation``: one evaluation of (6.56) as the thesis's ``jnsig.m`` forms it,
  a dense QR of the whitened (w (m + n) + n) x ((w + 1) n) Phi(sigma) (``numpy.linalg.qr``);
* ``replay_*``: ``hawt replay --estimator sls`` on a ten-minute bag.

Target (issue 11): >= 500 samples/s at w = 30. Run it with ``OPENBLAS_NUM_THREADS=1``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

W = 30
TARGET = 500.0  # samples/s at w = 30


def _rows(extra: list[str], n: int) -> list[tuple[int, float, float, float]]:
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    run = simulate(load_scenario(None, [f"duration={n * 0.1}", f"faults.gain.start={n * 0.05}",
                                        *extra]))  # fmt: skip
    cols = [run["rotor_speed"], run["acc_nodding"], run["pitch_command"]]
    return list(zip(run.stamps_ns.tolist(), *(c.tolist() for c in cols)))


def throughput(extra: list[str], n_steps: int = 3000, block: int = 200) -> dict[str, float]:
    """Median samples/s of :meth:`SLSEstimator.advance` over blocks, and evaluations/sample."""
    from hawt_common.config import load_scenario
    from hawt_fdi_kf.sls import SLSEstimator

    rows = _rows(extra, n_steps)
    est = SLSEstimator.from_config(load_scenario(None, [f"estimators.sls.w={W}", *extra]))
    est.advance(*rows[0])  # compile (or load from the cache) outside the timing
    est.reset()
    ev0 = est.filter.evaluations
    rates = []
    for k in range(0, n_steps - block + 1, block):
        adv = est.advance
        t0 = time.perf_counter()
        for r in rows[k : k + block]:
            adv(*r)
        rates.append(block / (time.perf_counter() - t0))
    return {
        "samples_per_s": float(np.median(rates)),
        "evaluations_per_sample": (est.filter.evaluations - ev0) / (len(rates) * block),
    }


def evaluation_cost(reps: int = 200) -> dict[str, float]:
    """Microseconds of one J(sigma) (ours) and milliseconds of its dense QR form (jnsig.m)."""
    from hawt_common.config import load_scenario
    from hawt_fdi_kf.sls import SLSEstimator

    est = SLSEstimator.from_config(load_scenario(None, [f"estimators.sls.w={W}"]))
    f, md = est.filter, est.model
    f.ybuf[:] = 0.01 * np.random.default_rng(0).standard_normal(f.ybuf.shape)
    f.cost(1.0, 0, W)
    t0 = time.perf_counter()
    for _ in range(reps):
        f.cost(1.0, 0, W)
    ours = (time.perf_counter() - t0) / reps * 1e6
    times = []
    for _ in range(max(3, reps // 20)):
        t0 = time.perf_counter()
        _dense_J(md, f.prior, md.P0, f.ybuf[:W], 1.0)
        times.append(time.perf_counter() - t0)
    return {"us_per_evaluation": ours, "dense_ms_per_evaluation": float(np.median(times) * 1e3)}


def _dense_J(md: Any, prior: np.ndarray, P: np.ndarray, ys: np.ndarray, sigma: float) -> float:
    """(6.56) by a dense QR of Phi(sigma) = L^-1 F(sigma) of (6.52), for timing."""
    A, C = md.A(sigma), md.C(sigma)
    n, m, w = A.shape[0], C.shape[0], len(ys)
    ncol = (w + 1) * n
    Phi = np.zeros((n + w * (m + n), ncol))
    Y = np.zeros(Phi.shape[0])
    Li = np.linalg.inv(np.linalg.cholesky(P))
    Phi[:n, :n] = Li
    Y[:n] = Li @ prior
    r, rw, qw = n, 1.0 / np.sqrt(md.r), 1.0 / np.sqrt(md.q)
    for j in range(w):
        Phi[r : r + m, j * n : (j + 1) * n] = rw[:, None] * C
        Y[r : r + m] = rw * ys[j]
        r += m
        Phi[r : r + n, j * n : (j + 1) * n] = qw[:, None] * A
        Phi[r : r + n, (j + 1) * n : (j + 2) * n] = -np.diag(qw)
        r += n
    Qf, _ = np.linalg.qr(Phi)
    res = Y - Qf @ (Qf.T @ Y)
    return float(res @ res)


def bench_replay_sls(duration: float = 600.0) -> dict[str, Any]:
    """``hawt replay --estimator sls`` throughput on a bag of ``duration`` seconds."""
    from hawt_analysis.replay import replay
    from hawt_analysis.sim_bag import write_run_bag
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    cfg = load_scenario(None, [f"duration={duration}", f"faults.gain.start={duration / 2}"])
    with tempfile.TemporaryDirectory() as tmp:
        write_run_bag(simulate(cfg), Path(tmp) / "bag")
        st = replay(Path(tmp) / "bag", "sls", cfg, Path(tmp) / "out")
    return {
        "replay_samples_per_s": st.samples_per_s,
        "replay_samples": st.samples,
        "replay_wall_s": st.wall_s,
    }


def main() -> int:
    """Measure, check the target, write bench/results/sls.json."""
    import os

    from bench_results import write_results

    load_before = os.getloadavg()[0]
    noisy = throughput([])
    clean = throughput(["noise.enabled=false", "estimators.sls.R_scale=0.01"])
    data = {
        "w": W,
        **noisy,
        "samples_per_s_noise_free": clean["samples_per_s"],
        "evaluations_per_sample_noise_free": clean["evaluations_per_sample"],
        **evaluation_cost(),
        **bench_replay_sls(),
        "load_average_1min": [load_before, os.getloadavg()[0]],  # before, after (2 cores)
        "targets": {"samples_per_s_min": TARGET, "met": noisy["samples_per_s"] >= TARGET},
    }
    write_results("sls", data)
    return 0 if data["targets"]["met"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
