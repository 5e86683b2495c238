"""Closed-loop identification with the controller's excitation r (issue 11, beyond the thesis).

Without r the loop's only deterministic relation between command u and rotor speed y is the
controller (thesis 5.3, :mod:`hawt_analysis.identify`). With r (``control/excitation``, added to
the PI output, :mod:`hawt_controller.excitation`) the loop is the thesis's (5.1), (5.4) with
r_1 = r and plant sigma G0:

    u = r - C_d y,   y = sigma G0 u + v   =>   y = T(sigma) r + W v,   u = S r - C_d W v,
    T(sigma) = sigma G0 S,   S = 1 / (1 + sigma C_d G0)          (5.9), (5.10), (5.7)

where v (wind, noise) is uncorrelated with r, so the r-driven parts of u and y obey
T = sigma G0 S exactly: (5.15) with the disturbance term removed by correlating with r. Two
estimates, both consistent because they use only r, never u, as the signal that explains y (the
indirect and the joint input-output approaches: Van den Hof 1998, "Closed-loop issues in system
identification", Annual Reviews in Control 22; Ljung 1999, System Identification, chapter 13):

* **sigma, indirect, structured**: C_d and the nominal G0 are known; sigma-hat minimizes
  sum (A(q) (y - T(sigma) r))^2 over the stable range of sigma (bounded Brent search after a
  coarse grid), a prediction-error method with a fixed noise model: A(q) is the least-squares
  AR(AR_ORDER) whitener of the residual y - T(sigma-hat) r, re-estimated N_PASSES times. The
  residual is the wind-driven rotor speed through the loop, large and slow; whitening weights
  each frequency by the inverse of its spectrum (the maximum-likelihood weighting for Gaussian
  disturbances) instead of letting the slow wind dominate the sum. Measured (0.5 deg, one hour,
  5 seeds): RMS error 0.016, against 0.087 with a fixed 0.2-5 rad/s band-pass instead of A(q).
  The identified plant is sigma-hat G0: sigma-hat is the identified gain relative to the
  nominal G0's (a fault sigma scales the applied pitch, so the true pitch -> rotor speed map is
  sigma G0).
* **G, joint input-output, black-box**: G-hat(w) = Phi_yr(w) / Phi_ur(w), Welch cross spectra
  from r to y and to u (= sigma G0 S / S by (5.9)-(5.10), where (5.15)'s Phi_yu / Phi_u mixes
  in -1/C): the frequency response of the plant with no model structure, used for the
  distances to G0 and to -1/C_d and the verdict, and ``sigma_fit``, the least-squares gain of
  G0 to it (noisier than sigma-hat: it fits every frequency bin independently).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.optimize
import scipy.signal

from hawt_analysis.subspace import DiscreteModel, vaf

BAND_PASS = (0.2, 5.0)  # [rad/s] band of the validation VAF: 2nd-order Butterworth, zero-phase
SIGMA_RANGE = (0.02, 3.0)  # searched actuator gains (within guard.gain_max)
N_GRID = 16  # coarse grid before the bounded refinement
AR_ORDER = 40  # whitening AR model of the closed-loop disturbance (4 s at 0.1 s)
N_PASSES = 3  # residual -> whitener -> sigma-hat passes
# Welch segment [samples]: len / SEGMENTS_MIN within [NPERSEG_MIN, NPERSEG_MAX] (12.8-51.2 s,
# bins of 0.49-0.12 rad/s). Measured at 0.5 deg, 5 seeds: 128 gives distances to G0 of 0.2-0.4
# from 180 s of data where 512 gives 0.5-1.6; 512 is better from about 20 minutes on.
NPERSEG_MIN, NPERSEG_MAX, SEGMENTS_MIN = 128, 512, 40


def loop_from_r(plant: DiscreteModel, pi: Any, sigma: float) -> tuple[np.ndarray, ...]:
    """(A, B, C) of the closed loop r -> y for the actuator gain sigma: plant state x and PI
    state x_c, u = r - (C_c x_c + D_c y), x+ = A x + sigma B u, y = C x (G0 has D = 0)."""
    n = plant.n
    b = plant.B[:, 0]
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = plant.A - sigma * pi.D * np.outer(b, plant.C[0])
    A[:n, n] = -sigma * pi.C * b
    A[n, :n] = pi.B * plant.C[0]
    A[n, n] = pi.A
    B = np.concatenate([sigma * b, [0.0]])
    C = np.concatenate([plant.C[0], [0.0]])
    return A, B, C


def _simulate(A: np.ndarray, B: np.ndarray, C: np.ndarray, r: np.ndarray) -> np.ndarray:
    """y(k) = C x(k), x(k+1) = A x(k) + B r(k), x(0) = 0.

    In modal form when A is well diagonalizable (A = V diag(lambda) V^-1: one first-order
    recursion per mode, run by ``scipy.signal.lfilter``), else sample by sample.
    """
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e9:  # relative error ~ cond(V) * eps
        gains = (C @ V) * np.linalg.solve(V, B.astype(complex))
        y = np.zeros(len(r), dtype=complex)
        for g, lm in zip(gains, lam):
            y += g * scipy.signal.lfilter([0.0, 1.0], [1.0, -lm], r.astype(complex))
        return y.real
    out = np.empty(len(r))
    x = np.zeros(len(B))
    for k, rk in enumerate(r.tolist()):
        out[k] = C @ x
        x = A @ x + B * rk
    return out


def _stable(plant: DiscreteModel, pi: Any, sigma: float) -> bool:
    return float(np.max(np.abs(np.linalg.eigvals(loop_from_r(plant, pi, sigma)[0])))) < 1.0


def band_pass(dt: float) -> np.ndarray:
    """The prefilter L as second-order sections for sample time ``dt``."""
    nyq = np.pi / dt
    return scipy.signal.butter(
        2, [BAND_PASS[0] / nyq, min(BAND_PASS[1] / nyq, 0.99)], btype="band", output="sos"
    )


def ar_whitener(e: np.ndarray, p: int) -> np.ndarray:
    """[1, a_1, ..., a_p] of the least-squares AR(p) model A(q) e = white: the filter A(q)
    that whitens ``e``."""
    n = len(e)
    Phi = np.column_stack([e[p - i - 1 : n - i - 1] for i in range(p)])
    a = np.linalg.lstsq(Phi, e[p:], rcond=None)[0]
    return np.concatenate([[1.0], -a])


def fit_sigma(
    r: np.ndarray, y: np.ndarray, plant: DiscreteModel, pi: Any
) -> tuple[float, np.ndarray]:
    """(sigma-hat, the whitening filter A(q)) from r and y (any mean): prediction error with a
    fixed AR noise model, refined N_PASSES times.

    Each pass: the residual e = y - T(sigma-hat) r (sigma-hat = 1 at first) gets its AR(p)
    whitener A(q); sigma-hat minimizes sum (A(q) (y - T(sigma) r))^2 over the stable part of
    SIGMA_RANGE (a grid, then Brent's bounded search between the grid neighbours of the best
    point).
    """
    if plant.D != 0.0:
        raise ValueError("expected a strictly proper plant G0 (D = 0)")
    y0 = y - y.mean()
    p = max(2, min(AR_ORDER, len(y0) // 20))
    cache: dict[float, np.ndarray] = {}

    def response(s: float) -> np.ndarray:
        if s not in cache:
            cache[s] = _simulate(*loop_from_r(plant, pi, s), r)
        return cache[s]

    grid = np.linspace(*SIGMA_RANGE, N_GRID)
    stable = {float(s): _stable(plant, pi, float(s)) for s in grid}
    if not any(stable.values()):
        raise ValueError("no sigma in the searched range gives a stable closed loop")
    sigma = 1.0
    a = np.array([1.0])
    for _ in range(N_PASSES):
        a = ar_whitener(y0 - response(sigma), p)
        yw = scipy.signal.lfilter(a, [1.0], y0)

        def cost(s: float, a: np.ndarray = a, yw: np.ndarray = yw) -> float:
            if not stable.get(s, _stable(plant, pi, s)):
                return 1e300
            c = float(np.sum((yw - scipy.signal.lfilter(a, [1.0], response(s)))[p:] ** 2))
            return c if np.isfinite(c) else 1e300

        costs = np.array([cost(float(s)) for s in grid])
        i = int(np.argmin(costs))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, N_GRID - 1)]
        res = scipy.optimize.minimize_scalar(
            cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4}
        )
        sigma = float(res.x) if cost(float(res.x)) <= costs[i] else float(grid[i])
    return sigma, a


def joint_io_response(
    r: np.ndarray, u: np.ndarray, y: np.ndarray, dt: float, band: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """(w [rad/s], G-hat(w)) = Phi_yr / Phi_ur at the Welch frequencies inside ``band``."""
    nper = min(max(NPERSEG_MIN, len(r) // SEGMENTS_MIN), NPERSEG_MAX, len(r) // 2)
    f, p_yr = scipy.signal.csd(r, y, fs=1.0 / dt, nperseg=nper, detrend="linear")
    _, p_ur = scipy.signal.csd(r, u, fs=1.0 / dt, nperseg=nper, detrend="linear")
    w = 2.0 * np.pi * f
    sel = (w >= band[0]) & (w <= band[1]) & (np.abs(p_ur) > 0.0)
    return w[sel], p_yr[sel] / p_ur[sel]


def scaled(plant: DiscreteModel, sigma: float) -> DiscreteModel:
    """sigma G0 as a model (the identified plant)."""
    return DiscreteModel(plant.A, sigma * plant.B, plant.C, sigma * plant.D, plant.dt)


def validation_vaf(
    r: np.ndarray, y: np.ndarray, plant: DiscreteModel, pi: Any, sigma: float
) -> float:
    """VAF [%] of L T(sigma) r for the band-passed rotor speed L y (what r explains of y in
    the band; the wind-driven rest is not predicted by this model)."""
    sos = band_pass(plant.dt)
    yf = scipy.signal.sosfiltfilt(sos, y - y.mean())
    return vaf(yf, scipy.signal.sosfiltfilt(sos, _simulate(*loop_from_r(plant, pi, sigma), r)))
