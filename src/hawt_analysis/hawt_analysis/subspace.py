"""PO-MOESP subspace identification of a SISO discrete system, on numpy/scipy.

The past-output MOESP of Verhaegen (1994), "Identification of the deterministic part of MIMO
state space models given in innovations form from input-output data", Automatica 30(1), in the
form of Verhaegen & Verdult, *Filtering and System Identification* (2007), section 9.6:

1. block Hankel matrices of s rows of the future inputs U_f and outputs Y_f and of the past
   inputs and outputs Z = [U_p; Y_p] (the instruments);
2. the LQ factorization of [U_f; Z; Y_f]; the column space of its block L32 is that of the
   extended observability matrix O_s; its singular values give the order;
3. C = the first block row of O_s, A from the shift invariance O_s[1:] = O_s[:-1] A;
4. B, D and the initial state by linear least squares on the output equation.

The thesis (5.3) used the errors-in-variables variant (EIV-MOESP, Chou & Verhaegen 1997) of the
same family: in the closed loop without excitation both find the deterministic relation between
u and y, which is the (negative inverse) controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from hawt_common.errors import HawtError

RANK_TOL = 1e-9  # singular values below RANK_TOL * the largest are numerical zeros
SEGMENT = 300  # samples per segment of the B, D fit and of the validation (30 s at 0.1 s)


class SubspaceError(HawtError, ValueError):
    """The data cannot give a model (too short, not finite, no excitation)."""


@dataclass(frozen=True)
class DiscreteModel:
    """x(k+1) = A x(k) + B u(k), y(k) = C x(k) + D u(k): SISO, sample time dt [s]."""

    A: np.ndarray  # (n, n)
    B: np.ndarray  # (n, 1)
    C: np.ndarray  # (1, n)
    D: float
    dt: float

    @property
    def n(self) -> int:
        """Model order."""
        return self.A.shape[0]

    def frequency_response(self, w: np.ndarray) -> np.ndarray:
        """G(e^{j w dt}) at the angular frequencies ``w`` [rad/s]."""
        eye = np.eye(self.n)
        return np.array(
            [
                (self.C @ np.linalg.solve(np.exp(1j * wi * self.dt) * eye - self.A, self.B))[0, 0]
                + self.D
                for wi in w
            ]
        )

    def impulse(self, n: int) -> np.ndarray:
        """The first ``n`` Markov parameters D, CB, CAB, ..."""
        out = np.empty(n)
        out[0] = self.D
        x = self.B[:, 0].copy()
        for k in range(1, n):
            out[k] = float(self.C[0] @ x)
            x = self.A @ x
        return out

    def simulate(self, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """The output for input ``u`` from state ``x0`` (default zero)."""
        return (
            self.D * u
            + _state_regressor(self.A, self.C, u) @ self.B[:, 0]
            + (0.0 if x0 is None else _free_response(self.A, self.C, len(u)) @ x0)
        )


@dataclass(frozen=True)
class SubspaceResult:
    """The identified model, the order it has, and the singular values that chose it."""

    model: DiscreteModel
    order_requested: int
    singular_values: np.ndarray
    x0: np.ndarray


def _hankel(x: np.ndarray, start: int, s: int, n_cols: int) -> np.ndarray:
    """Block Hankel matrix of s rows: H[i, j] = x[start + i + j]."""
    idx = start + np.arange(s)[:, None] + np.arange(n_cols)[None, :]
    return x[idx]


def _free_response(A: np.ndarray, C: np.ndarray, n: int) -> np.ndarray:
    """Rows C A^k, k = 0..n-1: the output's dependence on the initial state, shape (n, order)."""
    out = np.empty((n, A.shape[0]))
    r = C[0].copy()
    for k in range(n):
        out[k] = r
        r = r @ A
    return out


def _state_regressor(A: np.ndarray, C: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Rows sum_{j<k} u(j) C A^(k-1-j): the output's dependence on B, shape (len(u), order).

    Column i is the output of the single-input system (A, e_i, C) driven by u; the states of
    all n of them advance together as the columns of one n x n matrix.
    """
    n = A.shape[0]
    out = np.empty((len(u), n))
    X = np.zeros((n, n))
    c = C[0]
    diag = np.diag_indices(n)
    for k, uk in enumerate(u.tolist()):
        out[k] = c @ X
        X = A @ X
        X[diag] += uk
    return out


def po_moesp(
    u: np.ndarray, y: np.ndarray, order: int, dt: float, s: int | None = None
) -> SubspaceResult:
    """PO-MOESP model of ``order`` (capped at the numerical rank) from ``u`` to ``y``.

    ``s`` block rows (default max(2 order, 10)). Raises :class:`SubspaceError` for data that
    cannot identify anything.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise SubspaceError(
            f"u and y: expected two 1-D arrays of one length, found {u.shape}, {y.shape}"
        )
    if not (np.isfinite(u).all() and np.isfinite(y).all()):
        raise SubspaceError("u and y: expected finite samples, found NaN or inf")
    if order < 1:
        raise SubspaceError(f"order: expected a positive integer, found {order}")
    s = s or max(2 * order, 10)
    n_cols = len(u) - 2 * s + 1
    if n_cols < 4 * s:
        raise SubspaceError(f"expected at least {6 * s} samples for order {order}, found {len(u)}")
    if np.ptp(u) == 0.0:
        raise SubspaceError("u is constant: nothing excites the system")
    scale_u, scale_y = float(np.std(u)) or 1.0, float(np.std(y)) or 1.0
    us, ys = u / scale_u, y / scale_y
    M = np.vstack(
        [
            _hankel(us, s, s, n_cols),
            _hankel(us, 0, s, n_cols),
            _hankel(ys, 0, s, n_cols),
            _hankel(ys, s, s, n_cols),
        ]
    )
    R = scipy.linalg.qr(M.T, mode="r", overwrite_a=True)[0]
    L = R[: 4 * s].T
    L32 = L[3 * s :, s : 3 * s]
    U, sv, _ = np.linalg.svd(L32, full_matrices=False)
    rank = int(np.sum(sv > RANK_TOL * sv[0])) if sv[0] > 0 else 0
    n = max(1, min(order, rank, s - 1))
    Os = U[:, :n] * np.sqrt(sv[:n])
    C = Os[:1]
    A = np.linalg.lstsq(Os[:-1], Os[1:], rcond=None)[0]
    B, D, x0 = _fit_bd(A, C, us, ys)
    model = DiscreteModel(A, B * (scale_y / scale_u), C, D * scale_y / scale_u, dt)
    return SubspaceResult(model, order, sv / sv[0] if sv[0] > 0 else sv, x0 * scale_y)


def _segments(x: np.ndarray) -> np.ndarray:
    """``x`` cut into rows of SEGMENT samples (the remainder dropped; one row if shorter)."""
    L = min(SEGMENT, len(x))
    m = len(x) // L
    return x[: m * L].reshape(m, L)


def _fit_bd(
    A: np.ndarray, C: np.ndarray, u: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray]:
    """B and D of y(k) = C A^k x0 + sum C A^(k-1-j) B u(j) + D u(k), least squares.

    The data are cut into segments of SEGMENT samples, each with its own initial state, which
    is projected out: an unstable mode of the model (the turbine without pitch control is
    unstable) cannot then swamp the regression. Returns (B, D, x0 of the first segment).
    """
    n = A.shape[0]
    us, ys = _segments(u), _segments(y)
    F = _free_response(A, C, us.shape[1])
    Q = np.linalg.qr(F)[0]
    rows, rhs = [], []
    for uj, yj in zip(us, ys):
        Phi = np.hstack([_state_regressor(A, C, uj), uj[:, None]])
        rows.append(Phi - Q @ (Q.T @ Phi))
        rhs.append(yj - Q @ (Q.T @ yj))
    Phi, r = np.vstack(rows), np.concatenate(rhs)
    scale = np.linalg.norm(Phi, axis=0)
    scale[scale == 0.0] = 1.0
    theta = np.linalg.lstsq(Phi / scale, r, rcond=None)[0] / scale
    B, D = theta[:n, None], float(theta[-1])
    r0 = ys[0] - _state_regressor(A, C, us[0]) @ B[:, 0] - D * us[0]
    return B, D, np.linalg.lstsq(F, r0, rcond=None)[0]


def segment_vaf(model: DiscreteModel, u: np.ndarray, y: np.ndarray) -> float:
    """VAF [%] of the model's simulation over segments of SEGMENT samples, each from its
    least-squares initial state (a long simulation of an unstable model diverges)."""
    us, ys = _segments(u), _segments(y)
    F = _free_response(model.A, model.C, us.shape[1])
    err = []
    for uj, yj in zip(us, ys):
        r = yj - model.simulate(uj)
        x0 = np.linalg.lstsq(F, r, rcond=None)[0]
        err.append(r - F @ x0)
    return vaf(ys.ravel(), ys.ravel() - np.concatenate(err))


def vaf(y: np.ndarray, y_hat: np.ndarray) -> float:
    """Variance accounted for [%]: (1 - var(y - y_hat) / var(y)) * 100, at most 100."""
    v = float(np.var(y))
    return 100.0 if v == 0.0 else max(-1e6, (1.0 - float(np.var(y - y_hat)) / v) * 100.0)
