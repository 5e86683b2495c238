"""Interacting multiple-model estimator over a bank of linear Kalman filters (thesis table 7.1).

One cycle (Zhang & Rong Li, with the D-term correction of section 7.3), for the N models
x(k+1) = A_j x(k) + B_j u(k) + w_j, y(k) = C_j x(k) + D_j u(k) + v_j:

1. mixing (:func:`mixing`): predicted mode probabilities, mixing probabilities, mixed estimates
   and mixed covariances (with the spread of the means);
2. model-conditional filtering: prediction (:func:`prediction`), then the update with residual,
   residual covariance, gain and Joseph-form covariance (:func:`measurement_update`);
3. mode probabilities from the likelihoods (:func:`mode_probabilities`);
4. combination (:func:`combination`).

The likelihood's normalisation |2 pi S| (table 7.1): section 7.3 says that for the 2 x 2
residual covariance "the matrix norm must be used", so ``likelihood="norm"`` (the estimators'
default, the thesis) takes log ||2 pi S||_2 = log(2 pi lambda_max(S)), and
``likelihood="determinant"`` (Bar-Shalom's Gaussian density; the default of :class:`IMM`, as
filterpy) log det(2 pi S). With one measurement row they are the same. They differ when every mode
fits the data far inside R (noise-free 7.4: nu' S^-1 nu << m): the improbable mode, re-mixed from
the probable one each step, carries the spread of the two estimates in its mixed covariance, which
raises the small eigenvalue of its S; with the determinant that costs it more than its smaller
residual gains and it never wins (docs/results.md, finding 2). The largest eigenvalue (the wind
direction) is the same for every mode, so with the norm the residuals decide.

Numerical safeguards, because the wind-turbine model is badly scaled and runs for days:

* likelihoods are kept as logarithms, log L_j = -1/2 (nu' S^-1 nu + log |2 pi S|), and
  normalized with log-sum-exp, so they can never all underflow to zero (the textbook 0/0 that
  turns the probabilities into NaN);
* every probability is floored (``prob_floor``) and renormalized, so a mode can always come back;
* S is never inverted: a Cholesky factor gives the solves and log det S, and a residual
  covariance that is not numerically positive definite rejects the mode;
* the covariance update is the Joseph form, symmetrized;
* a mode whose update is not finite keeps its prediction for that sample (counted in ``counters``);
  when every mode is rejected the probabilities stay the predicted ones;
* NaN measurement rows are skipped with a validity mask; with no valid row the cycle is a pure
  prediction and the probabilities only see the transition matrix.

Speed: the per-mode steps are plain code over stacked (N, n, n) arrays, compiled with
``numba.njit(cache=True)``; a cycle is ONE call from Python (:func:`imm_cycle`). The same
functions run uncompiled through ``.py_func`` (the reference the tests compare against).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from hawt_common.errors import HawtError

LOG_2PI = math.log(2.0 * math.pi)
MIN_PROBABILITY = 1e-300  # lower bound of a predicted mode probability (it divides)
LIKELIHOODS = ("norm", "determinant")  # log |2 pi S|: the thesis's matrix 2-norm, or det (module)

jit = numba.njit(cache=True)


class IMMError(HawtError, ValueError):
    """An IMM estimator cannot be built from the given models or parameters."""


# ---------------------------------------------------------------------- the cycle, per mode
@jit
def mixing(
    Pi: np.ndarray, mu: np.ndarray, X: np.ndarray, P: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Table 7.1, step 1: mixing of the estimates, for every mode j.

    Predicted mode probability mu_j(k+1|k) = sum_i pi_ij mu_i(k); mixing probability
    mu_i|j = pi_ij mu_i(k) / mu_j(k+1|k); mixed estimate x0_j = sum_i mu_i|j x_i; mixed covariance
    P0_j = sum_i mu_i|j (P_i + (x_i - x0_j)(x_i - x0_j)'). Returns (mu(k+1|k), x0, P0).
    """
    N, n = X.shape
    mu_pred = np.maximum(Pi.T @ mu, MIN_PROBABILITY)
    x0 = np.zeros((N, n))
    P0 = np.zeros((N, n, n))
    for j in range(N):
        for i in range(N):
            x0[j] += Pi[i, j] * mu[i] / mu_pred[j] * X[i]
        for i in range(N):
            mu_ij = Pi[i, j] * mu[i] / mu_pred[j]
            spread = X[i] - x0[j]
            for a in range(n):
                for b in range(n):
                    P0[j, a, b] += mu_ij * (P[i, a, b] + spread[a] * spread[b])
    return mu_pred, x0, P0


@jit
def prediction(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, x0: np.ndarray, P0: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Table 7.1, step 2: predicted state A x0 + B u(k) and covariance A P0 A' + Q, symmetrized."""
    x = A @ x0 + B @ u
    P = A @ P0 @ A.T + Q
    return x, 0.5 * (P + P.T)


@jit
def cholesky(S: np.ndarray) -> tuple[np.ndarray, bool]:
    """Lower-triangular L with L L' = S, and whether S is numerically positive definite."""
    m = S.shape[0]
    L = np.zeros((m, m))
    for i in range(m):
        for k in range(i + 1):
            s = S[i, k]
            for q in range(k):
                s -= L[i, q] * L[k, q]
            if i == k:
                if not s > 0.0:
                    return L, False
                L[i, i] = math.sqrt(s)
            else:
                L[i, k] = s / L[k, k]
    return L, True


@jit
def forward_substitution(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """L^-1 b for a lower-triangular L and an m x k right-hand side b."""
    m, k = b.shape
    z = np.empty((m, k))
    for c in range(k):
        for i in range(m):
            s = b[i, c]
            for q in range(i):
                s -= L[i, q] * z[q, c]
            z[i, c] = s / L[i, i]
    return z


@jit
def backward_substitution(L: np.ndarray, z: np.ndarray) -> np.ndarray:
    """L'^-1 z for a lower-triangular L and an m x k right-hand side z."""
    m, k = z.shape
    w = np.empty((m, k))
    for c in range(k):
        for i in range(m - 1, -1, -1):
            s = z[i, c]
            for q in range(i + 1, m):
                s -= L[q, i] * w[q, c]
            w[i, c] = s / L[i, i]
    return w


@jit
def largest_eigenvalue(S: np.ndarray) -> float:
    """lambda_max of a symmetric S, = ||S||_2 for S positive definite (closed form up to 2 x 2)."""
    m = S.shape[0]
    if m == 1:
        return S[0, 0]
    if m == 2:
        half_trace, half_diff = 0.5 * (S[0, 0] + S[1, 1]), 0.5 * (S[0, 0] - S[1, 1])
        return half_trace + math.sqrt(half_diff * half_diff + S[0, 1] * S[1, 0])
    return np.max(np.linalg.eigvalsh(S))


@jit
def measurement_update(
    C: np.ndarray,
    D: np.ndarray,
    R: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    norm_likelihood: bool,
) -> tuple[np.ndarray, np.ndarray, float, bool, float]:
    """Table 7.1, step 2 (update) and step 3 (likelihood) of one mode on the rows in C, D, R, y.

    Residual nu = y(k+1) - C x - D u(k+1), residual covariance S = C P C' + R = L L' (Cholesky),
    gain K = P C' S^-1, updated state x + K nu and covariance in the Joseph form
    (I - K C) P (I - K C)' + K R K', symmetrized; evaluated as T + (K R - T C') K' with
    T = P - K C P, which needs no n x n x n product. Log-likelihood
    log L = -1/2 (nu' S^-1 nu + log |2 pi S|), with nu' S^-1 nu = |L^-1 nu|^2 and log |2 pi S| =
    log(2 pi lambda_max(S)) (``norm_likelihood``, the thesis's matrix norm) or
    log det S + m log 2 pi = 2 sum log L_ii + m log 2 pi (the determinant). Returns
    (x, P, log L, accepted, nu' S^-1 nu): a mode whose S is not positive definite or whose result
    is not finite returns its prediction and log L = -inf (and nu' S^-1 nu = inf).
    """
    m = C.shape[0]
    nu = y - C @ x - D @ u
    PCt = P @ C.T
    S = C @ PCt + R
    L, positive = cholesky(S)
    if not positive:
        return x, P, -np.inf, False, np.inf
    K = backward_substitution(L, forward_substitution(L, PCt.T)).T
    whitened = forward_substitution(L, nu.reshape((m, 1)))
    if norm_likelihood:
        log_norm = LOG_2PI + math.log(largest_eigenvalue(S))
    else:
        log_norm = 2.0 * np.sum(np.log(np.diag(L))) + m * LOG_2PI
    nis = np.sum(whitened**2)
    log_likelihood = -0.5 * (nis + log_norm)
    x_new = x + K @ nu
    T = P - K @ PCt.T
    P_new = T + (K @ R - T @ C.T) @ K.T
    P_new = 0.5 * (P_new + P_new.T)
    if not math.isfinite(log_likelihood + np.sum(x_new) + np.sum(P_new)):  # NaN/inf anywhere
        return x, P, -np.inf, False, np.inf
    return x_new, P_new, log_likelihood, True, nis


@jit
def mode_probabilities(
    mu_pred: np.ndarray, log_likelihood: np.ndarray, prob_floor: float
) -> np.ndarray:
    """Table 7.1, step 3: mu_j = mu_j(k+1|k) L_j / sum_i mu_i(k+1|k) L_i, in the log domain.

    log-sum-exp: the largest log(mu_j(k+1|k) L_j) is subtracted before the exponential; then every
    probability is raised to at least ``prob_floor`` and the set renormalized.
    """
    log_weight = np.log(mu_pred) + log_likelihood
    weight = np.exp(log_weight - np.max(log_weight))
    mu = weight / np.sum(weight)
    if np.min(mu) < prob_floor:
        mu = np.maximum(mu, prob_floor)
        mu = mu / np.sum(mu)
    return mu


@jit
def combination(mu: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Table 7.1, step 4: the overall state sum_j mu_j x_j."""
    return mu @ X


# ---------------------------------------------------------------------- the cycle, all modes
@jit
def imm_predict(model: tuple, state: tuple, u: np.ndarray) -> None:
    """Step 1 and the prediction of step 2 for every mode, in place: afterwards ``state`` holds
    x_j(k+1|k), P_j(k+1|k), mu_j(k+1|k) and their combination."""
    Pi, A, B, _C, _D, Q, _R = model
    mu, X, P, x, _log_likelihood = state
    mu_pred, x0, P0 = mixing(Pi, mu, X, P)
    for j in range(X.shape[0]):
        X[j], P[j] = prediction(A[j], B[j], Q[j], x0[j], P0[j], u)
    mu[:] = mu_pred
    x[:] = combination(mu, X)


@jit
def imm_update(
    model: tuple,
    state: tuple,
    y: np.ndarray,
    u: np.ndarray,
    valid: np.ndarray,
    prob_floor: float,
    gates: np.ndarray,
    norm_likelihood: bool,
) -> tuple[int, int, float]:
    """The update of step 2 on the rows of y that are finite and ``valid``, steps 3 and 4, in place.

    Returns (the number of rows used, the number of rejected modes, the smallest nu' S^-1 nu of
    the modes). Without a usable row nothing is updated (NaN for the last); when every mode is
    rejected, mu stays mu(k+1|k). The chi-square gate: when every mode's nu' S^-1 nu exceeds
    ``gates[rows used]``, the sample is an outlier for the whole bank and nothing is updated
    either (returns (rows used, -1, ...)).
    """
    _Pi, _A, _B, C, D, _Q, R = model
    mu, X, P, x, log_likelihood = state
    rows = np.flatnonzero(valid & np.isfinite(y))
    N, m = C.shape[0], C.shape[1]
    if rows.size == 0:
        return 0, 0, np.nan
    rejected = 0
    Xn, Pn, lln = X.copy(), P.copy(), log_likelihood.copy()
    nis_min = np.inf
    for j in range(N):
        if rows.size == m:
            Cj, Dj, Rj = C[j], D[j], R[j]
        else:
            Cj, Dj, Rj = C[j][rows], D[j][rows], R[j][rows][:, rows]
        Xn[j], Pn[j], lln[j], accepted, nis = measurement_update(
            Cj, Dj, Rj, X[j], P[j], y[rows], u, norm_likelihood
        )
        nis_min = min(nis_min, nis)
        rejected += 0 if accepted else 1
    if rejected < N and nis_min > gates[rows.size]:
        x[:] = combination(mu, X)
        return rows.size, -1, nis_min
    X[:], P[:], log_likelihood[:] = Xn, Pn, lln
    if rejected < N:
        mu[:] = mode_probabilities(mu, log_likelihood, prob_floor)
    x[:] = combination(mu, X)
    return rows.size, rejected, nis_min


@jit
def imm_cycle(
    model: tuple,
    state: tuple,
    u_prev: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    valid: np.ndarray,
    prob_floor: float,
    gates: np.ndarray,
    norm_likelihood: bool,
) -> tuple[int, int, float]:
    """One cycle of table 7.1: predict with u(k), update with y(k+1) and u(k+1) (D-term).

    Returns (rows used, rejected modes, smallest NIS) as :func:`imm_update`; no row: a
    prediction-only cycle.
    """
    imm_predict(model, state, u_prev)
    return imm_update(model, state, y, u, valid, prob_floor, gates, norm_likelihood)


# ---------------------------------------------------------------------- construction
def transition_matrix(
    n_modes: int, pi11: float | None = None, transition: Any = None
) -> np.ndarray:
    """Mode transition matrix (7.3): the full matrix when given, else symmetric from pi11 (7.4.2).

    Symmetric: pi_jj = pi11 on the diagonal and (1 - pi11)/(N - 1) off the diagonal.
    Rows must sum to 1 (7.4) and entries must lie in [0, 1].
    """
    if n_modes < 2:
        raise IMMError(f"an IMM needs at least 2 modes, found {n_modes}")
    if transition is not None:
        try:
            Pi = np.array(transition, dtype=float)
        except (TypeError, ValueError) as exc:
            raise IMMError(
                f"transition matrix: expected an {n_modes}x{n_modes} array of numbers ({exc})"
            ) from None
        if Pi.shape != (n_modes, n_modes):
            raise IMMError(
                f"transition matrix: expected shape ({n_modes}, {n_modes}) for {n_modes} modes, "
                f"found {Pi.shape}"
            )
    else:
        if pi11 is None:
            raise IMMError("give either pi11 or a full transition matrix")
        pi11 = float(pi11)
        if not (0.0 <= pi11 <= 1.0):
            raise IMMError(f"pi11 must be a probability in [0, 1], found {pi11!r}")
        Pi = np.full((n_modes, n_modes), (1.0 - pi11) / (n_modes - 1))
        np.fill_diagonal(Pi, pi11)
    if not np.all(np.isfinite(Pi)) or Pi.min() < 0.0 or Pi.max() > 1.0:
        raise IMMError(
            f"transition matrix is not stochastic: entries must lie in [0, 1], found {Pi.tolist()}"
        )
    rows = Pi.sum(axis=1)
    if np.max(np.abs(rows - 1.0)) > 1e-9:
        raise IMMError(
            "transition matrix is not stochastic: every row must sum to 1, "
            f"row sums are {rows.tolist()}"
        )
    return Pi / rows[:, None]


def check_probability(name: str, value: float) -> float:
    """A probability threshold strictly inside (0, 1)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise IMMError(f"{name}: expected a probability in (0, 1), found {value!r}") from None
    if not (0.0 < v < 1.0):
        raise IMMError(f"{name}: expected a probability in (0, 1), found {value!r}")
    return v


def _matrix(a: Any, name: str, j: int) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise IMMError(f"model {j}: {name} must be a matrix, found shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise IMMError(f"model {j}: {name} has non-finite entries")
    return arr


def stacked_models(models: Sequence[Any]) -> dict[str, np.ndarray]:
    """The matrices A, B, C, D, Q, R of every model, checked and stacked to (N, ., .) arrays."""
    if len(models) < 2:
        raise IMMError(f"an IMM needs at least 2 models, found {len(models)}")
    mats = []
    for j, m in enumerate(models):
        try:
            mats.append({k: _matrix(getattr(m, k), k, j) for k in ("A", "B", "C", "D", "Q", "R")})
        except AttributeError as exc:
            raise IMMError(f"model {j}: expected attributes A, B, C, D, Q, R ({exc})") from None
    dims = [d["A"].shape for d in mats]
    if any(s[0] != s[1] for s in dims):
        raise IMMError(f"every A must be square, found shapes {dims}")
    if len({s[0] for s in dims}) > 1:
        raise IMMError(
            f"all models must have the same state dimension, found {[s[0] for s in dims]}"
        )
    n, m_out, p_in = dims[0][0], mats[0]["C"].shape[0], mats[0]["B"].shape[1]
    want = {"B": (n, p_in), "C": (m_out, n), "D": (m_out, p_in), "Q": (n, n), "R": (m_out, m_out)}
    for j, d in enumerate(mats):
        for k, shape in want.items():
            if d[k].shape != shape:
                raise IMMError(
                    f"model {j}: {k} has shape {d[k].shape}, expected {shape} "
                    f"(n={n}, outputs={m_out}, inputs={p_in})"
                )
        if np.min(np.linalg.eigvalsh(0.5 * (d["R"] + d["R"].T))) <= 0.0:
            raise IMMError(f"model {j}: R must be symmetric positive definite")
    st = {k: np.ascontiguousarray(np.stack([d[k] for d in mats])) for k in mats[0]}
    for k in ("Q", "R"):
        st[k] = np.ascontiguousarray(0.5 * (st[k] + st[k].transpose(0, 2, 1)))
    return st


# ---------------------------------------------------------------------- the estimator
class IMM:
    """IMM over N >= 2 linear models x+ = A x + B u + w, y = C x + D u + v of one state dimension.

    ``models``: objects with attributes A, B, C, D, Q, R (e.g. :class:`AugmentedModel`).
    :meth:`step` runs a full cycle (one compiled call), :meth:`predict` / :meth:`update` its
    halves. After :meth:`predict` the mode states are the predictions and ``mu`` is
    mu(k+1|k); an :meth:`update` without a preceding prediction updates the current states with
    the current ``mu`` as the prior.
    """

    def __init__(
        self,
        models: Sequence[Any],
        *,
        prob_floor: float,
        pi11: float | None = None,
        transition: Any = None,
        mu0: Sequence[float] | None = None,
        x0: Any = None,
        P0: Any = None,
        likelihood: str = "determinant",
    ) -> None:
        st = stacked_models(models)
        if likelihood not in LIKELIHOODS:
            raise IMMError(f"likelihood: expected one of {list(LIKELIHOODS)}, found {likelihood!r}")
        self.likelihood = likelihood
        self.norm_likelihood = likelihood == "norm"  # |2 pi S| as the matrix 2-norm (7.3)
        self.N, self.m, self.n = st["C"].shape
        self.p = st["B"].shape[2]
        self.Pi = transition_matrix(self.N, pi11, transition)
        floor = float(prob_floor)
        if not (0.0 <= floor < 1.0 / self.N):
            raise IMMError(
                f"prob_floor must lie in [0, 1/N) = [0, {1.0 / self.N:.3g}), found {prob_floor!r}"
            )
        self.prob_floor = floor
        self.model = (self.Pi, st["A"], st["B"], st["C"], st["D"], st["Q"], st["R"])
        self.mu = np.empty(self.N)  # mode probabilities mu_j
        self.X = np.empty((self.N, self.n))  # mode states x_j
        self.P = np.empty((self.N, self.n, self.n))  # mode covariances P_j
        self.x = np.empty(self.n)  # combined state
        self.log_likelihood = np.zeros(self.N)  # log L_j of the last update (-inf: rejected)
        self.state = (self.mu, self.X, self.P, self.x, self.log_likelihood)
        self._u_prev, self._u = np.zeros(self.p), np.zeros(self.p)
        self._all_rows = np.ones(self.m, dtype=bool)
        # chi-square gate thresholds by the number of rows used (inf: no gate)
        self.gates = np.full(self.m + 1, np.inf)
        self.last_rows, self.last_nis = 0, math.nan  # of the last update: rows used, least NIS
        self.counters = dict.fromkeys(
            (
                "predictions",
                "updates",
                "prediction_only",
                "rows_skipped",
                "mode_update_rejected",
                "probability_update_skipped",
                "gated",
            ),
            0,
        )
        self.reset(mu0, x0, P0)

    def reset(self, mu0: Sequence[float] | None = None, x0: Any = None, P0: Any = None) -> None:
        """(Re)initialize the probabilities (floored), the mode states and covariances."""
        N, n = self.N, self.n
        mu = np.full(N, 1.0 / N) if mu0 is None else np.asarray(mu0, dtype=float).reshape(-1)
        if mu.shape != (N,) or not np.all(np.isfinite(mu)) or mu.min() < 0.0 or mu.sum() <= 0.0:
            raise IMMError(f"mu0: expected {N} non-negative probabilities, found {mu0!r}")
        mu = np.maximum(mu / mu.sum(), self.prob_floor)
        x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x.shape != (n,):
            raise IMMError(f"x0: expected {n} values, found shape {x.shape}")
        P = np.eye(n) if P0 is None else np.asarray(P0, dtype=float)
        if P.shape != (n, n) or not np.all(np.isfinite(P)):
            raise IMMError(f"P0: expected a finite {n}x{n} matrix, found shape {P.shape}")
        self.mu[:] = mu / mu.sum()
        self.X[:] = x
        self.P[:] = 0.5 * (P + P.T)
        self.x[:] = x
        self.log_likelihood[:] = 0.0

    # ------------------------------------------------------------------ the cycle
    def _input(self, buffer: np.ndarray, u: Any) -> np.ndarray:
        if isinstance(u, np.ndarray) and u.shape == buffer.shape and u.dtype == np.float64:
            return u
        buffer[:] = u
        return buffer

    def _mask(self, valid: Any) -> np.ndarray:
        if valid is None:
            return self._all_rows
        return np.asarray(valid, dtype=bool).reshape(-1)

    def _count(self, result: tuple[int, int, float]) -> None:
        """Counters after an update (rows used, modes rejected, least NIS: :func:`imm_update`)."""
        n_rows, rejected, self.last_nis = result
        self.last_rows = n_rows
        c = self.counters
        if n_rows == 0:
            c["prediction_only"] += 1
            return
        if rejected < 0:  # gated: the sample is an outlier for every mode
            c["gated"] += 1
            return
        c["rows_skipped"] += self.m - n_rows
        c["mode_update_rejected"] += rejected
        if rejected == self.N:
            c["probability_update_skipped"] += 1
        else:
            c["updates"] += 1

    def predict(self, u: Any = 0.0) -> None:
        """Mixing and model-conditional prediction with the known input u(k) (:func:`imm_predict`).

        Afterwards X, P hold x_j(k+1|k), P_j(k+1|k) and mu = mu(k+1|k), which is also the result
        of a cycle without any valid measurement.
        """
        imm_predict(self.model, self.state, self._input(self._u_prev, u))
        self.counters["predictions"] += 1

    def update(self, y: Any, u: Any = 0.0, valid: Any = None) -> np.ndarray:
        """Measurement update with y(k+1), the D-term from u(k+1), probabilities and combination.

        ``valid``: boolean mask of usable rows (default: all; NaN rows are always skipped). With
        no usable row nothing is updated (prediction only). Returns the mode probabilities.
        """
        y = np.asarray(y, dtype=float).reshape(-1)
        u = self._input(self._u, u)
        self._count(
            imm_update(
                self.model,
                self.state,
                y,
                u,
                self._mask(valid),
                self.prob_floor,
                self.gates,
                self.norm_likelihood,
            )
        )
        return self.mu

    def step(self, u_prev: Any, y: Any, u: Any, valid: Any = None) -> np.ndarray:
        """One cycle of table 7.1 in one compiled call (:func:`imm_cycle`): predict with
        u_prev = u(k), update with y(k+1) and u = u(k+1). Returns the mode probabilities."""
        y = np.asarray(y, dtype=float).reshape(-1)
        u_prev, u = self._input(self._u_prev, u_prev), self._input(self._u, u)
        result = imm_cycle(
            self.model,
            self.state,
            u_prev,
            y,
            u,
            self._mask(valid),
            self.prob_floor,
            self.gates,
            self.norm_likelihood,
        )
        self.counters["predictions"] += 1
        self._count(result)
        return self.mu

    # ------------------------------------------------------------------ results
    @property
    def covariance(self) -> np.ndarray:
        """Combined covariance sum_j mu_j (P_j + (x - x_j)(x - x_j)') (table 7.1, step 4)."""
        d = self.X - self.x
        P = np.tensordot(self.mu, self.P, axes=1) + (d.T * self.mu) @ d
        return 0.5 * (P + P.T)

    @property
    def most_likely(self) -> int:
        """Index of the most probable mode."""
        return int(np.argmax(self.mu))
