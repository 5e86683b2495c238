"""Discrete-time Kalman filter (6.1)-(6.6), written in the style of filterpy but allocation-light.

One cycle at sample k is the thesis' two steps:

* :meth:`KalmanFilter.measurement_update` (6.1)-(6.3): gain K(k), x(k|k), P(k|k);
* :meth:`KalmanFilter.time_update` (6.4)-(6.5): x(k+1|k), P(k+1|k).

Numerics: the covariance update is the Joseph form P = (I-KC) P (I-KC)^T + K R K^T (valid for any
gain, keeps P positive semidefinite), P is symmetrized after each update, and the innovation
covariance S is never inverted with a general inverse: 1x1 and 2x2 systems are solved by hand,
larger ones with a Cholesky factorization. Every product of the per-step path writes into
preallocated buffers (``np.dot(..., out=...)``), which is what makes the filter several times
faster than ``filterpy.kalman.KalmanFilter`` on the 12-state model.

The matrices ``A`` and ``C`` are held by the filter and may be modified in place between steps (an
LTV model); :class:`AugmentedKalman` does exactly that for the wind/sigma augmented model
(6.14)-(6.15), where only the sigma column of A(k) and C(k) depends on u(k).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from hawt_fdi_kf.augmented import AugmentedModel


class KalmanFilter:
    """x(k+1) = A x + B u + w, w ~ (0, Q);  y = C x + D u + v, v ~ (0, R).

    ``x`` and ``P`` hold the prior x(k|k-1), P(k|k-1) before :meth:`measurement_update` and the
    posterior x(k|k), P(k|k) after it; :meth:`time_update` turns them into x(k+1|k), P(k+1|k).
    After a measurement update ``y_innov`` (innovation), ``S``, ``K`` and ``PCt`` (= P C^T) of the
    used rows are available; ``n_used`` is the number of rows used (0: prediction only).
    """

    def __init__(self, A, C, Q, R, x0=None, P0=None, B=None, D=None) -> None:
        self.A = np.array(A, dtype=float, order="C")
        n = self.A.shape[0]
        self.Ct = np.array(np.asarray(C, dtype=float).T, order="C")  # (n, m); C is the view Ct.T
        m = self.Ct.shape[1]
        self.n, self.m = n, m
        self.B = None if B is None else np.array(B, dtype=float).reshape(n, -1)
        self.D = None if D is None else np.array(D, dtype=float).reshape(m, -1)
        self.Q = np.array(Q, dtype=float)
        self.R = np.array(R, dtype=float).reshape(m, m)
        # state storage: Z = [[P, 0, x], [0, R, y - D u]]; P, x are views (written in place)
        N = n + m + 1
        self._Z = np.zeros((n + m, N))
        self._Z[n:, n:n + m] = self.R
        self.P = self._Z[:n, :n]
        self.x = self._Z[:n, N - 1]
        self.P[:] = np.eye(n) if P0 is None else np.array(P0, dtype=float).reshape(n, n)
        if x0 is not None:
            self.x[:] = np.array(x0, dtype=float).reshape(n)
        self._Ztop = self._Z[:n]
        self._etil = self._Z[n:, N - 1]
        self._W = np.zeros((m, N))  # C [P | 0 | x]
        self._Wcp = self._W[:, :n]
        self._Lt = np.zeros((n + m, n))  # [F | A K]^T, F = A (I - K C)
        self._Ltf = self._Lt[:n]
        self._Ltg = self._Lt[n:]
        self._CAK = np.zeros((n, n))
        self._H = np.zeros((n, N))
        self._Hp = self._H[:, : n + m]
        self._Hx = self._H[:, N - 1]
        self._Kt = np.zeros((m, n))
        self._AK = np.zeros((n, m))
        self._Pn = np.zeros((n, n))
        self._q_items = [(int(i), int(j), float(self.Q[i, j])) for i, j in zip(*np.nonzero(self.Q))]
        self._I = np.eye(n)
        self._r_diag = bool(np.count_nonzero(self.R - np.diag(np.diag(self.R))) == 0)
        self._sqrt_r = np.sqrt(np.clip(np.diag(self.R), 0.0, None))
        # buffers of the full-measurement fast path
        self.PCt = np.zeros((n, m))
        self.K = np.zeros((n, m))
        self.S = np.zeros((m, m))
        self._Sinv = np.zeros((m, m))
        self._yhat = np.zeros(m)
        self.y_innov = np.zeros(m)
        self._dx = np.zeros(n)
        self._KC = np.zeros((n, n))
        self._IKC = np.zeros((n, n))
        self._T = np.zeros((n, n))
        self._KR = np.zeros((n, m))
        self._xp = np.zeros(n)
        self.n_used = 0
        self.rows_used: tuple[int, ...] = ()
        self._all_rows = tuple(range(m))
        self.CtT = self.Ct.T
        self._fast_ok = m <= 2 and self._r_diag
        self._r0 = float(self.R[0, 0])
        self._r1 = float(self.R[1, 1]) if m > 1 else 0.0
        self._sr0 = math.sqrt(self._r0) if self._r0 > 0 else 1.0
        self._sr1 = math.sqrt(self._r1) if self._r1 > 0 else 1.0
        self._du_list = [0.0] * m
        self._du_scale = 0.0
        self.watch: tuple[int, ...] = ()
        self.watch_post: list[tuple[float, float, float, float]] = []
        self._bu_active = False
        self._bu = np.zeros(n)

    @property
    def C(self) -> np.ndarray:
        return self.Ct.T

    # ------------------------------------------------------------------ measurement update
    def measurement_update(self, y, mask=None, d=None) -> bool:
        """(6.1)-(6.3) with the measurement y(k); ``d`` is the known feedthrough D u(k) (default:
        ``D @ u`` is the caller's business, zero here). ``mask`` selects the valid rows (default:
        the finite rows of y). Returns False (prediction only) if no row is valid."""
        y = np.asarray(y, dtype=float)
        if mask is None:
            mask = np.isfinite(y)
        else:
            mask = np.asarray(mask, dtype=bool) & np.isfinite(y)
        n_valid = int(mask.sum())
        if n_valid == 0:
            self.n_used = 0
            self.rows_used = ()
            self.y_innov[:] = 0.0
            return False
        if n_valid == self.m and self.m <= 2 and self._r_diag:
            return self._update_full(y, d)
        return self._update_rows(y, np.flatnonzero(mask), d)

    def _update_full(self, y, d) -> bool:
        """Fast path: all rows valid, m <= 2, diagonal R."""
        Ct, C, P = self.Ct, self.Ct.T, self.P
        PCt, S, K = self.PCt, self.S, self.K
        P.dot(Ct, out=PCt)
        C.dot(PCt, out=S)
        S += self.R
        Sinv = self._Sinv
        if self.m == 1:
            s = S[0, 0]
            if not s > 0.0:
                return self._update_rows(y, np.arange(self.m), d)
            Sinv[0, 0] = 1.0 / s
        else:
            (a, b), (c, e) = S.tolist()
            b = 0.5 * (b + c)
            det = a * e - b * b
            if not (a > 0.0 and det > 0.0):
                return self._update_rows(y, np.arange(self.m), d)
            Sinv[0, 0] = e / det
            Sinv[1, 1] = a / det
            Sinv[0, 1] = Sinv[1, 0] = -b / det
        np.dot(PCt, Sinv, out=K)  # (6.1)
        inn = self.y_innov
        np.dot(C, self.x, out=self._yhat)
        np.subtract(y, self._yhat, out=inn)
        if d is not None:
            inn -= d
        np.dot(K, inn, out=self._dx)
        self.x += self._dx  # (6.2)
        # (6.3) in Joseph form
        np.dot(K, C, out=self._KC)
        np.subtract(self._I, self._KC, out=self._IKC)
        self._IKC.dot(P, out=self._T)
        self._T.dot(self._IKC.T, out=self._Pn)
        np.multiply(K, self._sqrt_r, out=self._KR)
        self._KR.dot(self._KR.T, out=self._T)
        self._Pn += self._T
        np.add(self._Pn, self._Pn.T, out=P)
        P *= 0.5
        self.n_used = self.m
        self.rows_used = tuple(range(self.m))
        return True

    def _update_rows(self, y, rows, d) -> bool:
        """General path (a subset of rows, full R, or m > 2): allocates, Cholesky solve."""
        rows = np.asarray(rows)
        C = self.Ct.T[rows]
        R = self.R[np.ix_(rows, rows)]
        P = self.P
        PCt = P @ C.T
        S = C @ PCt + R
        S = 0.5 * (S + S.T)
        try:
            if len(rows) == 1:
                if not S[0, 0] > 0.0:
                    raise np.linalg.LinAlgError("S not positive")
                K = PCt / S[0, 0]
            else:
                K = scipy.linalg.cho_solve(scipy.linalg.cho_factor(S), PCt.T).T
        except (np.linalg.LinAlgError, ValueError):
            self.n_used = 0
            self.rows_used = ()
            self.y_innov[:] = 0.0
            return False
        inn = y[rows] - C @ self.x
        if d is not None:
            inn = inn - np.asarray(d, dtype=float)[rows]
        self.x += K @ inn
        IKC = self._I - K @ C
        P_new = IKC @ P @ IKC.T + K @ R @ K.T
        self.P[:] = 0.5 * (P_new + P_new.T)
        # expose the used rows in the full-size buffers (unused rows zero)
        self.y_innov[:] = 0.0
        self.y_innov[rows] = inn
        self.K[:] = 0.0
        self.K[:, rows] = K
        self.PCt[:] = 0.0
        self.PCt[:, rows] = PCt
        self.S[:] = 0.0
        self.S[np.ix_(rows, rows)] = S
        self.n_used = len(rows)
        self.rows_used = tuple(int(r) for r in rows)
        return True

    # ------------------------------------------------------------------ time update
    def time_update(self, bu=None) -> None:
        """(6.4)-(6.5): x = A x + B u, P = A P A^T + Q; ``bu`` is the known input term B u(k)."""
        A, P, T = self.A, self.P, self._T
        A.dot(self.x, out=self._xp)
        if bu is not None:
            self._xp += bu
        self.x[:] = self._xp
        A.dot(P, out=T)
        T.dot(A.T, out=self._Pn)
        self._Pn += self.Q
        np.add(self._Pn, self._Pn.T, out=P)
        P *= 0.5

    def predict(self, bu=None) -> None:  # filterpy name
        self.time_update(bu)

    def update(self, y, mask=None, d=None) -> bool:  # filterpy name
        return self.measurement_update(y, mask, d)


class AugmentedKalman(KalmanFilter):
    """The filter of an :class:`AugmentedModel`, with the LTV sigma column set in place from u(k).

    Use :meth:`step` (measurement update with y(k), then time update to k+1) or the two thesis
    steps with :meth:`set_input` first.
    """

    def __init__(self, model: AugmentedModel, x0=None, P0=None) -> None:
        super().__init__(model.A, model.C, model.Q, model.R, x0, P0)
        self.model = model
        self.has_sigma = model.has_sigma
        self.s = model.sigma_index
        self._Bu = np.array(model.Bu[:, 0])
        self._Du = np.array(model.Du[:, 0])
        self._B = np.array(model.B[:, 0])
        self._D = np.array(model.D[:, 0])
        self._bu = np.zeros(self.n)
        self._du = np.zeros(self.m)
        self._bu_active = not self.has_sigma
        if self.has_sigma:
            self._Acol = self.A[:, self.s]  # views, written in place every step
            self._Crow = self.Ct[self.s]
        else:
            self._du_list = self._D.tolist()  # fast path: D u(k) as Python floats
        self.u = 0.0

    def set_input(self, u: float) -> None:
        """Put the command deviation u(k) into A(k), C(k) (6.14)-(6.15) or into B u, D u (6.10)-(6.11)."""
        self.u = u
        self._du_scale = 0.0 if self.has_sigma else u
        if self.has_sigma:
            np.multiply(self._Bu, u, out=self._Acol)
            self.A[self.s, self.s] = 1.0
            np.multiply(self._Du, u, out=self._Crow)
        else:
            np.multiply(self._B, u, out=self._bu)
            np.multiply(self._D, u, out=self._du)

    def measurement_update(self, y, mask=None, d=None) -> bool:
        if d is None and not self.has_sigma:
            d = self._du
        return super().measurement_update(y, mask, d)

    def time_update(self, bu=None) -> None:
        if bu is None and not self.has_sigma:
            bu = self._bu
        super().time_update(bu)

    def step(self, u: float, y, mask=None) -> bool:
        """One sample: A(k), C(k) from u(k); measurement update with y(k); time update to k+1.

        Returns whether the measurement update used any row. With all rows finite (and m <= 2,
        diagonal R) this runs :meth:`fast_step`; otherwise the general two-step path. Use the
        two thesis steps directly if you need x(k|k), P(k|k) (the estimator does)."""
        if mask is None and self._fast_ok:
            vals = y.tolist() if isinstance(y, np.ndarray) else list(y)
            if math.isfinite(sum(vals)):
                self.fast_step(u, vals)
                return True
        self.set_input(u)
        ok = self.measurement_update(y, mask)
        self.watch_post = self._watch_from_general(ok)
        self.time_update()
        return ok

    def fast_step(self, u: float, y: list[float]) -> None:
        """:meth:`set_input`, :meth:`measurement_update` and :meth:`time_update` in one call, with
        all m (<= 2) rows of y valid and finite. Same algebra, fused: with F = A(k)(I - K C(k))
        and G = A(k) K R^1/2, P(k+1|k) = F P F^T + G G^T + Q is A(k) times the Joseph form
        P(k|k) times A(k)^T plus Q, and x(k+1|k) = F x + A(k) K (y - D u) (+ B u). One product
        L [P 0 x; 0 I e~] with L = [F | G] gives both. The m x m solve runs in Python floats.

        Afterwards ``watch_post`` holds, for each index in ``watch``, (x_i(k|k), P_ii(k|k),
        x_i(k|k) - x_i(k|k-1), var of that increment = K_i S K_i^T)."""
        self.set_input(u)
        W, Ct = self._W, self.Ct
        self.CtT.dot(self._Ztop, out=W)  # [C P | 0 | C x]
        Wl = W.tolist()
        S = self._Wcp.dot(Ct).tolist()
        N1 = self.n + self.m
        du = self._du_list
        sc = self._du_scale
        Sinv = self._Sinv
        inn = self.y_innov
        if self.m == 2:
            (a, b), (c, e) = S
            a += self._r0
            e += self._r1
            b = 0.5 * (b + c)
            det = a * e - b * b
            if not (a > 0.0 and det > 0.0):
                return self._slow_step(y)
            i00, i11, i01 = e / det, a / det, -b / det
            Sinv[0, 0] = i00
            Sinv[1, 1] = i11
            Sinv[0, 1] = Sinv[1, 0] = i01
            e0 = y[0] - Wl[0][N1] - du[0] * sc
            e1 = y[1] - Wl[1][N1] - du[1] * sc
            inn[0] = e0
            inn[1] = e1
            self._etil[0] = y[0] - du[0] * sc  # y - D u
            self._etil[1] = y[1] - du[1] * sc
            self.S[0, 0], self.S[0, 1], self.S[1, 0], self.S[1, 1] = a, b, b, e
            post = []
            for i in self.watch:
                c0, c1 = Wl[0][i], Wl[1][i]  # row i of P C^T
                k0, k1 = c0 * i00 + c1 * i01, c0 * i01 + c1 * i11  # row i of K
                dx = k0 * e0 + k1 * e1
                v = k0 * c0 + k1 * c1  # K_i S K_i^T = K_i (P C^T)_i
                post.append((self.x[i] + dx, self.P[i, i] - v, dx, v))
        else:
            a = S[0][0] + self._r0
            if not a > 0.0:
                return self._slow_step(y)
            Sinv[0, 0] = 1.0 / a
            e0 = y[0] - Wl[0][N1] - du[0] * sc
            inn[0] = e0
            self._etil[0] = y[0] - du[0] * sc
            self.S[0, 0] = a
            post = []
            for i in self.watch:
                c0 = Wl[0][i]
                k0 = c0 / a
                dx = k0 * e0
                v = k0 * c0
                post.append((self.x[i] + dx, self.P[i, i] - v, dx, v))
        self.watch_post = post
        Kt = self._Kt
        Sinv.dot(self._Wcp, out=Kt)  # K^T = S^-1 C P  (6.1)
        A = self.A
        Kt.dot(A.T, out=self._Ltg)  # (A K)^T
        Ct.dot(self._Ltg, out=self._CAK)
        np.subtract(A.T, self._CAK, out=self._Ltf)  # F^T = A^T - C^T (A K)^T
        self._Lt.T.dot(self._Z, out=self._H)  # [F P | A K R | F x + A K (y - D u)]
        Pn = self._Pn
        self._Hp.dot(self._Lt, out=Pn)  # F P F^T + A K R K^T A^T
        Pn *= 0.5
        P = self.P
        np.add(Pn, Pn.T, out=P)
        for i, j, q in self._q_items:
            P[i, j] += q
        if self._bu_active:
            self._Hx += self._bu
        self.x[:] = self._Hx
        self.n_used = self.m
        self.rows_used = self._all_rows

    def _slow_step(self, y) -> None:
        ok = self.measurement_update(np.asarray(y, dtype=float))
        self.watch_post = self._watch_from_general(ok)
        self.time_update()

    def _watch_from_general(self, ok: bool) -> list[tuple[float, float, float, float]]:
        """watch_post after a general measurement update (x, P now hold the posterior)."""
        out = []
        for i in self.watch:
            if ok:
                ki = self.K[i]
                dx = float(ki @ self.y_innov)
                v = float(ki @ self.PCt[i])
            else:
                dx, v = 0.0, 0.0
            out.append((float(self.x[i]), float(self.P[i, i]), dx, v))
        return out


def finite_psd(P: np.ndarray, tol: float = 0.0) -> bool:
    """True if P is finite, symmetric and has no eigenvalue below -tol * max|eig|."""
    if not np.all(np.isfinite(P)) or not np.array_equal(P, P.T):
        return False
    w = np.linalg.eigvalsh(P)
    return bool(w.min() >= -tol * max(1.0, abs(w).max()))


def sqrt_or_zero(v: float) -> float:
    return math.sqrt(v) if v > 0.0 else 0.0
