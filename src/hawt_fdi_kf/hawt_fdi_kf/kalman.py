"""Discrete-time Kalman filter (6.1)-(6.6), written in the style of filterpy but allocation-light.

One cycle at sample k is the thesis' two steps:

* :meth:`KalmanFilter.measurement_update` (6.1)-(6.3): gain K(k), x(k|k), P(k|k);
* :meth:`KalmanFilter.time_update` (6.4)-(6.5): x(k+1|k), P(k+1|k).

Numerics: the covariance update is the Joseph form P = (I-KC) P (I-KC)^T + K R K^T (valid for any
gain, keeps P positive semidefinite), P is symmetrized after each update, and the innovation
covariance S is never inverted with a general inverse: 1x1 and 2x2 systems are solved by hand,
larger ones with a Cholesky factorization. Every product of the per-step path writes into
preallocated buffers (``np.dot(..., out=...)``). :meth:`AugmentedKalman.fast_step` evaluates the
same Joseph form fused with the time update on the joint covariance of (x, y) in five small
products per sample (see there), which makes it about three times faster than
``filterpy.kalman.KalmanFilter`` on the 12-state model (:func:`hawt_analysis.bench_kf.bench_filter`).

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
        self.P = np.eye(n) if P0 is None else np.array(P0, dtype=float).reshape(n, n)
        self.x = np.zeros(n)
        if x0 is not None:
            self.x[:] = np.array(x0, dtype=float).reshape(n)
        self._Pn = np.zeros((n, n))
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
        self._fast_ok = m <= 2 and self._r_diag
        self._r0 = float(self.R[0, 0])
        self._r1 = float(self.R[1, 1]) if m > 1 else 0.0
        self.watch_post: list[tuple[float, float, float, float]] = []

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

    Use :meth:`step` / :meth:`fast_step` (measurement update with y(k), then time update to k+1)
    or the two thesis steps with :meth:`set_input` first.

    The fused step carries the joint prior covariance of x and y0 = C0 x + v (C0 = C(k) without
    its u-dependent sigma column), Sigma = [[P, P C0^T], [C0 P, C0 P C0^T + R]], so that
    S, C P and the watched entries of P are read off it instead of being recomputed. Storage
    (ne = n + m; nq non-zero entries of a diagonal Q; nb = 1 for the known-input model ``wind``)::

        Z  (Nz, Nz+1)  = [[Sigma, 0, 0, 0, [x; C0 x + D u - y]], [0, I_nq, 0, 0, 0], [0, 0, I_m, 0, 0], [0, 0, 0, 0, u]]
        Lt (Nz, 2 ne)  = [Le^T | Le^T / 2],  Le = [Ce L2 | Ce Q^1/2 | [0; R^1/2] | Ce B],  Ce = [I; C0]
        AT (n+1, 2 ne) = [A0^T Ce^T; Bu^T Ce^T | same / 2]  (constant: A(k) = A0 + u Bu e_s^T)

    ``P``, ``x`` are views of Z, so the general two-step path of :class:`KalmanFilter` works on the
    same state (and marks Sigma for a refresh); ``A``, ``Ct`` hold A(k), C(k) of the last
    :meth:`set_input` (the general path), the fused step does not write them. Write ``P``/``x``
    only through the methods (a direct write would leave Sigma stale).
    """

    def __init__(self, model: AugmentedModel, x0=None, P0=None) -> None:
        super().__init__(model.A, model.C, model.Q, model.R, x0, P0)
        self.model = model
        n, m = self.n, self.m
        ne = n + m
        self.has_sigma = model.has_sigma
        self.s = model.sigma_index
        self._Bu = np.array(model.Bu[:, 0])
        self._Du = np.array(model.Du[:, 0])
        self._B = np.array(model.B[:, 0])
        self._D = np.array(model.D[:, 0])
        self._bu = np.zeros(n)
        self._du = np.zeros(m)
        self._bu_active = not self.has_sigma
        self.u = 0.0
        if self.has_sigma and self.s != n - 1:
            raise ValueError(
                f"AugmentedKalman: expected sigma as the last state {n - 1}, found {self.s}"
            )
        C0 = np.array(self.Ct.T)
        if self.has_sigma:
            C0[:, self.s] = 0.0
        self._C0 = C0
        self._Ce = np.vstack([np.eye(n), C0])
        Q = self.Q
        dq = np.diag(Q)
        if np.array_equal(Q, np.diag(dq)) and np.all(dq >= 0.0):
            q_idx = [int(i) for i in np.flatnonzero(dq)]
            self._q_items = []
        else:  # general Q: its entries are added to P after the product
            q_idx = []
            self._q_items = [(int(i), int(j), float(Q[i, j])) for i, j in zip(*np.nonzero(Q))]
        nq = len(q_idx)
        nb = 0 if self.has_sigma else 1
        Nz = ne + nq + m + nb
        self._Nz, self._ne, self._rb = Nz, ne, ne + nq + m
        Z = np.zeros((Nz, Nz + 1))
        for j in range(ne, ne + nq + m):
            Z[j, j] = 1.0
        Z[:n, :n] = self.P
        Z[:n, Nz] = self.x
        self._Z = Z
        self.P = Z[:n, :n]
        self.x = Z[:n, Nz]
        self._Sig = Z[:ne, :ne]
        self._zy = Z[n:ne, Nz]  # C0 x + D u - y
        CeT = self._Ce.T
        # AT = [A0^T Ce^T | half; u-row]: A(k)^T Ce^T = A0^T Ce^T + e_s u [Bu^T, (C0 Bu)^T], A0 = A(0)
        A0 = np.array(self.A)
        if self.has_sigma:
            A0[:, self.s] = 0.0
            A0[self.s, self.s] = 1.0
        AT = np.zeros((n + 1, 2 * ne))
        AT[:n, :ne] = A0.T @ CeT
        if self.has_sigma:
            AT[n, :ne] = np.concatenate([self._Bu, C0 @ self._Bu])
        AT[:, ne:] = 0.5 * AT[:, :ne]
        self._AT = AT
        Lt = np.zeros((Nz, 2 * ne))
        for j, i in enumerate(q_idx):
            qh = np.zeros(n)
            qh[i] = math.sqrt(float(dq[i]))
            Lt[ne + j, :ne] = qh @ CeT
        for j in range(m):
            Lt[ne + nq + j, n + j] = math.sqrt(max(float(self.R[j, j]), 0.0))
        if nb:
            Lt[self._rb, :ne] = self._B @ CeT
        Lt[:, ne:] = 0.5 * Lt[:, :ne]
        self._Lt = Lt
        self._LeT = Lt[:, :ne].T  # Le
        self._Lhalf = Lt[:, ne:]  # Le^T / 2
        # (Ce L2)^T = Y A(k)^T Ce^T, Y = [I - u e_s (K d)^T; -K^T]: rows :g0 of Y are those of I, so
        # rows :g0 of Lt are constant; rows g0: are [Y[g0:] | u Y[g0:, s]] AT
        g0 = self.s if self.has_sigma else n  # rows g0..ne of Sigma give C(k) P
        self._g0 = g0
        Lt[:g0] = AT[:g0]
        self._Lt_g = Lt[g0:ne]
        self._G = np.zeros((ne - g0, ne - g0))
        self._Gflat = self._G.reshape(-1)
        self._Yg = np.zeros((ne - g0, n + 1))
        self._Sg = Z[g0:ne, : n + 1]  # the last column is a placeholder, overwritten in _Yg
        self._H = np.zeros((ne, Nz + 1))  # Le Z = [.. | [x(k+1|k); C0 x(k+1|k)]]
        self._Hp = self._H[:, :Nz]
        self._Hx = self._H[:, Nz]
        self._Hxn = self._H[:n, Nz]
        self._M = np.zeros((ne, ne))
        self._du_list = [0.0] * m if self.has_sigma else self._D.tolist()
        self._Du_list = self._Du.tolist()
        self._Acol = self.A[:, self.s] if self.has_sigma else None
        # the products of the fused step, as bound methods and their arguments
        self._prods = (self._G.dot, self._Sg, self._Yg, self._Yg.dot, self._AT, self._Lt_g, self._LeT.dot, self._Z, self._H,
                       self._Hp.dot, self._Lhalf, self._M, self._Sig, self._M.T)  # fmt: skip
        self._dirty = True
        self.watch = ()

    @property
    def watch(self) -> tuple[int, ...]:
        """The states whose posterior the caller needs every step (see :meth:`fast_step`)."""
        return self._watch

    @watch.setter
    def watch(self, idx) -> None:
        self._watch = tuple(int(i) for i in idx)
        lo = min(self._watch + (self._g0,))
        self._lo = lo
        self._blk = self._Z[lo : self._ne, lo : self._ne]
        self._hxl = self._H[lo:, self._Nz]
        self._wj = tuple(i - lo for i in self._watch)

    def _sync(self) -> None:
        """Sigma and C0 x from P, x (after the general path or at start)."""
        Ce, n = self._Ce, self.n
        Sig = Ce @ self.P @ Ce.T
        Sig[n:, n:] += self.R
        np.add(Sig, Sig.T, out=self._Sig)
        self._Sig *= 0.5
        self._Hx[:] = Ce @ self.x
        self._dirty = False

    def set_input(self, u: float) -> None:
        """Put the command deviation u(k) into A(k), C(k) (6.14)-(6.15) or into B u, D u (6.10)-(6.11)."""
        self.u = u
        if self.has_sigma:
            s = self.s
            np.multiply(self._Bu, u, out=self._Acol)  # A(k) for the general path
            self.A[s, s] = 1.0
            np.multiply(self._Du, u, out=self.Ct[s])
        else:
            np.multiply(self._B, u, out=self._bu)
            np.multiply(self._D, u, out=self._du)

    def measurement_update(self, y, mask=None, d=None) -> bool:
        self._dirty = True
        if d is None and not self.has_sigma:
            d = self._du
        return super().measurement_update(y, mask, d)

    def time_update(self, bu=None) -> None:
        self._dirty = True
        if bu is None and not self.has_sigma:
            bu = self._bu
        super().time_update(bu)

    def step(self, u: float, y, mask=None) -> bool:
        """One sample: A(k), C(k) from u(k); measurement update with y(k); time update to k+1.

        Returns whether the measurement update used any row. With all rows finite (and m <= 2,
        diagonal R) this runs :meth:`fast_step`; otherwise the general two-step path."""
        u = float(
            u
        )  # a numpy scalar would make all the float arithmetic below numpy scalar arithmetic
        if mask is None and self._fast_ok:
            vals = y.tolist() if isinstance(y, np.ndarray) else [float(v) for v in y]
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
        all m (<= 2) rows of y valid and finite (Python floats, deviations).

        Same algebra as the two steps, in a handful of small products (each numpy call costs about
        a microsecond here, the flops are negligible). With C = C(k) = C0 + u d e_s^T, d = Du:

        * S = C P C^T + R, C P, C x and the watched rows of P C^T are combinations of entries of
          Sigma (and of [x; C0 x]), done in Python floats; S is solved in closed form (checked
          positive definite, else the general path runs); K^T = S^-1 C P (6.1);
        * Joseph form (6.3): (I - K C) P (I - K C)^T + K R K^T = [I, -K] Sigma_k [I, -K]^T, with
          Sigma_k = T Sigma T^T, T = [[I, 0], [u d e_s^T, I]], the joint covariance of x and y(k).
          This is an identity of the Joseph form (valid for any gain, no optimal-gain cancellation),
          a congruence of a PSD matrix. With (6.5) and L2 = A(k) [I, -K] T:
          P(k+1|k) = L2 Sigma L2^T + Q, and the next Sigma = Ce P(k+1|k) Ce^T + diag(0, R)
          = Le Z Le^T: one product for Le^T, one for Le Z (whose last column is
          [x(k+1|k); C0 x(k+1|k)], (6.2)+(6.4)), one for (Le Z)(Le^T / 2) = M, and Sigma = M + M^T
          (exactly symmetric; PSD up to rounding as a congruence of diag(Sigma, I, I)).

        Afterwards ``y_innov`` holds the innovation and ``watch_post`` holds, for each index in
        ``watch``, (x_i(k|k), P_ii(k|k), x_i(k|k) - x_i(k|k-1), var of that increment = K_i S K_i^T).
        (``S``, ``K``, ``PCt`` are only filled by :meth:`measurement_update`.)"""
        if self._dirty:
            self._sync()
        sig = self.has_sigma
        if sig:
            s = self.s
        else:
            self._Z[self._rb, self._Nz] = u
        B = self._blk.tolist()  # Sigma[lo:, lo:]
        hx = self._hxl.tolist()  # [x; C0 x][lo:]
        n, lo = self.n, self._lo
        zy = self._zy
        inn = self.y_innov
        post = []
        if self.m == 2:
            p0, p1 = n - lo, n + 1 - lo
            y0, y1 = y
            if sig:
                ps = s - lo
                d0, d1 = self._Du_list
                d0 *= u
                d1 *= u
                pss = B[ps][ps]
                a0, a1 = B[ps][p0], B[ps][p1]  # (P C0^T)[s]
                xs = hx[ps]
                sa = B[p0][p0] + 2.0 * d0 * a0 + d0 * d0 * pss
                sb = 0.5 * (B[p0][p1] + B[p1][p0]) + d0 * a1 + a0 * d1 + d0 * d1 * pss
                se = B[p1][p1] + 2.0 * d1 * a1 + d1 * d1 * pss
                z0 = hx[p0] - y0
                z1 = hx[p1] - y1
                e0 = -z0 - d0 * xs
                e1 = -z1 - d1 * xs
            else:
                du, sc = self._du_list, u
                sa, sb, se = B[p0][p0], 0.5 * (B[p0][p1] + B[p1][p0]), B[p1][p1]
                z0 = hx[p0] + du[0] * sc - y0
                z1 = hx[p1] + du[1] * sc - y1
                e0, e1 = -z0, -z1
            det = sa * se - sb * sb
            if not (sa > 0.0 and det > 0.0):
                return self._slow_step(u, y)
            i00, i11, i01 = se / det, sa / det, -sb / det
            zy[0] = z0
            zy[1] = z1
            inn[0] = e0
            inn[1] = e1
            for j in self._wj:
                r = B[j]
                c0, c1 = r[p0], r[p1]  # row i of P C^T
                if sig:
                    c0 += d0 * r[ps]
                    c1 += d1 * r[ps]
                k0, k1 = c0 * i00 + c1 * i01, c0 * i01 + c1 * i11  # row i of K
                dx = k0 * e0 + k1 * e1
                v = k0 * c0 + k1 * c1  # K_i S K_i^T = K_i (P C^T)_i^T
                post.append((hx[j] + dx, r[j] - v, dx, v))
            # rows g0.. of [I - u e_s (K d)^T; -K^T] = G Sigma[g0:ne, :n] (+ e_s^T)
            if sig:
                g10, g20 = -(i00 * d0 + i01 * d1), -(i01 * d0 + i11 * d1)  # -S^-1 (u d)
                g00, g01, g02 = d0 * g10 + d1 * g20, -(d0 * i00 + d1 * i01), -(d0 * i01 + d1 * i11)
                self._Gflat[:] = (g00, g01, g02, g10, -i00, -i01, g20, -i01, -i11)
                # column s of those rows: G Sigma[g0:ne, s] (+ 1)
                r0, r1, r2 = B[ps][ps], B[p0][ps], B[p1][ps]
                ys = (
                    1.0 + g00 * r0 + g01 * r1 + g02 * r2,
                    g10 * r0 - i00 * r1 - i01 * r2,
                    g20 * r0 - i01 * r1 - i11 * r2,
                )
            else:
                self._Gflat[:] = (-i00, -i01, -i01, -i11)
        else:
            p0 = n - lo
            (y0,) = y
            if sig:
                ps = s - lo
                d0 = self._Du_list[0] * u
                pss = B[ps][ps]
                a0 = B[ps][p0]
                sa = B[p0][p0] + 2.0 * d0 * a0 + d0 * d0 * pss
                z0 = hx[p0] - y0
                e0 = -z0 - d0 * hx[ps]
            else:
                sa = B[p0][p0]
                z0 = hx[p0] + self._du_list[0] * u - y0
                e0 = -z0
            if not sa > 0.0:
                return self._slow_step(u, y)
            i00 = 1.0 / sa
            zy[0] = z0
            inn[0] = e0
            for j in self._wj:
                r = B[j]
                c0 = r[p0] + d0 * r[ps] if sig else r[p0]
                k0 = c0 * i00
                dx = k0 * e0
                v = k0 * c0
                post.append((hx[j] + dx, r[j] - v, dx, v))
            if sig:
                g10 = -i00 * d0
                self._Gflat[:] = (d0 * g10, -d0 * i00, g10, -i00)
                r0, r1 = B[ps][ps], B[p0][ps]
                ys = (1.0 + d0 * g10 * r0 - d0 * i00 * r1, g10 * r0 - i00 * r1)
            else:
                self._Gflat[0] = -i00
        self.watch_post = post
        Gdot, Sg, Yg, Ydot, AT, Lt_g, Ldot, Z, H, Hdot, Lhalf, M, Sig, MT = self._prods
        Gdot(Sg, out=Yg)  # -K^T = -S^-1 C P  (6.1), and row s of Y
        if sig:
            Yg[0, s] = ys[0]
            # the u-row of AT: A(k)^T = A0^T + e_s u Bu^T
            if self.m == 2:
                Yg[0, n], Yg[1, n], Yg[2, n] = u * ys[0], u * ys[1], u * ys[2]
            else:
                Yg[0, n], Yg[1, n] = u * ys[0], u * ys[1]
        Ydot(AT, out=Lt_g)  # rows g0: of (Ce L2)^T, and / 2
        Ldot(Z, out=H)  # Le Z
        Hdot(Lhalf, out=M)  # (Le Z) (Le^T / 2)
        np.add(M, MT, out=Sig)  # Sigma(k+1|k)
        if self._q_items:
            self._q_general()
        self.x[:] = self._Hxn
        self.n_used = self.m
        self.rows_used = self._all_rows

    def _q_general(self) -> None:
        """Non-diagonal Q: add it to P, then rebuild Sigma from P."""
        P = self.P
        for i, j, q in self._q_items:
            P[i, j] += q
        self.x[:] = self._Hxn
        self._sync()

    def _slow_step(self, u: float, y) -> None:
        self.set_input(u)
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
