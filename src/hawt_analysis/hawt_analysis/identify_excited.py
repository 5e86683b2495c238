"""Closed-loop identification with the controller's excitation r (issue 11, beyond the thesis).

Without r the loop's only deterministic relation between command u and rotor speed y is the
controller (thesis 5.3, :mod:`hawt_analysis.identify`). With r (``control/excitation``, added to
the PI output, :mod:`hawt_controller.excitation`) the loop is

    u = r - C_d y,   y = sigma G0 u + v   =>   y = T(sigma) r + v',  T = sigma G0 / (1 + sigma C_d G0)

where v (wind, noise) is uncorrelated with r. Two estimates, both consistent because they use
only r, never u, as the signal that explains y (the indirect and the joint input-output
approaches, Van den Hof 1998, "Closed-loop issues in system identification", Annual Reviews in
Control 22; Ljung 1999, section 13.5):

* **sigma, indirect, structured**: C_d and the nominal G0 are known; sigma-hat minimizes
  sum (L y - L T(sigma) r)^2 over the stable range of sigma (bounded Brent search after a
  coarse grid). L is a zero-phase band-pass (BAND_PASS) applied to both sides: it removes the
  slow, large wind-driven rotor speed that would otherwise dominate the sum, and leaves T
  unbiased (L is LTI and common to both). The identified plant is sigma-hat G0: sigma-hat is
  the identified gain relative to the nominal G0's (a fault sigma scales the applied pitch, so
  the true pitch -> rotor speed map is sigma G0).
* **G, joint input-output, black-box**: G-hat(w) = Phi_yr(w) / Phi_ur(w) (Welch cross spectra
  from r to y and to u): the frequency response of the plant with no model structure, used for
  the distances to G0 and to -1/C_d and the verdict, and ``sigma_fit``, the least-squares gain
  of G0 to it (noisier than sigma-hat: it fits every frequency bin independently).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.optimize
import scipy.signal

from hawt_analysis.subspace import DiscreteModel, vaf

BAND_PASS = (0.2, 5.0)  # [rad/s] prefilter L: 2nd-order Butterworth, forward-backward
SIGMA_RANGE = (0.02, 3.0)  # searched actuator gains (within guard.gain_max)
N_GRID = 16  # coarse grid before the bounded refinement
NPERSEG = 512  # Welch segment [samples] (51.2 s at 0.1 s: 0.12 rad/s resolution)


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
    """y(k) = C x(k), x(k+1) = A x(k) + B r(k), x(0) = 0."""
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


def fit_sigma(
    r: np.ndarray, y: np.ndarray, plant: DiscreteModel, pi: Any
) -> tuple[float, np.ndarray]:
    """(sigma-hat, the band-passed fitted response L T(sigma-hat) r) from r and y (any mean).

    Grid over the stable part of SIGMA_RANGE, then Brent's bounded search between the grid
    neighbours of the best point.
    """
    if plant.D != 0.0:
        raise ValueError("expected a strictly proper plant G0 (D = 0)")
    sos = band_pass(plant.dt)
    yf = scipy.signal.sosfiltfilt(sos, y - y.mean())

    def response(s: float) -> np.ndarray:
        return scipy.signal.sosfiltfilt(sos, _simulate(*loop_from_r(plant, pi, s), r))

    def cost(s: float) -> float:
        if not _stable(plant, pi, s):
            return np.inf
        c = float(np.sum((yf - response(s)) ** 2))
        return c if np.isfinite(c) else np.inf

    grid = np.linspace(*SIGMA_RANGE, N_GRID)
    costs = np.array([cost(s) for s in grid])
    if not np.isfinite(costs).any():
        raise ValueError("no sigma in the searched range gives a stable closed loop")
    i = int(np.argmin(costs))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, N_GRID - 1)]
    res = scipy.optimize.minimize_scalar(
        lambda s: min(cost(s), 1e300), bounds=(lo, hi), method="bounded", options={"xatol": 1e-4}
    )
    s = float(res.x) if cost(float(res.x)) <= costs[i] else float(grid[i])
    return s, response(s)


def joint_io_response(
    r: np.ndarray, u: np.ndarray, y: np.ndarray, dt: float, band: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """(w [rad/s], G-hat(w)) = Phi_yr / Phi_ur at the Welch frequencies inside ``band``."""
    nper = min(NPERSEG, len(r) // 2)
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
