"""The nonlinear Kalman problem over a moving window, solved by separable least squares (thesis
section 6.4, ``nonlinkalwin.m`` / ``jnsig.m``), estimator ``sls``.

The model is the closed loop of plant, Pade delay (G0, 4.19) and PI controller (4.7) driven by
the wind alone, the command u being internal (6.47)-(6.48): state [x; x_bar; v_w] (plant and
delay, controller, wind random walk (6.9)),

    A(sigma) = [A - B sigma D_bar C2,  -B sigma C_bar,  B_h]      C(sigma) = [C2,  0,  0]
               [B_bar C2,               A_bar,          0  ]                 [C1 - D sigma D_bar C2,
               [0,                      0,              1  ]                  -D sigma C_bar,  D_h]

(rows of y here: [dOmega_r; xdd_nd], the thesis's y2 and y1), process noise Q = diag(q Q_diag
(6.42), Q_c, Q_vw), measurement noise R = R_scale R_smn (6.12). Over the window of the last w
samples, s = k - w + 1, with sigma constant, the problem (6.52)-(6.54) is
min over xi, sigma of ||L^-1 (F(sigma) xi - m)||^2: linear in xi = [x(s); ...; x(k+1)], nonlinear
in sigma. By Golub & Pereyra's theorem sigma-hat minimises the variable-projection functional
(6.56),

    J(sigma) = ||Y - Phi(sigma) (Phi(sigma)^T Phi(sigma))^-1 Phi(sigma)^T Y||^2,

Phi = L^-1 F(sigma), Y = L^-1 m: the residual norm of the linear problem for that sigma. That
residual is computed here without forming Phi: for fixed sigma the window problem is the
least-squares form of the Kalman filter (6.27)-(6.34) run from the window's prior
xhat(s|s-1), P(s|s-1), and its minimal residual equals the sum of the filter's squared
normalised innovations over the window (the prediction-error decomposition; the dense
solution in the tests is the reference). One evaluation is w Kalman steps, O(w n^3) with
n = 12 (10 plant and delay states, the controller, the wind), with no QR of the
(w (m + n) + n) x ((w + 1) n) matrix.

sigma-hat(k): :func:`scipy.optimize.minimize_scalar` (``method="bounded"``) on [sigma-hat(k-1)
- width, sigma-hat(k-1) + width] within the thesis's bounds [sigma_min, sigma_max] (0 < sigma <
1.2, 6.4.2), warm-started from the last sigma-hat as the thesis's lsqnonlin; a minimum on an
inner edge of that bracket repeats the search over the whole bounds. Then the states and the wind
from the linear problem at sigma-hat: x(k|k), the filtered estimate of the window (the wind
published at k). var(sigma-hat) = 2 / J''(sigma-hat) (finite differences; 1e6 where J is not
convex, on a bound it still falls towards). The prior of the next window is the one-step
predictor xhat(s+1|s), P(s+1|s) with sigma-hat(k) (as the window KF, 6.41); P(0|-1) is the
stationary covariance at sigma = 1.

While the window fills (k < w - 1) sigma-hat is held at 1; a window without information about
sigma (flat J, no excitation) holds the last sigma-hat. A missing or non-finite measurement row
is left out of the window problem (the KF's skipped row, counted in ``rows_skipped``); the
command is validated by the guard as for every estimator but not used (6.51): u is internal; a
stale stamp is refused; a non-finite output resets the filter.

Beyond the thesis, ``command_row`` adds the controller state read from the command as a third
measurement row, -C_bar x_bar(k) = u_bar(k) + D_bar e(k) (4.2): without it the wind level and
the PI integrator state are not separable (a constant wind change is cancelled by the
integrator at zero steady output), so a start away from the operating point leaves the wind
off (``test/test_sls.py``, ``docs/results.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import scipy.linalg
from hawt_common.config import ConfigError
from hawt_controller.pi import pi_matrices
from hawt_fdi_common.guard import Guard
from scipy.optimize import minimize_scalar

from hawt_fdi_kf.augmented import estimator_series, r_smn
from hawt_fdi_kf.window import WindowShell

INFO_MIN = 1e-6  # J flatter than this (no information about sigma): sigma-hat is held
CURVATURE_STEP = 1e-3  # sigma step of the finite-difference J''
RICCATI_STEPS = 5000  # the fallback of the DARE for P(0|-1)
_isfinite = math.isfinite
_BIG = 1e300  # J of a trial sigma whose filter is not finite (never the minimum)


@dataclass(frozen=True)
class SLSModel:
    """The closed-loop model (6.47)-(6.48) written as A(sigma) = A0 + sigma b c^T and
    C(sigma) = C0 + sigma d c^T, its noise and the search settings."""

    A0: np.ndarray  # (n, n): A(0)
    b: np.ndarray  # (n,): [-B; 0; 0]
    c: np.ndarray  # (n,): [D_bar C2, C_bar, 0], so u_bar = -c^T x
    C0: np.ndarray  # (m, n): C(0)
    d: np.ndarray  # (m,): [0; -D]
    q: np.ndarray  # (n,): diag Q
    r: np.ndarray  # (m,): diag R
    P0: np.ndarray  # P(0|-1): the stationary covariance at sigma = 1
    w: int
    wind_index: int
    sigma_min: float
    sigma_max: float
    width: float  # half-width of the warm-started bracket
    xatol: float
    D_bar: float = 0.0  # the PI's feedthrough (4.2), for the optional command row

    def A(self, sigma: float) -> np.ndarray:
        """The state matrix of (6.47) for this sigma."""
        return self.A0 + sigma * np.outer(self.b, self.c)

    def C(self, sigma: float) -> np.ndarray:
        """The output matrix of (6.48) for this sigma."""
        return self.C0 + sigma * np.outer(self.d, self.c)


def closed_loop_model(
    G0: Any,
    pi: Any,
    Q_plant: np.ndarray,
    Q_c: float,
    Q_vw: float,
    R: np.ndarray,
    w: int,
    bounds: tuple[float, float] = (0.0, 1.2),
    width: float = 0.2,
    xatol: float = 1e-4,
    command_R: float | None = None,
) -> SLSModel:
    """(6.47)-(6.48) from the discrete G0 (inputs [wind, pitch], outputs [dOmega_r, xdd_nd, ...])
    and the discrete PI matrices (4.2); Q_plant is diag Q of G0's states.

    ``command_R`` (beyond the thesis): a third measurement row, the controller state read from
    the command, -C_bar x_bar(k) = u_bar(k) + D_bar y2(k) (4.2) with the measured y2, with
    variance ``command_R``; None: the thesis's (6.51), u internal and unused."""
    na = G0.A.shape[0]
    n, iw, ic = na + 2, na + 1, na
    C2, C1 = G0.C[0], G0.C[1]
    A0 = np.zeros((n, n))
    A0[:na, :na] = G0.A
    A0[:na, iw] = G0.B[:, 0]  # B_h
    A0[ic, :na] = pi.B * C2  # B_bar C2
    A0[ic, ic] = pi.A
    A0[iw, iw] = 1.0
    b = np.zeros(n)
    b[:na] = -G0.B[:, 1]
    c = np.zeros(n)
    c[:na] = pi.D * C2
    c[ic] = pi.C
    m = 2 if command_R is None else 3
    C0 = np.zeros((m, n))
    C0[0, :na] = C2
    C0[1, :na] = C1
    C0[1, iw] = G0.D[1, 0]  # D_h
    d = np.zeros(m)
    d[1] = -G0.D[1, 1]
    if command_R is not None:
        C0[2, ic] = -pi.C
    if G0.D[0, 1] != 0.0 or G0.D[0, 0] != 0.0:
        raise ValueError("the rotor speed has a feedthrough: (4.6)'s D21 = D22 = 0 do not hold")
    q = np.concatenate([np.asarray(Q_plant, dtype=float), [Q_c, Q_vw]])
    r = np.diag(np.asarray(R, dtype=float)).copy()
    if command_R is not None:
        r = np.append(r, command_R)
    P0 = stationary_covariance(A0 + np.outer(b, c), C0 + np.outer(d, c), q, r)
    return SLSModel(A0, b, c, C0, d, q, r, P0, w, iw, bounds[0], bounds[1], width, xatol, pi.D)


def stationary_covariance(
    A: np.ndarray, C: np.ndarray, q: np.ndarray, r: np.ndarray, steps: int = RICCATI_STEPS
) -> np.ndarray:
    """P(k|k-1) of the Riccati recursion at its fixed point: the DARE, or, where its solver
    fails (small Q: a nearly unobservable closed-loop mode), ``steps`` steps of the recursion
    from P = I."""
    try:
        P = scipy.linalg.solve_discrete_are(A.T, C.T, np.diag(q), np.diag(r))
        ok = bool(np.all(np.isfinite(P)) and np.all(np.linalg.eigvalsh(0.5 * (P + P.T)) > 0))
    except (np.linalg.LinAlgError, ValueError):
        ok = False
    if not ok:
        P = np.eye(A.shape[0])
        for _ in range(steps):
            S = C @ P @ C.T + np.diag(r)
            K = np.linalg.solve(S, C @ P).T
            P = A @ (P - K @ C @ P) @ A.T + np.diag(q)
            P = 0.5 * (P + P.T)
    return 0.5 * (P + P.T)


@numba.njit(cache=True)
def _system(wm: tuple, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A(sigma), its transpose and C(sigma) (6.49)-(6.50)."""
    A0, b, c, C0, d = wm[0], wm[1], wm[2], wm[3], wm[4]
    A = A0 + sigma * np.outer(b, c)
    return A, np.ascontiguousarray(A.T), C0 + sigma * np.outer(d, c)


@numba.njit(cache=True)
def _update(
    x: np.ndarray, P: np.ndarray, C: np.ndarray, r: np.ndarray, y: np.ndarray, Ph: np.ndarray
) -> float:
    """Measurement update of (x, P) by the finite rows of y, one row at a time (R is diagonal);
    returns their sum of squared normalised innovations. ``Ph`` is work space (n)."""
    n = x.shape[0]
    J = 0.0
    for i in range(y.shape[0]):
        if not np.isfinite(y[i]):
            continue
        h = C[i]
        for a in range(n):
            Ph[a] = 0.0
        for j in range(n):  # P h = sum_j h_j P[j, :] (P symmetric)
            hj = h[j]
            if hj != 0.0:
                for a in range(n):
                    Ph[a] += hj * P[j, a]
        s = r[i]
        e = y[i]
        for j in range(n):
            s += h[j] * Ph[j]
            e -= h[j] * x[j]
        J += e * e / s
        for a in range(n):
            ka = Ph[a] / s
            x[a] += ka * e
            for bb in range(n):
                P[a, bb] -= ka * Ph[bb]
    return J


@numba.njit(cache=True)
def _predict(
    x: np.ndarray, P: np.ndarray, A: np.ndarray, At: np.ndarray, q: np.ndarray, M: np.ndarray
) -> None:
    """Time update x <- A x, P <- A P A^T + Q (symmetrised); ``M`` is work space (n, n)."""
    n = x.shape[0]
    x[:] = A @ x
    for a in range(n):  # M = A P, row by row
        for bb in range(n):
            M[a, bb] = 0.0
        for j in range(n):
            aj = A[a, j]
            if aj != 0.0:
                for bb in range(n):
                    M[a, bb] += aj * P[j, bb]
    for a in range(n):  # P = M A^T = M At, row by row
        for bb in range(n):
            P[a, bb] = 0.0
        for j in range(n):
            mj = M[a, j]
            for bb in range(n):
                P[a, bb] += mj * At[j, bb]
    for a in range(n):
        P[a, a] += q[a]
        for bb in range(a + 1, n):
            v = 0.5 * (P[a, bb] + P[bb, a])
            P[a, bb] = v
            P[bb, a] = v


@numba.njit(cache=True)
def window_cost(
    wm: tuple,
    prior: np.ndarray,
    Pprior: np.ndarray,
    ybuf: np.ndarray,
    start: int,
    nw: int,
    sigma: float,
    out: np.ndarray,
) -> float:
    """J(sigma) of (6.56) for the window ybuf[start : start + nw] from the prior (x, P).

    The Kalman filter of A(sigma), C(sigma) over the window; J is its sum of squared normalised
    innovations, the residual of (6.54) for this sigma. ``out`` receives x(k|k) (n), the
    variance of its wind element and the innovation y(k) - C x(k|k-1) (m) of the last sample
    (0 for a missing row).
    """
    A, At, C = _system(wm, sigma)
    q, r, iw = wm[5], wm[6], wm[7]
    n, m = A.shape[0], C.shape[0]
    x = prior.copy()
    P = Pprior.copy()
    M = np.empty((n, n))
    Ph = np.empty(n)
    J = 0.0
    for j in range(nw):
        y = ybuf[start + j]
        if j == nw - 1:
            for i in range(m):
                out[n + 1 + i] = y[i] - C[i] @ x if np.isfinite(y[i]) else 0.0
        J += _update(x, P, C, r, y, Ph)
        if j < nw - 1:
            _predict(x, P, A, At, q, M)
    out[:n] = x
    out[n] = P[iw, iw]
    return J if np.isfinite(J) else _BIG


@numba.njit(cache=True)
def slide(wm: tuple, prior: np.ndarray, Pprior: np.ndarray, y: np.ndarray, sigma: float) -> None:
    """The prior of the next window: xhat(s+1|s), P(s+1|s) from sample s with sigma-hat(k)."""
    A, At, C = _system(wm, sigma)
    n = prior.shape[0]
    _update(prior, Pprior, C, wm[6], y, np.empty(n))
    _predict(prior, Pprior, A, At, wm[5], np.empty((n, n)))


class SLSFilter:
    """The window of one SLS estimator: ring buffer, prior, search and outputs."""

    def __init__(self, model: SLSModel) -> None:
        self.model = model
        n, m, w = model.A0.shape[0], model.C0.shape[0], model.w
        self.wm = (model.A0, model.b, model.c, model.C0, model.d, model.q, model.r,
                   model.wind_index)  # fmt: skip
        self.n, self.m = n, m
        self.ybuf = np.zeros((2 * w, m))  # y(j) at j mod w and j mod w + w: one contiguous slice
        self.prior = np.zeros(n)
        self.Pprior = np.zeros((n, n))
        self.out = np.zeros(n + 1 + m)  # x(k|k) (n), var of its wind, innovation (m)
        self._scratch = np.zeros(n + 1 + m)
        self.evaluations = 0
        self._forget()
        self.reset()

    def reset(self) -> None:
        """Back to x(0|-1) = 0, P(0|-1) = P0, sigma-hat 1."""
        self.k = 0
        self.ybuf[:] = 0.0
        self.prior[:] = 0.0
        self.Pprior[:] = self.model.P0
        self.sigma = 1.0
        self.var_sigma = 1.0 / INFO_MIN

    def cost(self, sigma: float, start: int, nw: int) -> float:
        """J(sigma) of the current window; the filter outputs of the smallest J so far (since
        :meth:`_forget`) are kept in :attr:`out` with that sigma in :attr:`best_sigma`."""
        self.evaluations += 1
        scratch = self._scratch
        J = window_cost(self.wm, self.prior, self.Pprior, self.ybuf, start, nw, sigma, scratch)
        if J < self._best:
            self._best, self.best_sigma = J, sigma
            self.out[:] = scratch
        return J

    def _forget(self) -> None:
        self._best, self.best_sigma = math.inf, math.nan

    def _search(self, start: int) -> float:
        """sigma-hat of (6.56): bounded 1-D search around the last sigma-hat (its best point is
        also :attr:`best_sigma`)."""
        md, w = self.model, self.model.w
        lo, hi = md.sigma_min, md.sigma_max
        a, b = max(lo, self.sigma - md.width), min(hi, self.sigma + md.width)
        opts = {"xatol": md.xatol}
        res = minimize_scalar(self.cost, bounds=(a, b), args=(start, w), method="bounded",
                              options=opts)  # fmt: skip
        s = float(res.x)
        edge = 10.0 * md.xatol
        if (s - a < edge and a > lo) or (b - s < edge and b < hi):  # left the bracket
            res = minimize_scalar(self.cost, bounds=(lo, hi), args=(start, w), method="bounded",
                                  options=opts)  # fmt: skip
            s = float(res.x)
        return s

    def step(self, y: np.ndarray) -> int:
        """Sample k: y(k) (deviations, NaN missing) in; sigma-hat, x(k|k) in :attr:`out`.

        Returns the number r of finite rows of y, or -1 - r if sigma-hat is held (window not
        full, or no information about sigma).
        """
        w, k = self.model.w, self.k
        pos = k % w
        self.ybuf[pos] = y
        self.ybuf[pos + w] = y
        nw = min(k + 1, w)
        start = (k + 1 - nw) % w
        rows = int(np.isfinite(y[:2]).sum())  # the measurements (not the command row)
        held = True
        self._forget()
        if nw == w:
            self._search(start)
            s, j0 = self.best_sigma, self._best  # the best point of the search(es)
            h = CURVATURE_STEP
            out = self.out.copy()
            jp, jm = self.cost(s + h, start, w) - j0, self.cost(s - h, start, w) - j0
            self.out[:] = out  # the outputs at sigma-hat, not at sigma-hat +- h
            info = 0.5 * (jp + jm) / (h * h)  # J''/2; not positive on a bound J still falls to
            if max(abs(jp), abs(jm)) > INFO_MIN * h * h and _isfinite(info):  # J not flat
                held = False
                self.sigma = s
                self.var_sigma = 1.0 / info if info > INFO_MIN else 1.0 / INFO_MIN
        if held:
            self.var_sigma = 1.0 / INFO_MIN
            self._forget()
            self.cost(self.sigma, start, nw)
        if nw == w:
            slide(self.wm, self.prior, self.Pprior, self.ybuf[start], self.sigma)
        self.k = k + 1
        return -1 - rows if held else rows


def model_from_config(cfg: dict[str, Any]) -> SLSModel:
    """The SLS model of ``cfg["estimators"]["sls"]`` (MIMO measurements, as in 6.4)."""
    sc = cfg["estimators"]["sls"]
    if not sc["sigma_min"] < sc["sigma_max"]:
        raise ConfigError(
            f"estimators.sls.sigma_min: expected below sigma_max ({sc['sigma_max']!r}), "
            f"found {sc['sigma_min']!r}"
        )
    G0 = estimator_series(cfg)
    n = G0.A.shape[0]
    if len(sc["Q_diag"]) != n:
        raise ConfigError(
            f"estimators.sls.Q_diag: expected {n} positive numbers (one per plant state), "
            f"found {len(sc['Q_diag'])}"
        )
    c = cfg["controller"]
    pi = pi_matrices(c["K_PD"], c["tau_PD"], cfg["sample_time"])
    return closed_loop_model(
        G0,
        pi,
        sc["q"] * np.asarray(sc["Q_diag"], dtype=float),
        sc["Q_c"],
        sc["Q_vw"],
        sc["R_scale"] * r_smn(cfg, "mimo"),
        sc["w"],
        (sc["sigma_min"], sc["sigma_max"]),
        sc["search_width"],
        sc["xatol"],
        sc["command_R"] if sc["command_row"] else None,
    )


@dataclass
class SLSEstimator(WindowShell):
    """The SLS estimator of section 6.4: sigma-hat(k) over the last w samples, the wind x(k|k),
    and the window KF's alarm (:class:`~hawt_fdi_kf.window.WindowShell`). Implausible or missing
    measurement rows are left out of the window problem; the command is checked (and a bad one
    counted) though (6.51) does not use it, except in the optional command row."""

    kind = "sls"
    build_model = staticmethod(model_from_config)

    def __post_init__(self) -> None:
        self.filter = SLSFilter(self.model)
        used = (True, True, self.model.C0.shape[0] == 3)  # (6.51): the command in its row only
        self.guard = Guard(self.guard_settings, self.counters, self.kind, used)
        self.m = 2  # measurement rows (a third, the command row, when configured)
        self._y = np.zeros(self.model.C0.shape[0])
        self.reset()

    def _solve(self, pitch_command: float, u: float) -> int:
        """One SLS step on the window (6.56)."""
        y = self._y
        if len(y) == 3:  # the command row: -C_bar x_bar = u_bar + D_bar e (NaN if either is)
            y[2] = (pitch_command - self.theta_bar) + self.model.D_bar * y[0]
        return self.filter.step(y)  # finite rows r; -1 - r: sigma-hat held

    def _window_outputs(self) -> tuple[float, float, float, float, float, float]:
        """sigma-hat and its variance, the wind state and its variance, the innovations."""
        f = self.filter
        n = f.n
        xw, vw = float(f.out[self.model.wind_index]), float(f.out[n])
        return f.sigma, f.var_sigma, xw, vw, float(f.out[n + 1]), float(f.out[n + 2])
