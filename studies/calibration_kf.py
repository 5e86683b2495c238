"""Fault-free calibration of :class:`hawt_fdi_common.detectors.GainCusumDetector`.

The detector needs three statistics of the KF's sigma channel in fault-free operation, all
functions of the KF tuning (Psi, Q_vw, R_scale), the noise and the wind, so they must be
re-estimated whenever those change:

* ``beta``: regression coefficient of z(k) on (1 - sigma(k-1|k-1)) sqrt(v(k)) (the
  filter's mean reversion; ~ 1 / P_sigma), with sqrt(v(k)) = dsg(k) / z(k) recovered from the
  detector inputs;
* ``z_var``: variance of z about that regression;
* ``mean_vsg``: E[v(k)], the mean information per sample, used to map the target mean time
  between false alarms to the CUSUM threshold.

Procedure: :func:`calibrate_from_simulation` runs the closed loop without fault (default 10 h: 10
seeds x 1 h, first ``burn_s`` s of each run discarded: filter start-up), passes each run through
the estimator (:func:`hawt_fdi_common.run.run_estimator`) and pools the statistics with
:func:`calibrate`. The result goes into ``estimators.kf.cusum`` (``beta``, ``z_var``,
``mean_vsg``).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from hawt_fdi_common.run import make_estimator, run_estimator


def _pieces(
    sigma_hat: np.ndarray, z: np.ndarray, nominal: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = np.asarray(sigma_hat, dtype=float)
    zz = np.asarray(z, dtype=float)
    dsg = np.diff(s)
    zk = zz[1:]
    ok = np.isfinite(dsg) & np.isfinite(zk) & (np.abs(zk) > 1e-12) & np.isfinite(s[:-1])
    sv = np.abs(dsg[ok] / zk[ok])
    x = (nominal - s[:-1][ok]) * sv
    return x, zk[ok], sv


def calibrate(
    traces: Iterable[tuple[Sequence[float], Sequence[float]]],
    Ts: float = 0.1,
    burn_s: float = 30.0,
    nominal: float = 1.0,
) -> dict[str, float]:
    """Statistics for :class:`GainCusumDetector` from fault-free (sigma_hat, z) traces (one pair per
    run, sample time ``Ts``; the first ``burn_s`` s of each are skipped)."""
    n0 = int(round(burn_s / Ts))
    xs, ys, vs = [], [], []
    for sg, z in traces:
        x, y, sv = _pieces(np.asarray(sg)[n0:], np.asarray(z)[n0:], nominal)
        xs.append(x)
        ys.append(y)
        vs.append(sv)
    x, y, sv = np.concatenate(xs), np.concatenate(ys), np.concatenate(vs)
    if len(y) < 100:
        raise ValueError("calibration needs at least 100 usable samples")
    beta = float(x @ y / (x @ x))
    r = y - beta * x
    return {
        "beta": beta,
        "z_var": float(np.mean(r * r)),
        "mean_vsg": float(np.mean(sv * sv)),
        "samples": int(len(y)),
    }


def _one(args: tuple[dict[str, Any], int]) -> tuple[np.ndarray, np.ndarray]:
    """(sigma_hat, z) of the KF over one fault-free closed-loop run of seed ``args[1]``."""
    from hawt_controller.closed_loop import simulate

    cfg, seed = args
    c = copy.deepcopy(cfg)
    c["seed"] = seed
    est = make_estimator("kf", c)
    z: list[float] = []
    out = run_estimator(est, simulate(c), lambda *_: z.append(est.last_z))
    return out.column("pitch_gain"), np.array(z)


def fault_free_config(cfg: dict[str, Any], hours_per_run: float = 1.0) -> dict[str, Any]:
    """``cfg`` with all faults off and the duration set to ``hours_per_run``."""
    c = copy.deepcopy(cfg)
    for f in c["faults"].values():
        f["kind"] = "none"
    c["duration"] = hours_per_run * 3600.0
    return c


def calibrate_from_simulation(
    cfg: dict[str, Any] | None = None,
    seeds: Sequence[int] = tuple(range(100, 110)),
    hours_per_run: float = 1.0,
    burn_s: float = 30.0,
    processes: int = 1,
) -> dict[str, float]:
    """Run fault-free closed-loop simulations of ``cfg`` (default scenario if None) for each seed,
    pass them through the KF estimator and return :func:`calibrate` of the traces."""
    if cfg is None:
        from hawt_common.config import load_scenario

        cfg = load_scenario(None)
    c = fault_free_config(cfg, hours_per_run)
    jobs = [(c, int(s)) for s in seeds]
    if processes > 1:
        from multiprocessing import Pool

        with Pool(processes) as p:
            traces = p.map(_one, jobs, chunksize=1)
    else:
        traces = [_one(j) for j in jobs]
    return calibrate(traces, c["sample_time"], burn_s)
