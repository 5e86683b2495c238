"""Discrete-time Kalman filter (6.1)-(6.5) of the augmented LTV model (6.14)-(6.15), in numba.

The model (thesis section 6.1, Verhaegen & Verdult's notation)::

    x(k+1) = A(k) x(k) + B u(k) + w(k),   w(k) ~ (0, Q)
    y(k)   = C(k) x(k) + D u(k) + v(k),   v(k) ~ (0, R)

One sample k is the thesis' recursion, one function per step:

* :func:`set_input`: A(k), C(k) from the command u(k) (only the sigma column depends on u), or
  the known-input terms B u(k), D u(k) of the wind-only model;
* :func:`gain`: the innovation covariance S = C P C^T + R and the Kalman gain K;
* :func:`measurement_update`: x(k|k), P(k|k) (Joseph form);
* :func:`time_update`: x(k+1|k), P(k+1|k).

:func:`kf_step` runs them for one sample, on the valid rows of y(k) (finite, NaN marks a
missing row); no valid row, or an innovation covariance S that is not positive definite, leaves a
prediction only. Every function is plain numpy compiled with ``numba.njit``; the pure-Python
originals (``kf_step.py_func`` ...) are the reference the tests compare against.
:class:`AugmentedKalman` holds the arrays of one filter and calls :func:`kf_step` with them.

Example:
    >>> import numpy as np
    >>> from hawt_common.config import load_scenario
    >>> from hawt_fdi_kf.augmented import augment, pieces_for, r_smn
    >>> cfg = load_scenario(None)
    >>> model = augment(pieces_for(cfg).series_d, "mimo", 0.08, r_smn(cfg, "mimo"),
    ...                 with_sigma=True, Psi=2e-4)
    >>> kf = AugmentedKalman(model, watch=(model.sigma_index,))
    >>> kf.step(0.01, [0.001, -0.002])  # rows used in the measurement update
    2
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numba
import numpy as np

from hawt_fdi_kf.augmented import AugmentedModel

NO_SIGMA = -1  # the sigma index of a model without sigma: u(k) enters through B u(k), D u(k)


@numba.njit(cache=True)
def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The product a b of 2-D arrays in plain loops (for the thin m x n products, where a BLAS
    call costs more than the arithmetic; the n x n products use ``@``)."""
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            aik = a[i, k]
            for j in range(b.shape[1]):
                out[i, j] += aik * b[k, j]
    return out


@numba.njit(cache=True)
def set_input(
    A: np.ndarray, C: np.ndarray, b: np.ndarray, d: np.ndarray, s: int, u: float
) -> float:
    """Put the command u(k) into the model; return the input of the known-input terms.

    With sigma as state ``s`` (6.14)-(6.15), A(k) has B u(k) and C(k) has D u(k) in column s
    (written in place) and there is no known input (0 is returned). Without sigma (``s`` < 0,
    (6.10)-(6.11)) the known-input terms are B u(k), D u(k): u is returned. ``b``, ``d`` are the
    input columns B, D.
    """
    if s < 0:
        return u
    for i in range(A.shape[0]):
        A[i, s] = b[i] * u
    A[s, s] = 1.0
    for i in range(C.shape[0]):
        C[i, s] = d[i] * u
    return 0.0


@numba.njit(cache=True)
def cholesky(S: np.ndarray) -> tuple[np.ndarray, bool]:
    """The lower factor L of S = L L^T, and whether S is positive definite."""
    m = S.shape[0]
    L = np.zeros_like(S)
    for j in range(m):
        djj = S[j, j]
        for k in range(j):
            djj -= L[j, k] * L[j, k]
        if not djj > 0.0:  # also False for NaN
            return L, False
        L[j, j] = math.sqrt(djj)
        for i in range(j + 1, m):
            lij = S[i, j]
            for k in range(j):
                lij -= L[i, k] * L[j, k]
            L[i, j] = lij / L[j, j]
    return L, True


@numba.njit(cache=True)
def cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with L L^T X = B, by forward and back substitution (B: m x n, overwritten)."""
    m = L.shape[0]
    for i in range(m):  # L Z = B
        for k in range(i):
            B[i] -= L[i, k] * B[k]
        B[i] /= L[i, i]
    for i in range(m - 1, -1, -1):  # L^T X = Z
        for k in range(i + 1, m):
            B[i] -= L[k, i] * B[k]
        B[i] /= L[i, i]
    return B


@numba.njit(cache=True)
def gain(
    P: np.ndarray, C: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Kalman gain (6.1): K = P C^T S^-1 with S = C P C^T + R; returns (K, S, L, ok), L the
    Cholesky factor of S.

    S is factorized by Cholesky and K^T = S^-1 C P solved from the factor (no inverse); ``ok``
    is False if S is not positive definite (K is then not a gain: the caller skips the update).
    """
    CP = dot(C, P)  # = (P C^T)^T, P symmetric
    S = dot(CP, C.T)
    m = S.shape[0]
    for i in range(m):
        for j in range(i + 1):
            S[i, j] = S[j, i] = 0.5 * (S[i, j] + S[j, i]) + R[i, j]
    L, ok = cholesky(S)
    if not ok:
        return CP.T.copy(), S, L, False
    return cho_solve(L, CP).T.copy(), S, L, True


@numba.njit(cache=True)
def measurement_update(
    x: np.ndarray, P: np.ndarray, K: np.ndarray, S: np.ndarray, C: np.ndarray, nu: np.ndarray
) -> None:
    """x(k|k) = x(k|k-1) + K nu (6.2) and P(k|k) (6.3) in place; nu = y - D u - C x(k|k-1).

    P(k|k) is the Joseph form of (6.3), valid for any gain K (for the optimal one it equals
    (I - K C) P), with S = C P C^T + R::

        (I - K C) P (I - K C)^T + K R K^T = P - K (P C^T)^T - (P C^T) K^T + K S K^T
                                          = P + G K^T + K G^T,   G = K S / 2 - P C^T,

    the same matrix in O(n^2 m) instead of O(n^3), written exactly symmetric.
    """
    n, m = K.shape
    G = np.empty((n, m))
    for i in range(n):
        for r in range(m):
            x[i] += K[i, r] * nu[r]
            gir = 0.0
            for q in range(m):
                gir += 0.5 * K[i, q] * S[q, r]
            for j in range(n):
                gir -= P[i, j] * C[r, j]
            G[i, r] = gir
    for i in range(n):
        for j in range(i + 1):
            pij = P[i, j]
            for r in range(m):
                pij += G[i, r] * K[j, r] + K[i, r] * G[j, r]
            P[i, j] = P[j, i] = pij


@numba.njit(cache=True)
def time_update(
    x: np.ndarray, P: np.ndarray, A: np.ndarray, Q: np.ndarray, b: np.ndarray, u: float
) -> None:
    """x(k+1|k) = A x(k|k) + B u (6.4) and P(k+1|k) = A P(k|k) A^T + Q (6.5), in place.

    A P A^T is evaluated as A (A P)^T (P is symmetric) and symmetrized against rounding.
    """
    n = P.shape[0]
    Ax = b * u
    for i in range(n):
        for j in range(n):
            Ax[i] += A[i, j] * x[j]
    x[:] = Ax
    APAt = A @ (A @ P).T
    for i in range(n):
        for j in range(i + 1):
            P[i, j] = P[j, i] = 0.5 * (APAt[i, j] + APAt[j, i]) + Q[i, j]


@numba.njit(cache=True)
def normalized_innovation_squared(L: np.ndarray, nu: np.ndarray) -> float:
    """nu' S^-1 nu = |L^-1 nu|^2 for S = L L^T (the chi-square statistic of the gate)."""
    m = nu.shape[0]
    z = np.empty(m)
    nis = 0.0
    for i in range(m):
        zi = nu[i]
        for k in range(i):
            zi -= L[i, k] * z[k]
        z[i] = zi / L[i, i]
        nis += z[i] * z[i]
    return nis


@numba.njit(cache=True)
def kf_step(
    x: np.ndarray,
    P: np.ndarray,
    A: np.ndarray,
    C: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    b: np.ndarray,
    d: np.ndarray,
    s: int,
    watch: np.ndarray,
    out: np.ndarray,
    y: np.ndarray,
    u: float,
    gate: float = np.inf,
) -> int:
    """One sample k: :func:`set_input`, :func:`gain` and :func:`measurement_update` with the
    finite rows of y(k) (NaN: a missing row), :func:`time_update`.

    ``x``, ``P`` hold x(k|k-1), P(k|k-1) on entry and x(k+1|k), P(k+1|k) on return. ``out`` (length
    m + 4 len(watch) [+ 1]) receives the innovation nu(k) (zero in the rows not used), then for each
    state i in ``watch``: x_i(k|k), P_ii(k|k), x_i(k|k) - x_i(k|k-1) and its variance
    K_i S K_i^T, then (if it has room) nu' S^-1 nu (0: not computed). Returns the rows used
    (> 0), 0 if no row of y(k) is finite, or minus the finite rows if S is not positive definite
    or nu' S^-1 nu > ``gate`` (the chi-square gate); the last two are a prediction only.
    """
    ub = set_input(A, C, b, d, s, u)
    m = y.shape[0]
    rows = np.flatnonzero(np.isfinite(y))
    status = rows.shape[0]
    out[:] = 0.0
    has_nis = out.shape[0] > m + 4 * watch.shape[0]
    for j in range(watch.shape[0]):
        out[m + 4 * j], out[m + 4 * j + 1] = x[watch[j]], P[watch[j], watch[j]]
    if status > 0:
        Cr, Rr = (C, R) if status == m else (C[rows], R[rows][:, rows].copy())
        K, S, L, ok = gain(P, Cr, Rr)
        nu = np.empty(status)  # y - D u - C x(k|k-1)
        nis = 0.0
        if ok:
            for r in range(status):
                nu[r] = y[rows[r]] - d[rows[r]] * ub
                for j in range(x.shape[0]):
                    nu[r] -= Cr[r, j] * x[j]
            nis = normalized_innovation_squared(L, nu)
            out[-1] = nis if has_nis else out[-1]
        if ok and not nis > gate:
            measurement_update(x, P, K, S, Cr, nu)
            for j in range(watch.shape[0]):
                i, o = watch[j], m + 4 * j
                out[o], out[o + 1] = x[i], P[i, i]
                for r in range(status):  # the increment K_i nu and K_i S K_i^T
                    out[o + 2] += K[i, r] * nu[r]
                    for q in range(status):
                        out[o + 3] += K[i, r] * S[r, q] * K[i, q]
            out[rows] = nu
        else:
            status = -status
    time_update(x, P, A, Q, b, ub)
    return status


class AugmentedKalman:
    """The arrays of one filter of an :class:`AugmentedModel` and :func:`kf_step` bound to them.

    ``x``, ``P`` hold x(k|k-1), P(k|k-1) between steps; ``A``, ``C`` hold A(k), C(k) of the last
    step; ``out`` the outputs of :func:`kf_step` (views: ``innovation`` and ``post``, one row
    (x_i(k|k), P_ii(k|k), increment, its variance) per state in ``watch``). For the least cost per
    sample write y(k) into ``y`` (deviations, NaN for a missing row) and call :attr:`step_u` with
    u(k) alone: ``status = kf.step_u(u)``.
    """

    def __init__(
        self,
        model: AugmentedModel,
        x0: np.ndarray | None = None,
        P0: np.ndarray | None = None,
        watch: Sequence[int] = (),
    ) -> None:
        n, m = model.n, model.C.shape[0]
        self.model = model
        self.x0 = np.zeros(n) if x0 is None else np.array(x0, dtype=float).reshape(n)
        self.P0 = np.eye(n) if P0 is None else np.array(P0, dtype=float).reshape(n, n)
        self.x, self.P = self.x0.copy(), self.P0.copy()
        self.A, self.C = np.array(model.A, dtype=float), np.array(model.C, dtype=float)
        self.Q, self.R = np.array(model.Q, dtype=float), np.array(model.R, dtype=float)
        # the u(k) columns: into A(k), C(k) (sigma model) or the known-input terms B u, D u
        self.s = model.sigma_index if model.has_sigma else NO_SIGMA
        self.b = np.array((model.Bu if model.has_sigma else model.B)[:, 0], dtype=float)
        self.d = np.array((model.Du if model.has_sigma else model.D)[:, 0], dtype=float)
        self.watch = np.array(watch, dtype=np.int64)
        # ..., then nu' S^-1 nu of the last step (0: none)
        self.out = np.zeros(m + 4 * len(self.watch) + 1)
        self.innovation = self.out[:m]
        self.post = self.out[m:-1].reshape(-1, 4)
        self.y = np.zeros(m)
        self.step_u = functools.partial(kf_step, *self.arrays())

    def arrays(self) -> tuple:
        """The arguments of :func:`kf_step` before u(k), as held by this filter."""
        return (self.x, self.P, self.A, self.C, self.Q, self.R, self.b, self.d, self.s,
                self.watch, self.out, self.y)  # fmt: skip

    def step(self, u: float, y: Sequence[float], mask: Sequence[bool] | None = None) -> int:
        """One sample with y(k) (deviations; rows outside ``mask`` or non-finite are skipped) and
        u(k); returns the status of :func:`kf_step` (> 0: rows used; 0: no valid row; < 0: the
        update was rejected, S not positive definite)."""
        self.y[:] = y
        if mask is not None:
            self.y[~np.asarray(mask, dtype=bool)] = np.nan
        return self.step_u(float(u))

    def reset(self) -> None:
        """Back to x0, P0 (in place, so :attr:`step_u` stays bound to the arrays)."""
        self.x[:] = self.x0
        self.P[:] = self.P0
