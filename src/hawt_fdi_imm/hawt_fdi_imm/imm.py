"""Interacting multiple-model estimator over a bank of linear Kalman filters (thesis table 7.1).

One cycle (Bar-Shalom / Zhang & Rong Li, with the D-term correction of section 7.3):

1. mixing: mu_j(k+1|k) = sum_i pi_ij mu_i(k), mu_i|j = pi_ij mu_i / mu_j(k+1|k), mixed x_j^0, P_j^0;
2. model-conditional filtering: x_j(k+1|k) = A_j x_j^0 + B_j u(k), P_j = A_j P_j^0 A_j' + Q_j,
   residual nu_j = y(k+1) - C_j x_j(k+1|k) - D_j u(k+1), S_j = C_j P_j C_j' + R_j, update;
3. mode probabilities from the likelihoods N(nu_j; 0, S_j);
4. combination x = sum_j mu_j x_j (P on demand).

Numerical safeguards, because the wind-turbine model is badly scaled and runs for days:

* likelihoods are kept as logarithms and normalized with log-sum-exp, so they can never all
  underflow to zero (the textbook 0/0 that turns the probabilities into NaN);
* every probability is floored (``prob_floor``) and renormalized, so a mode can always come back;
* the covariance update is the Joseph form, symmetrized, and S is symmetrized; S is never
  inverted (one batched ``solve`` for the gain and the whitened residual, ``slogdet`` for det S);
* a mode whose update is not finite keeps its prediction for that sample (counted in ``counters``);
* NaN measurement rows are skipped with a validity mask; with no valid row the cycle is a pure
  prediction and the probabilities only see the transition matrix.

Speed: all N filters are propagated together as stacked (N, n, n) arrays with preallocated
buffers (``out=``), so a cycle is a fixed number of numpy calls independent of N; the per-mask
measurement matrices are precomputed and cached.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

LOG_2PI = math.log(2.0 * math.pi)

try:  # the batched LAPACK gufuncs behind np.linalg.solve/slogdet, without the wrappers' overhead
    from numpy.linalg import _umath_linalg as _ul

    def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _ul.solve(a, b, signature="dd->d")

    def _slogdet(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _ul.slogdet(a, signature="d->dd")

    _chk = np.array([[[2.0, 1.0], [1.0, 2.0]]])
    if not (np.allclose(_solve(_chk, np.ones((1, 2, 1))), 1.0 / 3.0) and np.allclose(_slogdet(_chk)[1], math.log(3.0))):
        raise ImportError("unexpected _umath_linalg behaviour")
except (ImportError, AttributeError, TypeError):  # pragma: no cover - other numpy versions

    def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        try:
            return np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            return np.full(b.shape, np.nan)

    def _slogdet(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.linalg.slogdet(a)


class IMMError(ValueError):
    """An IMM estimator cannot be built from the given models or parameters."""


def transition_matrix(n_modes: int, pi11: float | None = None, transition: Any = None) -> np.ndarray:
    """Mode transition matrix: the full matrix when given, else symmetric from pi11 (section 7.4.2).

    Symmetric: pi_jj = pi11 on the diagonal and (1 - pi11)/(N - 1) off the diagonal.
    Rows must sum to 1 and entries must lie in [0, 1].
    """
    if n_modes < 2:
        raise IMMError(f"an IMM needs at least 2 modes, found {n_modes}")
    if transition is not None:
        try:
            Pi = np.array(transition, dtype=float)
        except (TypeError, ValueError) as exc:
            raise IMMError(f"transition matrix: expected an {n_modes}x{n_modes} array of numbers ({exc})") from None
        if Pi.shape != (n_modes, n_modes):
            raise IMMError(f"transition matrix: expected shape ({n_modes}, {n_modes}) for {n_modes} modes, found {Pi.shape}")
    else:
        if pi11 is None:
            raise IMMError("give either pi11 or a full transition matrix")
        pi11 = float(pi11)
        if not (0.0 <= pi11 <= 1.0):
            raise IMMError(f"pi11 must be a probability in [0, 1], found {pi11!r}")
        Pi = np.full((n_modes, n_modes), (1.0 - pi11) / (n_modes - 1))
        np.fill_diagonal(Pi, pi11)
    if not np.all(np.isfinite(Pi)) or Pi.min() < 0.0 or Pi.max() > 1.0:
        raise IMMError(f"transition matrix is not stochastic: entries must lie in [0, 1], found {Pi.tolist()}")
    rows = Pi.sum(axis=1)
    if np.max(np.abs(rows - 1.0)) > 1e-9:
        raise IMMError(f"transition matrix is not stochastic: every row must sum to 1, row sums are {rows.tolist()}")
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


def _as2d(a: Any, name: str, j: int) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise IMMError(f"model {j}: {name} must be a matrix, found shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise IMMError(f"model {j}: {name} has non-finite entries")
    return arr


class IMM:
    """IMM over N >= 2 linear models x+ = A x + B u + w, y = C x + D u + v of one state dimension.

    ``models``: objects with attributes A, B, C, D, Q, R (e.g. :class:`AugmentedModel`).
    Use :meth:`step` for a full cycle, or :meth:`predict` / :meth:`update` separately.
    """

    def __init__(
        self,
        models: Sequence[Any],
        *,
        pi11: float | None = None,
        transition: Any = None,
        mu0: Sequence[float] | None = None,
        x0: Any = None,
        P0: Any = None,
        prob_floor: float = 1e-6,
    ) -> None:
        N = len(models)
        if N < 2:
            raise IMMError(f"an IMM needs at least 2 models, found {N}")
        mats = []
        for j, m in enumerate(models):
            try:
                mats.append({k: _as2d(getattr(m, k), k, j) for k in ("A", "B", "C", "D", "Q", "R")})
            except AttributeError as exc:
                raise IMMError(f"model {j}: expected attributes A, B, C, D, Q, R ({exc})") from None
        dims = [d["A"].shape for d in mats]
        if any(s[0] != s[1] for s in dims):
            raise IMMError(f"every A must be square, found shapes {dims}")
        n_states = sorted({s[0] for s in dims})
        if len(n_states) > 1:
            raise IMMError(f"all models must have the same state dimension, found {[s[0] for s in dims]}")
        n = n_states[0]
        m_out = mats[0]["C"].shape[0]
        p_in = mats[0]["B"].shape[1]
        for j, d in enumerate(mats):
            want = {"B": (n, p_in), "C": (m_out, n), "D": (m_out, p_in), "Q": (n, n), "R": (m_out, m_out)}
            for k, shape in want.items():
                if d[k].shape != shape:
                    raise IMMError(f"model {j}: {k} has shape {d[k].shape}, expected {shape} (n={n}, outputs={m_out}, inputs={p_in})")
            if np.min(np.linalg.eigvalsh(0.5 * (d["R"] + d["R"].T))) <= 0.0:
                raise IMMError(f"model {j}: R must be symmetric positive definite")
        self.N, self.n, self.m, self.p = N, n, m_out, p_in
        self.Pi = transition_matrix(N, pi11, transition)
        self._PiT = np.ascontiguousarray(self.Pi.T)
        floor = float(prob_floor)
        if not (0.0 <= floor < 1.0 / N):
            raise IMMError(f"prob_floor must lie in [0, 1/N) = [0, {1.0 / N:.3g}), found {prob_floor!r}")
        self.prob_floor = floor

        stack = {k: np.ascontiguousarray(np.stack([d[k] for d in mats])) for k in mats[0]}
        self._A = stack["A"]
        self._AT = np.ascontiguousarray(self._A.transpose(0, 2, 1))
        self._B = stack["B"]
        self._Q = 0.5 * (stack["Q"] + stack["Q"].transpose(0, 2, 1))
        self._C_full, self._D_full, self._R_full = stack["C"], stack["D"], 0.5 * (stack["R"] + stack["R"].transpose(0, 2, 1))
        self._eye = np.eye(n)
        self._masks: dict[bytes, tuple] = {}

        # state
        self.mu = np.empty(N)
        self.X = np.empty((N, n))
        self.P = np.empty((N, n, n))
        # buffers
        self._Xn = np.empty((N, n, 1))
        self._Pn = np.empty((N, n, n))
        self._IKC = np.empty((N, n, n))
        self._T2 = np.empty((N, n, n))
        self._WT = np.empty((N, N))
        self._sqW = np.empty((N, N))
        self.cbar = np.empty(N)
        self._X0 = np.empty((N, n))
        self._P0 = np.empty((N, n, n))
        self._Dx = np.empty((N, N, n))
        self._spread = np.empty((N, n, n))
        self._Xp = np.empty((N, n, 1))
        self._T1 = np.empty((N, n, n))
        self._Bu = np.empty((N, n))
        self._u = np.zeros(p_in)
        self.x = np.empty(n)
        self._ll = np.zeros((N, 1, 1))
        self._klog2pi = 0.0
        self._logmu = np.empty(N)
        self.counters = {"predictions": 0, "updates": 0, "prediction_only": 0, "rows_skipped": 0, "mode_update_rejected": 0,
                         "probability_update_skipped": 0}
        self.reset(mu0, x0, P0)

    # ------------------------------------------------------------------ setup
    def reset(self, mu0: Sequence[float] | None = None, x0: Any = None, P0: Any = None) -> None:
        """(Re)initialize the probabilities, the mode states and covariances."""
        N, n = self.N, self.n
        if mu0 is None:
            mu = np.full(N, 1.0 / N)
        else:
            mu = np.asarray(mu0, dtype=float).reshape(-1)
            if mu.shape != (N,) or not np.all(np.isfinite(mu)) or mu.min() < 0.0 or mu.sum() <= 0.0:
                raise IMMError(f"mu0: expected {N} non-negative probabilities, found {mu0!r}")
        self.mu[:] = mu / mu.sum()
        np.maximum(self.mu, self.prob_floor, out=self.mu)
        self.mu /= self.mu.sum()
        x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x.shape != (n,):
            raise IMMError(f"x0: expected {n} values, found shape {x.shape}")
        P = np.eye(n) if P0 is None else np.asarray(P0, dtype=float)
        if P.shape != (n, n) or not np.all(np.isfinite(P)):
            raise IMMError(f"P0: expected a finite {n}x{n} matrix, found shape {P.shape}")
        P = 0.5 * (P + P.T)
        self.X[:] = x
        self.P[:] = P
        self.x[:] = x
        self._mixing_weights()
        np.copyto(self.cbar, self.mu)  # an update before any prediction uses mu0 as the prior

    def _mask_pieces(self, valid: np.ndarray) -> tuple:
        """Measurement matrices and buffers for one pattern of valid rows (cached)."""
        key = valid.tobytes()
        pieces = self._masks.get(key)
        if pieces is None:
            rows = np.flatnonzero(valid)
            C = np.ascontiguousarray(self._C_full[:, rows, :])
            D = np.ascontiguousarray(self._D_full[:, rows, :])
            R = np.ascontiguousarray(self._R_full[:, rows][:, :, rows])
            k = len(rows)
            N, n = self.N, self.n
            bufs = {
                "CT": np.ascontiguousarray(C.transpose(0, 2, 1)),
                "Du": np.empty((N, k)),
                "S": np.empty((N, k, k)),
                "rhs": np.empty((N, k, n + 1)),
                "KR": np.empty((N, n, k)),
            }
            pieces = (None if k == self.m else rows, C, D, R, k * LOG_2PI, bufs)
            self._masks[key] = pieces
        return pieces

    def _mixing_weights(self) -> None:
        """cbar = Pi' mu and the mixing weights WT[j, i] = pi_ij mu_i / cbar_j (table 7.1, step 1)."""
        WT = self._WT
        np.matmul(self._PiT, self.mu, out=self.cbar)
        np.maximum(self.cbar, 1e-300, out=self.cbar)
        np.multiply(self._PiT, self.mu, out=WT)
        WT /= self.cbar[:, None]

    # ------------------------------------------------------------------ cycle
    def predict(self, u: Any = 0.0) -> None:
        """Mixing (step 1) and the model-conditional prediction with the known input u(k).

        Afterwards X, P hold the predictions x_j(k+1|k), P_j(k+1|k) and mu = cbar, which is also
        the result of a cycle without any valid measurement.
        """
        WT, X0, P0, N, n = self._WT, self._X0, self._P0, self.N, self.n
        self._mixing_weights()
        np.matmul(WT, self.X, out=X0)
        np.matmul(WT, self.P.reshape(N, n * n), out=P0.reshape(N, n * n))
        # spread of the means: sum_i W_ij (x_i - x0_j)(x_i - x0_j)'
        Dx = self._Dx
        np.subtract(self.X[None, :, :], X0[:, None, :], out=Dx)  # Dx[j, i] = x_i - x0_j
        np.sqrt(WT, out=self._sqW)
        Dx *= self._sqW[:, :, None]
        np.matmul(Dx.transpose(0, 2, 1), Dx, out=self._spread)
        P0 += self._spread
        # model-conditional prediction, written straight into X, P
        self._u[:] = u
        np.matmul(self._A, X0[:, :, None], out=self._Xp)
        np.matmul(self._B, self._u, out=self._Bu)
        np.add(self._Xp[:, :, 0], self._Bu, out=self.X)
        np.matmul(self._A, P0, out=self._T1)
        np.matmul(self._T1, self._AT, out=self.P)
        self.P += self._Q
        np.copyto(self.mu, self.cbar)
        self.counters["predictions"] += 1

    def update(self, y: Any, u: Any = 0.0, valid: Any = None) -> np.ndarray:
        """Measurement update with y(k), the D-term from u(k), probabilities and combination.

        ``valid``: boolean mask of usable rows (default: the finite entries of y). With no valid
        row nothing is updated (prediction only). Returns the mode probabilities.
        """
        y = np.asarray(y, dtype=float).reshape(-1)
        finite = np.isfinite(y)
        valid = finite if valid is None else (np.asarray(valid, dtype=bool).reshape(-1) & finite)
        if not valid.all():
            if not valid.any():
                self.counters["prediction_only"] += 1
                np.matmul(self.mu, self.X, out=self.x)
                return self.mu
            self.counters["rows_skipped"] += int((~valid).sum())
        rows, C, D, R, klog2pi, b = self._mask_pieces(valid)
        n = self.n
        Xp, Pp = self.X[:, :, None], self.P  # the predictions (X, P hold them after predict)
        self._u[:] = u
        rhs = b["rhs"]  # [C P | nu] = [(P C')' | nu], P symmetric
        CP, nu = rhs[:, :, :n], rhs[:, :, n:]
        nu0, Du = nu[:, :, 0], b["Du"]
        np.matmul(C, Xp, out=nu)  # C x
        np.matmul(D, self._u, out=Du)
        nu0 += Du
        np.subtract(y if rows is None else y[rows], nu0, out=nu0)  # nu = y - C x - D u (table 7.1)
        S = b["S"]
        np.matmul(C, Pp, out=CP)
        np.matmul(CP, b["CT"], out=S)
        S += R
        sol = _solve(S, rhs)  # [K' | S^-1 nu]: a solve with S, never its inverse
        sign, logdet = _slogdet(S)
        KT = sol[:, :, :n]
        K = KT.transpose(0, 2, 1)  # (N, n, k)
        ll = self._ll  # nu' S^-1 nu + log det S, i.e. -2 log L_j - k log(2 pi)
        np.matmul(nu.transpose(0, 2, 1), sol[:, :, n:], out=ll)
        ll1 = ll[:, 0, 0]
        ll1 += logdet
        # state update and Joseph-form covariance update
        Xn, Pn, IKC, T2, KR = self._Xn, self._Pn, self._IKC, self._T2, b["KR"]
        np.matmul(K, nu, out=Xn)
        Xn += Xp
        np.matmul(K, C, out=IKC)
        np.subtract(self._eye, IKC, out=IKC)
        np.matmul(IKC, Pp, out=T2)
        np.matmul(T2, IKC.transpose(0, 2, 1), out=Pn)
        np.matmul(K, R, out=KR)
        np.matmul(KR, KT, out=T2)
        Pn += T2
        np.add(Pn, Pn.transpose(0, 2, 1), out=T2)
        np.multiply(T2, 0.5, out=Pn)
        lm = self._logmu
        np.multiply(ll1, -0.5, out=lm)  # log L_j up to a common constant
        if sign.min() > 0.0 and math.isfinite(lm.sum() + Pn.sum() + Xn.sum()):
            np.copyto(self.X, Xn[:, :, 0])
            self.P, self._Pn = Pn, self.P  # swap the covariance buffers instead of copying
        else:
            ok = (sign > 0.0) & np.isfinite(lm) & np.isfinite(Xn).all(axis=(1, 2)) & np.isfinite(Pn).all(axis=(1, 2))
            if not ok.any():
                return self._reject_all()
            self.counters["mode_update_rejected"] += int((~ok).sum())
            self.X[ok] = Xn[ok, :, 0]
            self.P[ok] = Pn[ok]
            lm[~ok] = -np.inf
            ll1[~ok] = np.inf
        self._klog2pi = klog2pi
        # mode probabilities in the log domain, normalized with log-sum-exp (step 3)
        lm += np.log(self.cbar)
        lm -= lm.max()
        mu = self.mu
        np.exp(lm, out=mu)
        mu /= mu.sum()
        if mu.min() < self.prob_floor:
            np.maximum(mu, self.prob_floor, out=mu)
            mu /= mu.sum()
        self.counters["updates"] += 1
        np.matmul(mu, self.X, out=self.x)  # combination (step 4)
        return mu

    def _reject_all(self) -> np.ndarray:
        """No mode could be updated: keep the predictions and mu = cbar."""
        self.counters["mode_update_rejected"] += self.N
        self.counters["probability_update_skipped"] += 1
        np.matmul(self.mu, self.X, out=self.x)
        return self.mu

    @property
    def log_likelihoods(self) -> np.ndarray:
        """log L_j of the last measurement update (table 7.1, step 3)."""
        return -0.5 * (self._ll[:, 0, 0] + self._klog2pi)

    def step(self, u_prev: Any, y: Any, u: Any, valid: Any = None) -> np.ndarray:
        """One IMM cycle: predict with u(k-1), update with y(k) and u(k)."""
        self.predict(u_prev)
        return self.update(y, u, valid)

    # ------------------------------------------------------------------ results
    @property
    def covariance(self) -> np.ndarray:
        """Combined covariance sum_j mu_j (P_j + (x - x_j)(x - x_j)')."""
        d = self.X - self.x
        P = np.tensordot(self.mu, self.P, axes=1) + (d.T * self.mu) @ d
        return 0.5 * (P + P.T)

    @property
    def most_likely(self) -> int:
        return int(np.argmax(self.mu))
