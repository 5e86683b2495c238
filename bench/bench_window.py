"""Per-sample cost of the window Kalman filter (6.3) against the window size, and its replay.

``python bench/bench_window.py`` writes ``bench/results/window.json`` and the T_cpu-vs-w
figure ``docs/figures/window-tcpu.png`` beside the thesis's (6.44) T_cpu = 5.4e-5 w^3 s:

* ``us_per_sample[w]``: :meth:`WindowEstimator.advance` on a closed-loop run (median over
  blocks, the window sizes interleaved so that a change of machine load affects all alike);
* ``dense_ms_per_sample[w]``: the thesis's algorithm on this machine, a dense QR solution of
  (6.38) per sample (``numpy.linalg.qr`` of the whitened (w (m + n) + n) x ((w + 1) n + 1) F);
* ``replay_*``: ``hawt replay`` throughput at w = 30 on a one-hour bag.

Targets (issue 11): cost at w = 200 at most 8 x that at w = 25; >= 2,000 samples/s in replay.
Run it with ``OPENBLAS_NUM_THREADS=1`` (as the thesis's single-threaded Matlab): a threaded BLAS
on a shared machine makes the dense QR's times erratic.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

WINDOWS = (5, 10, 15, 25, 30, 50, 100, 200, 400)
DENSE_WINDOWS = (5, 10, 15, 25, 30)
TARGET_RATIO = 8.0  # cost(w = 200) / cost(w = 25)
TARGET_REPLAY = 2000.0  # samples/s at w = 30
FIGURE = Path(__file__).resolve().parents[3] / "docs" / "figures" / "window-tcpu.png"


def _rows(n: int) -> list[tuple[int, float, float, float]]:
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    run = simulate(load_scenario(None, [f"duration={n * 0.1}"]))
    cols = [run["rotor_speed"], run["acc_nodding"], run["pitch_command"]]
    return list(zip(run.stamps_ns.tolist(), *(c.tolist() for c in cols)))


def cost_per_sample(
    windows: tuple[int, ...] = WINDOWS, n_steps: int = 6000, block: int = 200
) -> dict[int, float]:
    """Median microseconds per :meth:`WindowEstimator.advance` for each window size."""
    from hawt_common.config import load_scenario
    from hawt_fdi_kf.window import WindowEstimator

    rows = _rows(n_steps)
    ests = [
        WindowEstimator.from_config(load_scenario(None, [f"estimators.window.w={w}"]))
        for w in windows
    ]
    for est in ests:  # compile (or load from the cache) outside the timing
        est.advance(*rows[0])
        est.reset()
    times: list[list[float]] = [[] for _ in ests]
    for k in range(0, n_steps - block + 1, block):
        for j, est in enumerate(ests):
            adv = est.advance
            t0 = time.perf_counter()
            for r in rows[k : k + block]:
                adv(*r)
            times[j].append((time.perf_counter() - t0) / block)
    return {w: float(np.median(t) * 1e6) for w, t in zip(windows, times)}


def _dense_solve(est: Any, ys: np.ndarray, us: np.ndarray) -> float:
    """sigma-hat of (6.38) by a dense QR (the thesis's linkalwin.m), for timing."""
    wm = est.model
    n, m, w = wm.A.shape[0], wm.C.shape[0], len(us)
    ncol = (w + 1) * n + 1
    F = np.zeros((n + w * (m + n), ncol))
    rhs = np.zeros(F.shape[0])
    Li = [np.linalg.inv(np.linalg.cholesky(M)) for M in (wm.P, wm.R, wm.Q)]
    F[:n, :n] = Li[0]
    r = n
    for j in range(w):
        F[r : r + m, j * n : (j + 1) * n] = Li[1] @ wm.C
        F[r : r + m, -1] = Li[1] @ wm.Du * us[j]
        rhs[r : r + m] = Li[1] @ ys[j]
        r += m
        F[r : r + n, j * n : (j + 1) * n] = Li[2] @ wm.A
        F[r : r + n, (j + 1) * n : (j + 2) * n] = -Li[2]
        F[r : r + n, -1] = Li[2] @ wm.Bu * us[j]
        r += n
    Qf, Rf = np.linalg.qr(F)
    return float(np.linalg.solve(Rf, Qf.T @ rhs)[-1])


def dense_cost(windows: tuple[int, ...] = DENSE_WINDOWS, reps: int = 20) -> dict[int, float]:
    """Median milliseconds per dense solution of (6.38) for each window size."""
    from hawt_common.config import load_scenario
    from hawt_fdi_kf.window import WindowEstimator

    rng = np.random.default_rng(0)
    out = {}
    for w in windows:
        est = WindowEstimator.from_config(load_scenario(None, [f"estimators.window.w={w}"]))
        ys, us = 0.01 * rng.standard_normal((w, 2)), 0.01 * rng.standard_normal(w)
        t = []
        for _ in range(reps):
            t0 = time.perf_counter()
            _dense_solve(est, ys, us)
            t.append(time.perf_counter() - t0)
        out[w] = float(np.median(t) * 1e3)
    return out


def bench_replay_window(w: int = 30, duration: float = 3600.0) -> dict[str, Any]:
    """``hawt replay --estimator window`` throughput on a one-hour bag at window size ``w``."""
    from hawt_analysis.replay import replay
    from hawt_analysis.sim_bag import write_run_bag
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    cfg = load_scenario(
        None, [f"duration={duration}", "faults.gain.start=1800", f"estimators.window.w={w}"]
    )
    with tempfile.TemporaryDirectory() as tmp:
        write_run_bag(simulate(cfg), Path(tmp) / "bag")
        st = replay(Path(tmp) / "bag", "window", cfg, Path(tmp) / "out")
    return {
        "replay_window": w,
        "replay_samples_per_s": st.samples_per_s,
        "replay_samples": st.samples,
        "replay_wall_s": st.wall_s,
        "replay_bag_hours": duration / 3600,
    }


def plot_tcpu(us: dict[int, float], dense_ms: dict[int, float], path: Path = FIGURE) -> Path:
    """T_cpu per sample against w: ours, the dense QR here, the thesis's (6.44)."""
    from hawt_analysis.figures import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    w = np.array(sorted(us))
    wt = np.linspace(1, max(w), 200)
    ax.loglog(wt, 5.4e-5 * wt**3, ":", color="k", label="thesis (6.44): 5.4e-5 w$^3$")
    ax.loglog(list(dense_ms), np.array(list(dense_ms.values())) * 1e-3, "s-", label="dense QR")
    ax.loglog(w, np.array([us[i] for i in w]) * 1e-6, "o-", label="sliding (this project)")
    ax.axhline(0.1, color="r", lw=0.8, label="$T_s$ = 0.1 s")
    ax.set_xlabel("window size w [samples]")
    ax.set_ylabel("$T_{cpu}$ per sample [s]")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> int:
    """Measure, check the targets, write bench/results/window.json and the figure."""
    from bench_results import write_results

    us = cost_per_sample()
    dense = dense_cost()
    rep = bench_replay_window()
    ratio = us[200] / us[25]
    data = {
        "us_per_sample": {str(k): v for k, v in us.items()},
        "dense_ms_per_sample": {str(k): v for k, v in dense.items()},
        "thesis_s_per_sample_6_44": {str(k): 5.4e-5 * k**3 for k in WINDOWS},
        "ratio_w200_w25": ratio,
        **rep,
        "targets": {
            "ratio_w200_w25_max": TARGET_RATIO,
            "ratio_met": ratio <= TARGET_RATIO,
            "replay_samples_per_s_min": TARGET_REPLAY,
            "replay_met": rep["replay_samples_per_s"] >= TARGET_REPLAY,
        },
        "figure": str(plot_tcpu(us, dense)),
    }
    write_results("window", data)
    return 0 if data["targets"]["ratio_met"] and data["targets"]["replay_met"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
