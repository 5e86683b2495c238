"""Fault detectors on the KF's sigma estimate, each giving an :class:`AlarmState` per sample.

* :class:`HoldHysteresis`: generic raise/clear logic with hold times (also used by the IMM);
* :class:`ThresholdDetector`: sigma_hat < threshold_raise held ``hold`` s (thesis, section 6.1.3);
* :class:`DerivativeDetector`: the numerical derivative (6.16) below a negative threshold;
* :class:`GainCusumDetector` (default, ``detector: cusum``): CUSUM (Basseville & Nikiforov, 2.2)
  of the exact per-sample log-likelihood ratio "sigma = 1 - shift" vs "sigma = 1" computed from
  sigma_hat and the normalized sigma increment z(k) = (sigma(k|k) - sigma(k|k-1)) / sqrt(K_s S K_s^T),
  weighting each sample by its information about sigma and accounting for the filter's own mean
  reversion; threshold from the target mean time between false alarms (Siegmund's approximation),
  model constants from a fault-free calibration run (:mod:`hawt_analysis.calibration_kf`);
* :class:`IncrementCusumDetector` (``cusum_z``): the earlier one-sided CUSUM on -z / sqrt(lrv) alone.
  z is white N(0, 1) when the filter's model holds, but after a gain drop it is negative only
  while sigma_hat moves (~6 s), so with a long-ARL threshold it misses about half of the faults.

Detector inputs per sample: ``update(t, sigma_hat, z)`` with t the sample time [s].
"""

from __future__ import annotations

import math

import numpy as np

from hawt_fdi_common.alarm import ERROR, OK, WARN, AlarmState

FAULT = "pitch_gain"
_isfinite = math.isfinite
_EPS_T = 1e-6


class HoldHysteresis:
    """Raise after ``raise_condition`` held ``raise_hold_s``, clear after ``clear_condition`` held
    ``clear_hold_s``.

    ``update(t, raise_condition, clear_condition) -> level``: OK -> WARN on the first sample with
    the raise condition (``onset_time`` = that t), WARN -> ERROR once it has held for
    ``raise_hold_s`` (t - onset >= hold), WARN -> OK if it stops before. In ERROR the level stays
    until the clear condition has held ``clear_hold_s``, then OK (onset reset). Times are the sample
    times passed in, so missing samples do not stretch the hold. ``Ts`` is only used to round holds.
    """

    def __init__(self, raise_hold_s: float, clear_hold_s: float, Ts: float = 0.1) -> None:
        self.raise_hold = max(0.0, float(raise_hold_s))
        self.clear_hold = max(0.0, float(clear_hold_s))
        self.Ts = Ts
        self.level = OK
        self.onset_time: float | None = None
        self._clear_since: float | None = None

    def reset(self) -> None:
        self.level = OK
        self.onset_time = None
        self._clear_since = None

    def update(self, t: float, raise_condition: bool, clear_condition: bool) -> int:
        if self.level == ERROR:
            if clear_condition:
                if self._clear_since is None:
                    self._clear_since = t
                if t - self._clear_since >= self.clear_hold - _EPS_T:
                    self.reset()
            else:
                self._clear_since = None
            return self.level
        if raise_condition:
            if self.onset_time is None:
                self.onset_time = t
            self.level = ERROR if t - self.onset_time >= self.raise_hold - _EPS_T else WARN
            self._clear_since = None
        else:
            self.level = OK
            self.onset_time = None
        return self.level


def _state(level: int, sigma_hat: float, onset: float | None, name: str, msg: str) -> AlarmState:
    if level == OK:
        return AlarmState(OK, "none", sigma_hat, None, "no fault", name)
    return AlarmState(level, FAULT, sigma_hat, onset, msg, name)


class ThresholdDetector:
    """sigma_hat below ``threshold_raise`` for ``hold`` s -> ERROR; above ``threshold_clear`` for
    ``hold`` s -> OK; WARN while below but before the hold elapsed."""

    name = "threshold"

    def __init__(
        self,
        threshold_raise: float = 0.8,
        threshold_clear: float = 0.9,
        hold: float = 0.5,
        Ts: float = 0.1,
    ) -> None:
        self.raise_ = threshold_raise
        self.clear = threshold_clear
        self.hh = HoldHysteresis(hold, hold, Ts)

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        lvl = self.hh.update(t, sigma_hat < self.raise_, sigma_hat > self.clear)
        return _state(
            lvl,
            sigma_hat,
            self.hh.onset_time,
            self.name,
            f"sigma_hat {sigma_hat:.3f} < {self.raise_}",
        )


class DerivativeDetector:
    """(6.16): d sigma_hat/dt = (sigma(k) - sigma(k-1)) / Ts below ``derivative_threshold`` [1/s]
    for ``hold`` s raises; the alarm clears when sigma_hat is above ``threshold_clear`` for ``hold``."""

    name = "derivative"

    def __init__(
        self,
        derivative_threshold: float = -1.0,
        threshold_clear: float = 0.9,
        hold: float = 0.0,
        Ts: float = 0.1,
    ) -> None:
        self.thr = derivative_threshold
        self.clear = threshold_clear
        self.Ts = Ts
        self.hh = HoldHysteresis(hold, hold, Ts)
        self._prev: tuple[float, float] | None = None
        self.derivative = 0.0

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        if self._prev is None or t <= self._prev[0]:
            d = 0.0
        else:
            d = (sigma_hat - self._prev[1]) / (t - self._prev[0])
        self._prev = (t, sigma_hat)
        self.derivative = d
        lvl = self.hh.update(t, d < self.thr, sigma_hat > self.clear)
        return _state(
            lvl,
            sigma_hat,
            self.hh.onset_time,
            self.name,
            f"d sigma_hat/dt {d:.3f} < {self.thr} 1/s",
        )


def siegmund_arl(h: float, mu: float, sd: float) -> float:
    """Siegmund's approximation of the CUSUM ARL for i.i.d. increments s ~ N(mu, sd^2) and
    threshold h (Basseville & Nikiforov, eq. 5.2.44)."""
    if sd <= 0:
        raise ValueError("sd must be positive")
    b = h / sd + 1.166
    m = mu / sd
    if abs(m) < 1e-12:
        return b * b
    return (math.exp(-2.0 * m * b) - 1.0 + 2.0 * m * b) / (2.0 * m * m)


def cusum_threshold(arl0_samples: float, shift: float) -> float:
    """h of the CUSUM g = max(0, g + shift*w - shift^2/2) on w ~ N(0, 1) under H0 (a mean shift
    ``shift`` of w under H1) with ARL0 = ``arl0_samples``, by bisection on Siegmund's formula."""
    mu, sd = -0.5 * shift * shift, shift
    lo, hi = 0.0, 1.0
    while siegmund_arl(hi, mu, sd) < arl0_samples:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if siegmund_arl(mid, mu, sd) < arl0_samples:
            lo = mid
        else:
            hi = mid
    return hi


def long_run_variance(x: np.ndarray, max_lag: int | None = None) -> float:
    """Long-run variance (sum of autocovariances, Bartlett window) of a stationary sequence: the
    variance that replaces var(x) in random-walk/CUSUM formulas when x is autocorrelated."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)] - np.mean(x[np.isfinite(x)])
    n = len(x)
    L = (
        max_lag
        if max_lag is not None
        else int(min(n - 1, max(10, 4 * (n / 100.0) ** (2.0 / 9.0) * 10)))
    )
    g0 = float(x @ x) / n
    s = g0
    for lag in range(1, L + 1):
        s += 2.0 * (1.0 - lag / (L + 1.0)) * float(x[lag:] @ x[:-lag]) / n
    return max(s, 1e-12)


class IncrementCusumDetector:
    """One-sided CUSUM on w = -z / sqrt(lrv): g = max(0, g + shift*w - shift^2/2).

    ``shift`` is the mean of w after the fault (in units of its long-run std), ``lrv`` the
    long-run variance of z without fault (1.0 for a consistent filter), ``mtbfa_hours`` the target
    mean time between false alarms, from which h = :func:`cusum_threshold` (ARL0 = mtbfa / Ts).
    ERROR when g > h (onset = last time g was 0, the CUSUM change-time estimate), WARN when
    g > ``warn_fraction`` h. The alarm clears when sigma_hat is above ``threshold_clear`` for
    ``hold`` s; then g restarts from 0.
    """

    name = "cusum_z"

    def __init__(
        self,
        mtbfa_hours: float = 1000.0,
        shift: float = 1.0,
        lrv: float = 1.0,
        Ts: float = 0.1,
        threshold_clear: float = 0.9,
        hold: float = 0.5,
        warn_fraction: float = 0.5,
    ) -> None:
        self.shift = shift
        self.scale = 1.0 / math.sqrt(lrv)
        self.Ts = Ts
        self.arl0 = mtbfa_hours * 3600.0 / Ts
        self.h = cusum_threshold(self.arl0, shift)
        self.warn = warn_fraction * self.h
        self.clear = threshold_clear
        self.hh = HoldHysteresis(0.0, hold, Ts)
        self.g = 0.0
        self._zero_time: float | None = None

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        if self.hh.level == ERROR:
            lvl = self.hh.update(t, False, sigma_hat > self.clear)
            if lvl == OK:
                self.g = 0.0
                self._zero_time = None
            else:
                return _state(
                    ERROR,
                    sigma_hat,
                    self.hh.onset_time,
                    self.name,
                    f"CUSUM {self.g:.2f} > h {self.h:.2f}",
                )
        w = -z * self.scale if math.isfinite(z) else 0.0
        g = self.g + self.shift * w - 0.5 * self.shift * self.shift
        if g <= 0.0:
            g = 0.0
            self._zero_time = t
        self.g = g
        if g > self.h:
            self.hh.update(t, True, False)
            self.hh.onset_time = self._zero_time if self._zero_time is not None else t
            return _state(
                ERROR, sigma_hat, self.hh.onset_time, self.name, f"CUSUM {g:.2f} > h {self.h:.2f}"
            )
        if g > self.warn:
            return _state(
                WARN, sigma_hat, self._zero_time, self.name, f"CUSUM {g:.2f} > {self.warn:.2f}"
            )
        return _state(OK, sigma_hat, None, self.name, "")


# Calibrated on 10 h of fault-free operation (default scenario: standard noise, default wind, Psi
# 2e-4, Q_vw 0.08, R_scale 1; hawt_analysis.calibration_kf.calibrate_from_simulation, seeds 100-109).
CAL_BETA = 119.0  # 1 / P_eff: E[z(k) | past] = (1 - sigma(k-1|k-1)) * beta * sqrt(v_sigma(k))
CAL_Z_VAR = 0.236  # var(z) about that mean (the filter is pessimistic: R_smn > actual noise)
CAL_MEAN_VSG = 2.0e-4  # E[v_sigma] = E[K_s S K_s^T], mean information per sample


class GainCusumDetector:
    """CUSUM of the log-likelihood ratio H1 "sigma = nominal - shift" vs H0 "sigma = nominal" on z.

    Model (fault-free calibration, :mod:`hawt_analysis.calibration_kf`): the sigma increment of the
    filter is dsg(k) = sigma(k|k) - sigma(k-1|k-1) = K_s e(k) (the sigma state is a random walk,
    so sigma(k|k-1) = sigma(k-1|k-1)), z(k) = dsg / sqrt(v(k)) with v = K_s S K_s^T, hence
    sqrt(v(k)) = dsg / z. For a scalar regressor the innovation mean is h (sigma - sigma(k|k-1)), so

        z(k) ~ N(m(k), var_z),   m(k) = (sigma_true - sigma(k-1|k-1)) * beta * sqrt(v(k))

    with beta ~ 1 / P_sigma. sqrt(v(k)) is the information in sample k about sigma (large when the
    pitch command deviates from the operating point, ~0 when it does not). The per-sample LLR is

        L(k) = (m1 - m0) (z - (m0 + m1) / 2) / var_z,  m0 = (nominal - s) c,  m1 = m0 - shift c,
        c = beta sqrt(v(k)),  s = sigma(k-1|k-1),

    which weights each sample by its observability and includes the filter's mean reversion (after
    the fault sigma_hat settles, z has no mean any more, but L keeps a positive mean because m0
    does: the evidence keeps accumulating instead of stopping ~6 s after the fault as for a
    CUSUM on z alone). g = max(0, g + L); ERROR when g > h. Threshold: Siegmund's approximation
    (:func:`cusum_threshold`) for the target ARL0 = mtbfa / Ts with the equivalent Gaussian
    increment of per-sample KL b^2/2, b = shift beta sqrt(E[v] / var_z) (``mean_vsg`` = E[v]);
    ``h`` overrides. As L is an exact LLR, Lorden's bound ARL0 >= exp(h) also holds when the model
    does. Both are conservative here (most samples carry little information): measured on 112 h
    fault-free (default scenario, shift 1/3) the real MTBFA is ~15-40x the nominal ``mtbfa_hours``
    (nominal 1 h: 8 false alarms in 112 h; 3 h: 1; 10, 30, 100 h: 0), median delay for sigma 1 -> 2/3
    1.2 / 1.3 / 1.5 / 1.75 / 2.3 s (50 seeds, none missed).

    Onset = time of the first sample after the last zero of g (the CUSUM change-time estimate).
    WARN when g > ``warn_fraction`` h. An ERROR clears when sigma_hat > ``threshold_clear`` for
    ``hold`` s; then g restarts from 0. The first ``warmup_s`` s after the first sample carry no
    evidence (the filter's start-up transient from P0: sigma_hat dips to ~0.9 in the first 2 s,
    outside the calibrated model; without it 1 start-up false alarm in 50 runs). Samples with z == 0 or non-finite inputs (filter reset,
    skipped update) carry no evidence.
    """

    name = "cusum"

    def __init__(
        self,
        mtbfa_hours: float = 1000.0,
        shift: float = 1.0 / 3.0,
        beta: float = CAL_BETA,
        z_var: float = CAL_Z_VAR,
        mean_vsg: float = CAL_MEAN_VSG,
        Ts: float = 0.1,
        threshold_clear: float = 0.9,
        hold: float = 0.5,
        warn_fraction: float = 0.5,
        nominal: float = 1.0,
        h: float | None = None,
        warmup_s: float = 30.0,
    ) -> None:
        if shift <= 0 or beta <= 0 or z_var <= 0 or mean_vsg <= 0:
            raise ValueError("shift, beta, z_var and mean_vsg must be positive")
        self.shift = float(shift)
        self.beta = float(beta)
        self.z_var = float(z_var)
        self.nominal = float(nominal)
        self.Ts = Ts
        self.arl0 = mtbfa_hours * 3600.0 / Ts
        self.b_eff = self.shift * self.beta * math.sqrt(mean_vsg / self.z_var)
        self.h = float(h) if h is not None else cusum_threshold(self.arl0, self.b_eff)
        self.warn = warn_fraction * self.h
        self.clear = threshold_clear
        self.hh = HoldHysteresis(0.0, hold, Ts)
        self.g = 0.0
        self.llr = 0.0
        self._prev: float | None = None
        self._start: float | None = None  # first sample after the last zero of g
        self.warmup = max(0.0, float(warmup_s))
        self._t0: float | None = None

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        if self._t0 is None:
            self._t0 = t
        # the LLR L(k) of the class docstring; no update / filter reset: no evidence, and the next
        # difference is not one increment
        prev, self._prev = self._prev, sigma_hat
        if z == 0.0 or not (_isfinite(z) and _isfinite(sigma_hat)):
            self._prev = None
            L = 0.0
        elif prev is None:
            L = 0.0
        else:
            c = self.beta * abs((sigma_hat - prev) / z)
            L = (
                -self.shift
                * c
                * (z - (self.nominal - prev) * c + 0.5 * self.shift * c)
                / self.z_var
            )
        if t - self._t0 < self.warmup - _EPS_T:
            L = 0.0  # filter start-up: P_sigma far from the calibrated steady state
        self.llr = L
        if self.hh.level == ERROR:
            if self.hh.update(t, False, sigma_hat > self.clear) == ERROR:
                return AlarmState(
                    ERROR,
                    FAULT,
                    sigma_hat,
                    self.hh.onset_time,
                    f"CUSUM {self.g:.2f} > h {self.h:.2f}",
                    self.name,
                )
            self.g = 0.0
            self._start = None
            return AlarmState(OK, "none", sigma_hat, None, "no fault", self.name)
        g = self.g + L
        if g <= 0.0:
            g = 0.0
            self._start = None
        elif self._start is None:
            self._start = t
        self.g = g
        if g > self.h:
            self.hh.update(t, True, False)
            self.hh.onset_time = self._start
            return AlarmState(
                ERROR, FAULT, sigma_hat, self._start, f"CUSUM {g:.2f} > h {self.h:.2f}", self.name
            )
        if g > self.warn:
            return AlarmState(
                WARN, FAULT, sigma_hat, self._start, f"CUSUM {g:.2f} > {self.warn:.2f}", self.name
            )
        return AlarmState(OK, "none", sigma_hat, None, "no fault", self.name)


def make_detector(kf: dict, Ts: float):
    """The detector selected by ``estimators.kf.detector``: "threshold", "derivative", "cusum"
    (:class:`GainCusumDetector`, calibration constants from the config or the CAL_* defaults) or
    "cusum_z" (:class:`IncrementCusumDetector`)."""
    kind = kf.get("detector", "cusum")
    if kind == "threshold":
        return ThresholdDetector(kf["threshold_raise"], kf["threshold_clear"], kf["hold"], Ts)
    if kind == "derivative":
        return DerivativeDetector(
            kf["derivative_threshold"], kf["threshold_clear"], kf.get("derivative_hold", 0.0), Ts
        )
    if kind == "cusum_z":
        return IncrementCusumDetector(
            kf.get("cusum_mtbfa_hours", 1000.0),
            kf.get("cusum_z_shift", 1.0),
            kf.get("cusum_lrv", 1.0),
            Ts,
            kf["threshold_clear"],
            kf["hold"],
        )
    return GainCusumDetector(
        mtbfa_hours=kf.get("cusum_mtbfa_hours", 1000.0),
        shift=kf.get("cusum_shift", 1.0 / 3.0),
        beta=kf.get("cusum_beta", CAL_BETA),
        z_var=kf.get("cusum_z_var", CAL_Z_VAR),
        mean_vsg=kf.get("cusum_mean_vsg", CAL_MEAN_VSG),
        Ts=Ts,
        threshold_clear=kf["threshold_clear"],
        hold=kf["hold"],
        h=kf.get("cusum_h"),
        warmup_s=kf.get("cusum_warmup", 30.0),
    )
