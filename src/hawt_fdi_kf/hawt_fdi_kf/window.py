"""The Kalman filter over a moving time window (thesis section 6.3), estimator ``window``.

The problem (6.38)-(6.41): over the window of the last w samples j = s..k (s = k - w + 1) find the
augmented states x(s), ..., x(k+1) (plant states and wind, (6.35)-(6.36)) and ONE pitch gain
sigma, constant in the window, minimizing ||L^-1 (F xi - m)||^2 for

    xhat(s|s-1) = x(s) + S u~(s)                      (the prior, S S^T = P(s|s-1))
    y(j)        = C x(j) + D u(j) sigma + R^1/2 v~(j)
    0           = A x(j) - x(j+1) + B u(j) sigma + Q^1/2 w~(j)

with Q = q diag(Q_diag) on the plant states (6.42) and Q_vw on the wind. sigma-hat(k) is the last
element of xi(k); the wind estimate published at sample k is x(k) of xi(k), the filtered estimate
given the window and sigma-hat(k). The thesis solves (6.39) with a dense QR, O(w^3) per sample
(6.44). Here:

* The state columns of F and the weights L are the same for every window once the prior's
  covariance is the stationary one, P(s|s-1) = Pbar (the fixed point of the Riccati recursion
  the thesis propagates through R_bar_{k-w+2}(k) = S(k-w+2|k-w+1)^-1; used from k = 0). Their QR
  factorization is the stationary Kalman filter (gain Kbar, innovation covariance Sbar = L_S
  L_S^T, Phi = A (I - Kbar C)), computed ONCE. Only the sigma column and the right-hand side
  change as the window slides.
* In that factorization the whitened residual of sample j for a given sigma is
  W e(j) = p(j) - sigma q(j), W = L_S^-1, with p(j) = W a(j) - H_{j-s} delta(s),
  q(j) = W g(j) - H_{j-s} gamma(s), H_i = W C Phi^i. a(j), g(j) are the innovations of two
  full-history filters (the data alone, and the input alone), updated once per sample in O(n^2);
  delta(s), gamma(s) the prior's offset from them at the window start, also O(n^2) per slide.
  So sigma-hat = (q . p) / (q . q), var(sigma-hat) = 1 / (q . q): two (w m x n) products with the
  precomputed H stack, O(w n m) per sample, m = 2, instead of O(w^3 n^3).
* The prior of the next window is the one-step predictor xhat(s+1|s) (the thesis's (6.41):
  "taken from x(k-w+2)") with sigma-hat(k): the estimates of the states are thereby a Kalman
  filter w samples behind, driven by the window's sigma.

A missing or non-finite measurement row is replaced by its prediction (zero innovation, the
window's form of the KF's skipped row; counted in ``rows_skipped``); a non-finite command holds
the last valid one; a stale stamp is stepped and counted; a non-finite output resets the filter.
The pure-Python originals of the compiled kernels (``.py_func``) and the dense QR solution of
(6.38) in the tests are the references.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
import scipy.linalg
from hawt_common.config import ConfigError
from hawt_fdi_common.alarm import AlarmState
from hawt_fdi_common.detectors import ThresholdDetector
from hawt_fdi_common.estimator import Output, Sample, output_of
from hawt_fdi_common.guard import Guard, GuardSettings, command_deviation

from hawt_fdi_kf.augmented import augment, estimator_series, r_smn
from hawt_fdi_kf.estimator import COUNTER_NAMES
from hawt_fdi_kf.schema import check_threshold

OUTPUT_KEYS = (
    "wind_speed",
    "wind_speed_std",
    "pitch_gain",
    "pitch_gain_std",
    "pitch_gain_filtered",  # the low-pass (6.43) the alarm watches
    "innovation_rotor_speed",
    "innovation_acc_nodding",
)
INFO_MIN = 1e-12  # below this information about sigma (no excitation) sigma-hat is held
_isfinite = math.isfinite
_NAN = math.nan


@dataclass(frozen=True)
class WindowModel:
    """The stationary factorization of the window problem: model, filter and H stack."""

    A: np.ndarray  # (n, n) augmented [plant; wind]
    Bu: np.ndarray  # (n,) pitch input column
    C: np.ndarray  # (m, n)
    Du: np.ndarray  # (m,)
    Q: np.ndarray
    R: np.ndarray
    w: int
    wind_index: int
    P: np.ndarray  # Pbar = P(k|k-1), stationary
    K: np.ndarray  # Kbar: x(k|k) = x(k|k-1) + K e(k)
    W: np.ndarray  # L_S^-1, Sbar = L_S L_S^T
    Phi: np.ndarray  # A (I - K C)
    AK: np.ndarray  # A K
    bt: np.ndarray  # Bu - A K Du
    IKC: np.ndarray  # I - K C
    Pf: np.ndarray  # P(k|k) = (I - K C) Pbar
    H: np.ndarray  # (w m, n): rows i m .. i m + m - 1 = W C Phi^i
    Phipow: np.ndarray  # (w, n, n): Phi^i


def window_model(
    A: np.ndarray,
    Bu: np.ndarray,
    C: np.ndarray,
    Du: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    w: int,
    wind_index: int,
) -> WindowModel:
    """Factorize the window problem once: stationary filter (DARE), whitening, H and Phi^i."""
    n, m = A.shape[0], C.shape[0]
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
    P = 0.5 * (P + P.T)
    S = C @ P @ C.T + R
    K = np.linalg.solve(S, C @ P).T
    Ls = np.linalg.cholesky(S)
    W = scipy.linalg.solve_triangular(Ls, np.eye(m), lower=True)
    IKC = np.eye(n) - K @ C
    Phi = A @ IKC
    Phipow = np.empty((w, n, n))
    H = np.empty((w * m, n))
    M = np.eye(n)
    for i in range(w):
        Phipow[i] = M
        H[i * m : (i + 1) * m] = W @ C @ M
        M = Phi @ M
    return WindowModel(
        *(np.ascontiguousarray(a, dtype=float) for a in (A, Bu, C, Du, Q, R)),
        w,
        wind_index,
        P,
        K,
        W,
        Phi,
        A @ K,
        Bu - A @ K @ Du,
        IKC,
        IKC @ P,
        H,
        Phipow,
    )


@numba.njit(cache=True)
def _impute(st: np.ndarray, wm: tuple, y: np.ndarray, u: float, nw: int, sig: float) -> int:
    """Replace the non-finite rows of y by their prediction; return how many were replaced."""
    C, Du, Phipow = wm[2], wm[3], wm[15]
    z, zeta, delta, gamma = st[0], st[1], st[2], st[3]
    bad = 0
    for r in range(y.shape[0]):
        if not np.isfinite(y[r]):
            bad += 1
    if bad == 0:
        return 0
    xp = Phipow[nw - 1] @ (delta - sig * gamma) + z + sig * zeta
    for r in range(y.shape[0]):
        if not np.isfinite(y[r]):
            y[r] = C[r] @ xp + Du[r] * sig * u
    return bad


@numba.njit(cache=True)
def _push(
    bufs: np.ndarray, ubuf: np.ndarray, pos: int, a: np.ndarray, g: np.ndarray, u: float
) -> None:
    """Write W a(k), W g(k), u(k) at ring position ``pos`` and ``pos + w`` (see window_step)."""
    w = ubuf.shape[0] // 2
    for r in range(a.shape[0]):
        bufs[0, pos, r] = bufs[0, pos + w, r] = a[r]
        bufs[1, pos, r] = bufs[1, pos + w, r] = g[r]
    ubuf[pos] = ubuf[pos + w] = u


@numba.njit(cache=True)
def window_step(
    st: np.ndarray,
    bufs: np.ndarray,
    ubuf: np.ndarray,
    cnt: np.ndarray,
    wm: tuple,
    out: np.ndarray,
    y: np.ndarray,
    u: float,
) -> int:
    """One sample k: sigma-hat(k) and x(k|k) of the window problem, then slide.

    ``st`` rows: z, zeta (full-history filters at k), delta, gamma (the prior's offset at the
    window start s); ``bufs`` (2, 2w, m): W a(j), W g(j) (each sample written twice, at j mod w
    and j mod w + w, so the window is one contiguous slice), ``ubuf`` (2w,) u(j); ``cnt`` [k,
    rows replaced]; ``out``: sigma-hat, var(sigma-hat), x_wind(k|k), its variance, e(k) (m).
    ``y`` (deviations, NaN: missing) and u(k). Returns the number r of finite rows of y (before
    imputing), or -1 - r if sigma-hat is held: the window is not full yet (k < w - 1, sigma-hat
    stays at its start value 1) or holds no information about sigma (no excitation).
    """
    C, Du, W, K, Phi = wm[2], wm[3], wm[8], wm[9], wm[10]
    AK, bt, IKC, Pf, H, Phipow = wm[11], wm[12], wm[13], wm[14], wm[16], wm[15]
    w, m, iw = ubuf.shape[0] // 2, y.shape[0], wm[7]
    z, zeta, delta, gamma = st[0], st[1], st[2], st[3]
    k = cnt[0]
    nw = min(k + 1, w)
    sig_prev = out[0]
    bad = _impute(st, wm, y, u, nw, sig_prev)
    cnt[1] += bad
    _push(bufs, ubuf, k % w, W @ (y - C @ z), W @ (Du * u + C @ zeta), u)
    start = (k + 1 - nw) % w
    Hw = H[: nw * m]
    p = bufs[0, start : start + nw].copy().reshape(nw * m) - Hw @ delta
    q = bufs[1, start : start + nw].copy().reshape(nw * m) - Hw @ gamma
    info = q @ q
    status = m - bad
    held = not (info > INFO_MIN and nw == w)
    sig = sig_prev if held else (q @ p) / info
    if held:  # sigma-hat taken as known for the states (no sigma term in their variance)
        info, status = INFO_MIN, -1 - status
    Pn = Phipow[nw - 1]
    xp = Pn @ (delta - sig * gamma) + z + sig * zeta
    e = y - C @ xp - Du * (sig * u)
    xf = xp + K @ e
    beta = IKC @ (zeta - Pn @ gamma) - K @ Du * u
    out[0], out[1] = sig, 1.0 / info
    out[2], out[3] = xf[iw], Pf[iw, iw] + (0.0 if held else beta[iw] * beta[iw] / info)
    out[4 : 4 + m] = e
    z[:] = Phi @ z + AK @ y
    zeta[:] = Phi @ zeta + bt * u
    if nw == w:  # the next window starts at s + 1: its prior xhat(s+1|s) with sigma-hat(k)
        us = ubuf[start]
        delta[:] = Phi @ delta + bt * (sig * us)
        gamma[:] = Phi @ gamma + bt * us
    cnt[0] = k + 1
    return status


class WindowFilter:
    """The arrays of one window filter and :func:`window_step` bound to them (as
    :class:`~hawt_fdi_kf.kalman.AugmentedKalman`): write y(k) into :attr:`y`, call
    :attr:`step_u` with u(k), read :attr:`out`."""

    def __init__(self, model: WindowModel, x0: np.ndarray | None = None) -> None:
        n, m, w = model.A.shape[0], model.C.shape[0], model.w
        self.model = model
        self.x0 = np.zeros(n) if x0 is None else np.array(x0, dtype=float).reshape(n)
        self.st = np.zeros((4, n))
        self.bufs = np.zeros((2, 2 * w, m))
        self.ubuf = np.zeros(2 * w)
        self.cnt = np.zeros(2, dtype=np.int64)
        self.out = np.zeros(4 + m)
        self.y = np.zeros(m)
        self.wm = (model.A, model.Bu, model.C, model.Du, model.Q, model.R, w, model.wind_index,
                   model.W, model.K, model.Phi, model.AK, model.bt, model.IKC, model.Pf,
                   model.Phipow, model.H)  # fmt: skip
        self.reset()
        self.step_u = functools.partial(
            window_step, self.st, self.bufs, self.ubuf, self.cnt, self.wm, self.out, self.y
        )

    def reset(self) -> None:
        """Back to the prior x0 with Pbar at k = 0 (in place: :attr:`step_u` stays bound)."""
        self.st[:] = 0.0
        self.st[2] = self.x0  # delta(0) = x0 - z(0), z(0) = 0
        self.bufs[:] = 0.0
        self.ubuf[:] = 0.0
        self.cnt[:] = 0
        self.out[:] = 0.0
        self.out[0] = 1.0  # sigma-hat before any information


def model_from_config(cfg: dict[str, Any]) -> WindowModel:
    """The window model of ``cfg["estimators"]["window"]`` (MIMO measurements, as in 6.3)."""
    wc = cfg["estimators"]["window"]
    R = wc["R_scale"] * r_smn(cfg, "mimo")
    aug = augment(estimator_series(cfg), "mimo", wc["Q_vw"], R)
    n = aug.n_plant
    if len(wc["Q_diag"]) != n:
        raise ConfigError(
            f"estimators.window.Q_diag: expected {n} positive numbers (one per plant state), "
            f"found {len(wc['Q_diag'])}"
        )
    Q = np.array(aug.Q, dtype=float)
    Q[:n, :n] = wc["q"] * np.diag(np.asarray(wc["Q_diag"], dtype=float))
    return window_model(aug.A, aug.Bu[:, 0], aug.C, aug.Du[:, 0], Q, aug.R, wc["w"], n)


@dataclass
class WindowShell:
    """What the moving-window estimators (the window KF of 6.3, the SLS of 6.4) share around
    their solver: the schema block ``estimators.<kind>``, the shared
    :class:`~hawt_fdi_common.guard.Guard`, the counters, and the thesis's alarm: the low-pass
    (6.43) of sigma-hat under a threshold with hysteresis
    (:class:`~hawt_fdi_common.detectors.ThresholdDetector`). A subclass gives ``kind``,
    :meth:`build_model`, ``__post_init__`` (its filter, ``_y``, ``m``), :meth:`_solve` and
    :meth:`_window_outputs`."""

    model: Any
    Omega_bar: float
    theta_bar: float
    V_bar: float
    filter_gain: float  # (6.43): sigma_filt(k+1) = (1 - g) sigma_filt(k) + g sigma-hat(k)
    detector_args: dict[str, float]
    guard_settings: GuardSettings
    counters: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTER_NAMES, 0))

    kind = "window"
    output_keys = OUTPUT_KEYS

    @staticmethod
    def build_model(cfg: dict[str, Any]) -> Any:
        """The solver's model from a validated scenario."""
        raise NotImplementedError

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> WindowShell:
        """The estimator of ``cfg["estimators"][cls.kind]`` of a validated scenario."""
        wc = cfg["estimators"][cls.kind]
        check_threshold(wc, f"estimators.{cls.kind}")
        t, th = cfg["turbine"], wc["threshold"]
        det = {"threshold_raise": th["raise"], "threshold_clear": th["clear"], "hold": th["hold"]}
        return cls(
            cls.build_model(cfg),
            t["Omega_r"],
            t["theta_p"],
            t["V_w"],
            wc["filter_gain"],
            det,
            GuardSettings.from_config(cfg),
        )

    def reset(self) -> None:
        """Re-initialise the window, the low-pass and the detector."""
        self.filter.reset()
        self.detector = ThresholdDetector(**self.detector_args)
        self.sigma_filt = 1.0
        self.last_u = 0.0
        self._last_good: tuple[float, ...] | None = None
        self._initial = (self.V_bar, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0)
        self.guard.reset()
        self._alarm = self._detector_alarm = AlarmState(detector=ThresholdDetector.name)

    def step(self, sample: Sample) -> Output:
        """One sample in, one :class:`Output` out (the node's entry; :meth:`advance` computes)."""
        return output_of(self, sample)

    def _solve(self, pitch_command: float, u: float) -> int:
        """The solver's step on ``self._y``: finite rows r, or -1 - r when sigma-hat is held."""
        raise NotImplementedError

    def _window_outputs(self) -> tuple[float, float, float, float, float, float]:
        """(sigma-hat, its variance, wind state, its variance, innovations of both rows)."""
        raise NotImplementedError

    def advance(
        self, stamp: int, rotor_speed: float, acc_nodding: float, pitch_command: float
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """:meth:`step` without the wrappers (replay calls it directly: the same numbers).

        Every sample passes the shared :class:`~hawt_fdi_common.guard.Guard` as in the KF: a
        refused stamp leaves the window untouched (alarm ``input_invalid``); implausible or
        missing measurement rows are left to the solver (:meth:`_solve`); an implausible command
        is replaced by the last valid one; outputs out of bounds re-initialise the window. (No
        chi-square gate: the window solution has no one-step innovation covariance.)
        """
        c = self.counters
        c["samples"] += 1
        guard = self.guard
        admitted = guard.admit_stamp(stamp)
        if admitted == 0:
            c["skipped_updates"] += 1
            self._alarm = guard.rejected_alarm(self._alarm)
            return self._last_good or self._initial, self._alarm, False
        if admitted == 2:
            self._reinitialise(stamp * 1e-9)
        rotor_speed, acc_nodding, pc, bad = guard.clean(rotor_speed, acc_nodding, pitch_command)
        guard.observe_pitch(stamp * 1e-9, pc)  # an open pitch loop: not_observable (Guard)
        u = self.last_u = command_deviation(pc, self.theta_bar, self.last_u, c)
        y = self._y
        y[0] = rotor_speed - self.Omega_bar
        y[1] = acc_nodding
        status = self._solve(pc, u)
        rows = status if status >= 0 else -1 - status
        if status > 0:
            c["updates"] += 1
        else:
            c["skipped_updates"] += 1
        if rows != self.m:
            c["rows_skipped"] += self.m - rows
        return self._outputs(stamp, status > 0, bad > 0)

    def _reinitialise(self, t: float) -> None:
        """The window restarts at ``t`` [s] and re-converges (the alarm says so)."""
        self.counters["resets"] += 1
        self.filter.reset()
        self.sigma_filt = 1.0
        self.detector = ThresholdDetector(**self.detector_args)
        self.guard.reinitialised(t)

    def _outputs(
        self, stamp: int, updated: bool, rejected: bool
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """Values and alarm from the window outputs; a reset if they are not finite."""
        sg, vsg, xw, vw, e0, e1 = self._window_outputs()
        sf = self.sigma_filt + self.filter_gain * (sg - self.sigma_filt)
        values = (
            self.V_bar + xw,
            math.sqrt(vw) if vw > 0.0 else 0.0,
            sg,
            math.sqrt(vsg) if vsg > 0.0 else 0.0,
            sf,
            e0,
            e1,
        )
        diverged = not (_isfinite(sum(values)) and _isfinite(vw + vsg))
        if diverged:
            self.counters["non_finite_outputs"] += 1
        else:
            diverged = self.guard.out_of_bounds(values[0])
        if diverged:
            values = self._last_good or self._initial
            updated = False
        else:
            self._last_good = values
            self.sigma_filt = sf
        t = stamp * 1e-9
        if self.guard.seeing:  # the detector learns nothing from an open pitch loop
            self._detector_alarm = self.detector.update(t, values[4])
        alarm, reset = self.guard.verdict(t, self._detector_alarm, rejected, False, diverged)
        if reset:
            self._reinitialise(t)
        self._alarm = alarm
        return values, alarm, updated


@dataclass
class WindowEstimator(WindowShell):
    """The window KF of section 6.3 as an estimator: sigma-hat(k) over the last w samples, the
    wind x(k|k), and the alarm of :class:`WindowShell`."""

    kind = "window"
    build_model = staticmethod(model_from_config)

    def __post_init__(self) -> None:
        self.guard = Guard(self.guard_settings, self.counters, self.kind)
        self.filter = WindowFilter(self.model)
        self._y, self._out, self._step = self.filter.y, self.filter.out, self.filter.step_u
        self.m = self.model.C.shape[0]
        self.reset()

    def _solve(self, pitch_command: float, u: float) -> int:
        """One window step with the command deviation ``u``."""
        return self._step(u)  # finite rows r; -1 - r: no information about sigma

    def _window_outputs(self) -> tuple[float, float, float, float, float, float]:
        """The filter's output vector."""
        sg, vsg, xw, vw, e0, e1 = self._out.tolist()
        return sg, vsg, xw, vw, e0, e1
