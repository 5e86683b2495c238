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
* the covariance update is the Joseph form, symmetrized; S is never inverted by a general
  inverse: with up to two measurement rows the solve, det S and log det S are closed-form
  (Cramer's rule), otherwise a batched ``np.linalg.solve`` and ``slogdet``;
* a mode whose update is not finite keeps its prediction for that sample (counted in ``counters``);
* NaN measurement rows are skipped with a validity mask; with no valid row the cycle is a pure
  prediction and the probabilities only see the transition matrix.

Speed (a cycle is ~25 numpy calls, independent of N): the N filters are stacked as (N, n, n)
arrays in preallocated buffers laid out so that several steps fold into one batched ``matmul``:

* filtered state ``[x | vec P]`` per mode: the mixed means and covariances are ONE matmul with
  the mixing weights;
* prediction ``[B | A] [u; x0]`` and ``A P0 A' + Q = [A | I] [P0 A'; Q]``;
* residual ``nu = [-C | -D | I] [x; u; y]``;
* ``BD = [[R, 0, nu], [0, P, 0]]``: ``[I | C] BD = [R | C P | .]`` gives S = R + C P C' in one more
  matmul, and the Joseph form ``[K | I - K C] BD [K | I - K C]'`` (the extra column yields K nu);
* ``I - K C = [I | K] [I; -C]``.

The 2x2 arithmetic (det, solve, likelihoods) and the mode probabilities are plain Python floats
(a handful of values, cheaper than numpy calls). Rows masked out (NaN) take a slower general path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import mul
from typing import Any

import numpy as np

LOG_2PI = math.log(2.0 * math.pi)
_exp, _log, _isfinite = math.exp, math.log, math.isfinite


class IMMError(ValueError):
    """An IMM estimator cannot be built from the given models or parameters."""


def transition_matrix(
    n_modes: int, pi11: float | None = None, transition: Any = None
) -> np.ndarray:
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
            raise IMMError(
                f"transition matrix: expected an {n_modes}x{n_modes} array of numbers ({exc})"
            ) from None
        if Pi.shape != (n_modes, n_modes):
            raise IMMError(
                f"transition matrix: expected shape ({n_modes}, {n_modes}) for {n_modes} modes, found {Pi.shape}"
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
            f"transition matrix is not stochastic: every row must sum to 1, row sums are {rows.tolist()}"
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
    Use :meth:`step` for a full cycle, or :meth:`predict` / :meth:`update` separately
    (:meth:`update_full`: the fast entry for a measurement with every row valid).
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
            raise IMMError(
                f"all models must have the same state dimension, found {[s[0] for s in dims]}"
            )
        n = n_states[0]
        m_out = mats[0]["C"].shape[0]
        p_in = mats[0]["B"].shape[1]
        for j, d in enumerate(mats):
            want = {
                "B": (n, p_in),
                "C": (m_out, n),
                "D": (m_out, p_in),
                "Q": (n, n),
                "R": (m_out, m_out),
            }
            for k, shape in want.items():
                if d[k].shape != shape:
                    raise IMMError(
                        f"model {j}: {k} has shape {d[k].shape}, expected {shape} (n={n}, outputs={m_out}, inputs={p_in})"
                    )
            if np.min(np.linalg.eigvalsh(0.5 * (d["R"] + d["R"].T))) <= 0.0:
                raise IMMError(f"model {j}: R must be symmetric positive definite")
        self.N, self.n, self.m, self.p = N, n, m_out, p_in
        self.Pi = transition_matrix(N, pi11, transition)
        self._PiT_rows = self.Pi.T.tolist()  # PiT_rows[j][i] = pi_ij
        floor = float(prob_floor)
        if not (0.0 <= floor < 1.0 / N):
            raise IMMError(
                f"prob_floor must lie in [0, 1/N) = [0, {1.0 / N:.3g}), found {prob_floor!r}"
            )
        self.prob_floor = floor

        st = {k: np.stack([d[k] for d in mats]) for k in mats[0]}
        A, B, C, D = st["A"], st["B"], st["C"], st["D"]
        Q = 0.5 * (st["Q"] + st["Q"].transpose(0, 2, 1))
        R = 0.5 * (st["R"] + st["R"].transpose(0, 2, 1))
        self._C_full, self._D_full, self._R_full = C, D, R
        m, p = m_out, p_in
        eye_n = np.broadcast_to(np.eye(n), (N, n, n))
        eye_m = np.broadcast_to(np.eye(m), (N, m, m))
        # constant stacked model matrices (the known input only enters through B u and D u)
        self._BA = np.ascontiguousarray(np.concatenate([B, A], axis=2))  # (N, n, p+n)
        # joint prediction of (y, x): G = [C A; A], Qy = [[C Q C' + R, C Q], [Q C', Q]]
        G = np.concatenate([C @ A, A], axis=1)  # (N, m+n, n)
        Qy = np.concatenate(
            [
                np.concatenate([C @ Q @ C.transpose(0, 2, 1) + R, C @ Q], axis=2),
                np.concatenate([Q @ C.transpose(0, 2, 1), Q], axis=2),
            ],
            axis=1,
        )
        self._GG = np.ascontiguousarray(np.concatenate([G, G], axis=2))  # (N, m+n, 2n)
        self._G = np.ascontiguousarray(G)
        self._GTQ = np.ascontiguousarray(
            np.concatenate([G.transpose(0, 2, 1), Qy], axis=1)
        )  # (N, n+m+n, m+n)
        self._CDI = np.ascontiguousarray(np.concatenate([-C, -D, eye_m], axis=2))  # (N, m, n+p+m)
        # buffers (views are created once: a numpy view costs as much as a small operation)
        # filtered [x | vec P] of each mode; for two modes a third row [0 | vec d d'] (d = x_1 - x_2)
        # carries the spread of the means into the mixing product (see predict)
        self._XP3 = np.zeros((N + 1, n + n * n))
        self._XP = self._XP3[:N]
        self._Xf = self._XP[:, :n]
        self._Pf = self._XP[:, n:].reshape(N, n, n)
        self._XPflat = self._XP.reshape(-1)
        self._ones = np.ones(self._XPflat.size)
        self._Z0 = np.zeros((N, p + n + 2 * n * n))  # mixed [u | x0 | vec P0 | vec spread]
        self._Z0mix = self._Z0[:, p : p + n + n * n]
        self._Z0u = self._Z0[:, :p]
        self._Z0x = self._Z0[:, p : p + n]
        self._Z0ux = self._Z0[:, : p + n, None]
        self._Z0PS = self._Z0[:, p + n :].reshape(N, 2 * n, n)  # [P0; spread]
        self._Z0P = self._Z0[:, p + n : p + n + n * n].reshape(
            N, n, n
        )  # P0 (two modes: spread included)
        self._d = np.empty(n)
        self._d_col, self._d_row = self._d[:, None], self._d[None, :]
        self._dd = self._XP3[N, n:].reshape(n, n)
        self._x1, self._x2 = self._XP3[0, :n], self._XP3[1, :n]
        self._WT2 = np.empty((N, N + 1))  # two modes: [W | c], c_j = W_j1 W_j2
        self._WT2flat = self._WT2.reshape(-1)
        self._spread = self._Z0[:, p + n + n * n :].reshape(N, n, n)
        self._L = np.zeros((N, m + n, n + m + n))  # [G (P0 + spread) | I]
        self._L[:, :, n:] = np.eye(m + n)
        self._L_left = self._L[:, :, :n]
        self._Zp = np.zeros((N, n + p + m))  # predicted [x | u | y]
        self._Zpx = self._Zp[:, :n]
        self._Zpx_col = self._Zp[:, :n, None]
        self._Zp_tail = self._Zp[:, n:]
        self._Zp_col = self._Zp[:, :, None]
        # joint covariance of (y, x) and the residual: [[S, C P, nu], [P C', P, 0]]
        self._J = np.zeros((N, m + n, m + n + 1))
        self._J_main = self._J[:, :, : m + n]
        self._J_S = self._J[:, :m, :m]
        self._J_CP = self._J[:, :m, m : m + n]
        self._J_PCT = self._J[:, m:, :m]
        self._J_P = self._J[:, m:, m : m + n]
        self._J_nu = self._J[:, :m, m + n :]
        self._J_nu2 = self._J[:, :m, m + n]
        self._Mj = np.zeros((N, n, m + n))  # [-K | I]: Joseph form [-K | I] J [-K | I]'
        self._Mj[:, :, m:] = eye_n
        self._Mj_K = self._Mj[:, :, :m]
        self._MjT = self._Mj.transpose(0, 2, 1)
        self._W = np.empty((N, m, m))  # -S^-1 by Cramer's rule
        self._Wflat = self._W.reshape(-1)
        self._T2 = np.empty((N, n, m + n + 1))
        self._T2main = self._T2[:, :, : m + n]
        self._T2Knu = self._T2[:, :, m + n]
        self._Pn = np.empty((N, n, n))
        self._PnT = self._Pn.transpose(0, 2, 1)
        self._WT = np.empty((N, N))
        self._WTflat = self._WT.reshape(-1)
        self._WT3 = self._WT[:, :, None]
        self._Dx = np.empty((N, N, n))
        self._DxW = np.empty((N, N, n))
        self._DxWT = self._DxW.transpose(0, 2, 1)
        self._Xf_b = self._Xf[None, :, :]
        self._Z0x_b = self._Z0x[:, None, :]
        self._x = np.empty(n)
        self._eye = np.eye(n)
        self._masks: dict[bytes, tuple] = {}
        self._Xf_cols = [
            self._Xf[:, i] for i in range(n)
        ]  # column views (a view costs as much as a small operation)
        self._Zpx_cols = [self._Zpx[:, i] for i in range(n)]
        self._fuse = None
        if N == 2 and m == 2 and p == 1:
            self._fuse = (
                self._Zp_tail,
                self._CDI,
                self._Zp_col,
                self._J_nu,
                self._J_S,
                self._J_nu2,
            )

        # state (probabilities as Python floats)
        self._mu: list[float] = [1.0 / N] * N
        self._cbar: list[float] = list(self._mu)
        self._mu_arr: np.ndarray | None = None
        self._x_fresh = False
        self._pred = False  # True: the current mode states are the (uncommitted) predictions
        self._ll: list[float] = [0.0] * N
        self._klog2pi = 0.0
        self.counters = {
            "predictions": 0,
            "updates": 0,
            "prediction_only": 0,
            "rows_skipped": 0,
            "mode_update_rejected": 0,
            "probability_update_skipped": 0,
        }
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
        mu = mu / mu.sum()
        mu = np.maximum(mu, self.prob_floor)
        mu /= mu.sum()
        x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x.shape != (n,):
            raise IMMError(f"x0: expected {n} values, found shape {x.shape}")
        P = np.eye(n) if P0 is None else np.asarray(P0, dtype=float)
        if P.shape != (n, n) or not np.all(np.isfinite(P)):
            raise IMMError(f"P0: expected a finite {n}x{n} matrix, found shape {P.shape}")
        P = 0.5 * (P + P.T)
        self._Xf[:] = x
        self._Pf[:] = P
        self._pred = False
        self._set_mu(mu.tolist())
        self._cbar = list(self._mu)  # an update before any prediction uses mu0 as the prior
        self._mixing_weights()
        self._cbar = list(self._mu)

    # ------------------------------------------------------------------ state views
    @property
    def mu(self) -> np.ndarray:
        """Mode probabilities (after predict: the predicted mu_j(k+1|k))."""
        if self._mu_arr is None:
            self._mu_arr = np.array(self._mu)
        return self._mu_arr

    @property
    def mu_list(self) -> list[float]:
        """The mode probabilities as Python floats (do not modify)."""
        return self._mu

    @property
    def cbar(self) -> np.ndarray:
        return np.array(self._cbar)

    @property
    def X(self) -> np.ndarray:
        """Mode states (N, n): the predictions after predict, the updates after update."""
        return self._Zpx if self._pred else self._Xf

    @property
    def P(self) -> np.ndarray:
        """Mode covariances (N, n, n): the predictions after predict, the updates after update."""
        return self._J_P if self._pred else self._Pf

    @property
    def x(self) -> np.ndarray:
        """Combined state sum_j mu_j x_j."""
        if not self._x_fresh:
            np.matmul(self.mu, self.X, out=self._x)
            self._x_fresh = True
        return self._x

    def x_at(self, i: int) -> float:
        """Entry i of the combined state, sum_j mu_j x_j[i], as a Python float."""
        return sum(
            map(mul, self._mu, (self._Zpx_cols if self._pred else self._Xf_cols)[i].tolist())
        )

    def _set_mu(self, mu: list[float]) -> None:
        self._mu = mu
        self._mu_arr = None
        self._x_fresh = False

    def _commit_prediction(self) -> None:
        """The predictions become the current (filtered) mode states."""
        np.copyto(self._Xf, self._Zpx)
        np.copyto(self._Pf, self._J_P)
        self._pred = False

    def _load_current(self) -> None:
        """An update without a preceding predict updates the current mode states."""
        np.copyto(self._Zpx, self._Xf)
        P = self._Pf
        CP = np.matmul(self._C_full, P)
        self._J_P[...] = P
        self._J_CP[...] = CP
        self._J_PCT[...] = CP.transpose(0, 2, 1)
        self._J_S[...] = np.matmul(CP, self._C_full.transpose(0, 2, 1)) + self._R_full
        self._pred = True

    def _mixing_weights(self) -> None:
        """cbar = Pi' mu and the mixing weights WT[j, i] = pi_ij mu_i / cbar_j (table 7.1, step 1)."""
        mu = self._mu
        if self.N == 2:
            (a11, a12), (a21, a22) = self._PiT_rows
            mu1, mu2 = mu
            r11, r12, r21, r22 = a11 * mu1, a12 * mu2, a21 * mu1, a22 * mu2
            c1, c2 = max(r11 + r12, 1e-300), max(r21 + r22, 1e-300)
            w11, w12, w21, w22 = r11 / c1, r12 / c1, r21 / c2, r22 / c2
            self._cbar = [c1, c2]
            self._WT2flat[:] = (w11, w12, w11 * w12, w21, w22, w21 * w22)
            return
        rows = [list(map(mul, row, mu)) for row in self._PiT_rows]
        cbar = [max(sum(w), 1e-300) for w in rows]
        wt = [v / c for w, c in zip(rows, cbar) for v in w]
        self._cbar = cbar
        self._WTflat[:] = wt

    def _mask_pieces(self, valid: np.ndarray) -> tuple:
        """Measurement matrices for one pattern of valid rows (cached)."""
        key = valid.tobytes()
        pieces = self._masks.get(key)
        if pieces is None:
            rows = np.flatnonzero(valid)
            C = np.ascontiguousarray(self._C_full[:, rows, :])
            D = np.ascontiguousarray(self._D_full[:, rows, :])
            R = np.ascontiguousarray(self._R_full[:, rows][:, :, rows])
            pieces = (rows, C, D, R, len(rows) * LOG_2PI)
            self._masks[key] = pieces
        return pieces

    # ------------------------------------------------------------------ cycle
    def predict(self, u: Any = 0.0) -> None:
        """Mixing (step 1) and the model-conditional prediction with the known input u(k).

        Afterwards X, P hold the predictions x_j(k+1|k), P_j(k+1|k) and mu = cbar, which is also
        the result of a cycle without any valid measurement.
        """
        if self._pred:  # predict after predict (missing samples): the predictions are the state
            self._commit_prediction()
        self._mixing_weights()
        if self.N == 2:
            # two modes: the spread of the means sum_i W_ji (x_i - x0_j)(x_i - x0_j)' is
            # W_j1 W_j2 d d' (d = x_1 - x_2, W_j1 + W_j2 = 1), mixed in by the third row of XP3
            np.subtract(self._x1, self._x2, out=self._d)
            np.multiply(self._d_col, self._d_row, out=self._dd)
            np.matmul(self._WT2, self._XP3, out=self._Z0mix)  # [x0_j | P0_j + spread_j]
        else:
            np.matmul(self._WT, self._XP, out=self._Z0mix)  # [x0_j | P0_j] = sum_i W_ji [x_i | P_i]
            # spread of the means: sum_i W_ji (x_i - x0_j)(x_i - x0_j)'
            Dx = self._Dx
            np.subtract(self._Xf_b, self._Z0x_b, out=Dx)  # Dx[j, i] = x_i - x0_j
            np.multiply(Dx, self._WT3, out=self._DxW)
            np.matmul(self._DxWT, Dx, out=self._spread)
        # model-conditional prediction: [B | A] [u; x0], and the joint covariance of (y, x)
        # G P0 G' + Qy = [[S, C P], [P C', P]] (P = A P0 A' + Q, S = C P C' + R) with
        # P0 = mixed + spread: [G | G] [P0; spread] = G P0 (two modes: G P0), then [G P0 | I] [G'; Qy]
        self._Z0u[...] = u
        np.matmul(self._BA, self._Z0ux, out=self._Zpx_col)
        if self.N == 2:
            np.matmul(self._G, self._Z0P, out=self._L_left)
        else:
            np.matmul(self._GG, self._Z0PS, out=self._L_left)
        np.matmul(self._L, self._GTQ, out=self._J_main)
        self._pred = True
        self._set_mu(self._cbar)
        self.counters["predictions"] += 1

    def cycle(self, u_prev: float, y: Sequence[float], u: float) -> None:
        """:meth:`predict` with u(k-1), then :meth:`update_full` with y(k) and u(k): the same
        operations in the same order, so the same numbers (tested). For two modes, two
        measurements and one input (the estimator's hot path) update_full's per-mode loops are
        unrolled (about 5 % of the IMM replay's time); other shapes, or a failed closed-form
        solve, take update_full."""
        if self._fuse is None:
            self.predict(u_prev)
            self.update_full(y, u)
            return
        self.predict(u_prev)
        Zp_tail, CDI, Zp_col, J_nu, J_S, J_nu2 = self._fuse
        # update_full's residual, closed-form 2x2 solve and likelihoods, unrolled for two modes
        y0, y1 = y
        Zp_tail[...] = (u, y0, y1)
        np.matmul(CDI, Zp_col, out=J_nu)
        (s00, s01), (s10, s11) = J_S[0].tolist()
        (t00, t01), (t10, t11) = J_S[1].tolist()
        (n0, n1), (m0, m1) = J_nu2.tolist()
        det1 = s00 * s11 - s01 * s10
        det2 = t00 * t11 - t01 * t10
        if not (det1 > 0.0 and det2 > 0.0):
            self.update_full(y, u)
            return
        v0, v1, v2, v3 = s11 / det1, -s01 / det1, -s10 / det1, s00 / det1
        q0, q1, q2, q3 = t11 / det2, -t01 / det2, -t10 / det2, t00 / det2
        ll = [
            _log(det1) + (n0 * (v0 * n0 + v1 * n1) + n1 * (v2 * n0 + v3 * n1)),
            _log(det2) + (m0 * (q0 * m0 + q1 * m1) + m1 * (q2 * m0 + q3 * m1)),
        ]
        if not _isfinite(ll[0] + ll[1]):
            self.update_full(y, u)
            return
        self._gain_and_covariance((-v0, -v1, -v2, -v3, -q0, -q1, -q2, -q3), ll, y, u)

    def update_full(self, y: Sequence[float], u: Any = 0.0) -> None:
        """Measurement update with every row of y valid and finite (the common case, fast path).

        ``y``: the m measurements as Python floats (e.g. a tuple); ``u``: the input u(k) for the
        D-term. A non-finite value anywhere falls back to the general path (:meth:`update`).
        """
        m = self.m
        if m > 2:
            self.update(y, u)
            return
        if not self._pred:
            self._load_current()
        if self.p == 1:
            self._Zp_tail[...] = (u, *y)
        else:
            self._Zp_tail[...] = [*np.asarray(u, dtype=float).reshape(-1).tolist(), *y]
        np.matmul(self._CDI, self._Zp_col, out=self._J_nu)  # nu = y - C x - D u (table 7.1)
        S = self._J_S.tolist()
        NU = self._J_nu2.tolist()
        ll = []
        Wv: list[float] = []
        try:
            if m == 2:
                for (s00, s01), (s10, s11) in S:  # closed-form 2x2 solve (Cramer's rule)
                    det = s00 * s11 - s01 * s10
                    Wv.extend((s11 / det, -s01 / det, -s10 / det, s00 / det))
                    ll.append(_log(det))
                for j, (n0, n1) in enumerate(NU):
                    w0, w1, w2, w3 = Wv[4 * j : 4 * j + 4]
                    ll[j] += n0 * (w0 * n0 + w1 * n1) + n1 * (w2 * n0 + w3 * n1)  # nu' S^-1 nu
            else:
                for ((s,),), (n0,) in zip(S, NU):
                    Wv.append(1.0 / s)
                    ll.append(_log(s) + n0 * n0 / s)
        except (ValueError, ZeroDivisionError):  # det S <= 0
            self._update_general(np.asarray(y, dtype=float).reshape(-1), u, np.ones(m, dtype=bool))
            return
        if not _isfinite(sum(ll)):
            self._update_general(np.asarray(y, dtype=float).reshape(-1), u, np.ones(m, dtype=bool))
            return
        self._gain_and_covariance([-v for v in Wv], ll, y, u)

    def _gain_and_covariance(
        self, neg_S_inv: Sequence[float], ll: list[float], y: Sequence[float], u: Any
    ) -> None:
        """The rest of a full update once -S_j^-1 (flattened) and the log-likelihood terms are
        known: gain, Joseph-form covariance, state, then the probabilities (:meth:`_finish`)."""
        self._Wflat[:] = neg_S_inv
        np.matmul(self._J_PCT, self._W, out=self._Mj_K)  # -K = -P C' S^-1
        np.matmul(self._Mj, self._J, out=self._T2)  # [[-K | I] J | -K nu]
        # [-K | I] J [-K | I]' = (I - K C) P (I - K C)' + K R K' (Joseph), symmetrized
        np.matmul(self._T2main, self._MjT, out=self._Pn)
        np.add(self._Pn, self._PnT, out=self._Pf)
        np.multiply(self._XPflat, 0.5, out=self._XPflat)  # (x is written next)
        np.subtract(self._Zpx, self._T2Knu, out=self._Xf)  # x + K nu
        if not _isfinite(self._XPflat.dot(self._ones)):
            self._update_general(
                np.asarray(y, dtype=float).reshape(-1), u, np.ones(self.m, dtype=bool)
            )
            return
        self._pred = False
        self._klog2pi = self.m * LOG_2PI
        self._finish(ll)

    def update(self, y: Any, u: Any = 0.0, valid: Any = None) -> np.ndarray:
        """Measurement update with y(k), the D-term from u(k), probabilities and combination.

        ``valid``: boolean mask of usable rows (default: the finite entries of y). With no valid
        row nothing is updated (prediction only). Returns the mode probabilities.
        """
        y = np.asarray(y, dtype=float).reshape(-1)
        finite = np.isfinite(y)
        valid = finite if valid is None else (np.asarray(valid, dtype=bool).reshape(-1) & finite)
        if valid.all():
            if self.m <= 2:
                self.update_full(y.tolist(), u)
                return self.mu
        elif not valid.any():
            self.counters["prediction_only"] += 1
            if self._pred:
                self._commit_prediction()
            self._x_fresh = False
            return self.mu
        else:
            self.counters["rows_skipped"] += int((~valid).sum())
        self._update_general(y, u, valid)
        return self.mu

    def _update_general(self, y: np.ndarray, u: Any, valid: np.ndarray) -> None:
        """Any pattern of valid rows (batched numpy solve / slogdet); rejects non-finite modes."""
        if not self._pred:
            self._load_current()
        rows, C, D, R, klog2pi = self._mask_pieces(valid)
        n = self.n
        Xp, Pp = self._Zpx[:, :, None], self._J_P
        uv = np.broadcast_to(np.asarray(u, dtype=float).reshape(-1), (self.p,))
        nu = y[rows][None, :, None] - (
            np.matmul(C, Xp) + np.matmul(D, uv)[:, :, None]
        )  # y - C x - D u
        CP = np.matmul(C, Pp)
        S = np.matmul(CP, C.transpose(0, 2, 1)) + R
        sign, logdet = np.linalg.slogdet(S)
        rhs = np.concatenate([CP, nu], axis=2)
        try:
            sol = np.linalg.solve(S, rhs)  # [K' | S^-1 nu]
        except np.linalg.LinAlgError:
            sol = np.full(rhs.shape, np.nan)
            for j in range(self.N):
                try:
                    sol[j] = np.linalg.solve(S[j], rhs[j])
                except np.linalg.LinAlgError:
                    pass
        KT = sol[:, :, :n]
        K = KT.transpose(0, 2, 1)
        ll = np.matmul(nu.transpose(0, 2, 1), sol[:, :, n:])[:, 0, 0] + logdet
        Xn = Xp + np.matmul(K, nu)
        IKC = self._eye - np.matmul(K, C)
        Pn = np.matmul(np.matmul(IKC, Pp), IKC.transpose(0, 2, 1)) + np.matmul(np.matmul(K, R), KT)
        Pn = 0.5 * (Pn + Pn.transpose(0, 2, 1))
        with np.errstate(invalid="ignore"):
            ok = (
                (sign > 0.0)
                & np.isfinite(ll)
                & np.isfinite(Xn).all(axis=(1, 2))
                & np.isfinite(Pn).all(axis=(1, 2))
            )
        if not ok.any():
            self._reject_all()
            return
        self.counters["mode_update_rejected"] += int((~ok).sum())
        self._commit_prediction()
        self._Xf[ok] = Xn[ok, :, 0]
        self._Pf[ok] = Pn[ok]
        ll[~ok] = np.inf
        self._klog2pi = klog2pi
        self._finish(ll.tolist())

    def _finish(self, ll: list[float]) -> None:
        """Mode probabilities in the log domain, normalized with log-sum-exp (step 3); floor."""
        self._ll = ll
        if self.N == 2:
            (c1, c2), (l1, l2) = self._cbar, ll
            lm1, lm2 = _log(c1) - 0.5 * l1, _log(c2) - 0.5 * l2
            e1, e2 = (1.0, _exp(lm2 - lm1)) if lm1 >= lm2 else (_exp(lm1 - lm2), 1.0)
            s = e1 + e2
            mu1, mu2 = e1 / s, e2 / s
            floor = self.prob_floor
            if mu1 < floor or mu2 < floor:
                mu1, mu2 = max(mu1, floor), max(mu2, floor)
                s = mu1 + mu2
                mu1, mu2 = mu1 / s, mu2 / s
            self._set_mu([mu1, mu2])
            self.counters["updates"] += 1
            return
        lm = [_log(c) - 0.5 * v for c, v in zip(self._cbar, ll)]  # log(cbar_j L_j) up to a constant
        top = max(lm)
        e = [_exp(v - top) for v in lm]
        s = sum(e)
        mu = [v / s for v in e]
        floor = self.prob_floor
        if min(mu) < floor:
            mu = [v if v > floor else floor for v in mu]
            s = sum(mu)
            mu = [v / s for v in mu]
        self._set_mu(mu)
        self.counters["updates"] += 1

    def _reject_all(self) -> None:
        """No mode could be updated: keep the predictions and mu = cbar."""
        self.counters["mode_update_rejected"] += self.N
        self.counters["probability_update_skipped"] += 1
        self._commit_prediction()
        self._x_fresh = False

    @property
    def log_likelihood_list(self) -> list[float]:
        """log L_j of the last measurement update without their common constant -m/2 log(2 pi),
        as Python floats (for likelihood ratios; -inf for a rejected mode)."""
        return [-0.5 * v for v in self._ll]

    @property
    def log_likelihoods(self) -> np.ndarray:
        """log L_j of the last measurement update (table 7.1, step 3)."""
        return -0.5 * (np.array(self._ll) + self._klog2pi)

    def step(self, u_prev: Any, y: Any, u: Any, valid: Any = None) -> np.ndarray:
        """One IMM cycle: predict with u(k-1), update with y(k) and u(k)."""
        self.predict(u_prev)
        return self.update(y, u, valid)

    # ------------------------------------------------------------------ results
    @property
    def covariance(self) -> np.ndarray:
        """Combined covariance sum_j mu_j (P_j + (x - x_j)(x - x_j)')."""
        mu, X = self.mu, self.X
        d = X - self.x
        P = np.tensordot(mu, self.P, axes=1) + (d.T * mu) @ d
        return 0.5 * (P + P.T)

    @property
    def most_likely(self) -> int:
        mu = self._mu
        return max(range(self.N), key=mu.__getitem__)
