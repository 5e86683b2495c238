"""Fault detectors on the KF's sigma estimate, each giving an :class:`AlarmState` per sample.

* :class:`ThresholdDetector`: sigma_hat < threshold_raise held ``hold`` s (thesis, section 6.1.3);
* :class:`DerivativeDetector`: the numerical derivative (6.16) below a negative threshold;
* :class:`GainCusumDetector` (default, ``detector: cusum``): CUSUM (Basseville & Nikiforov, 2.2)
  of the exact per-sample log-likelihood ratio "sigma = 1 - shift" vs "sigma = 1" computed from
  sigma_hat and the normalized sigma increment
  z(k) = (sigma(k|k) - sigma(k|k-1)) / sqrt(K_s S K_s^T), weighting each sample by its
  information about sigma and accounting for the filter's own mean
  reversion; threshold from the target mean time between false alarms (Siegmund's approximation),
  model constants from a fault-free calibration run (``studies/calibration_kf.py``, stored
  in the schema's ``estimators.kf.cusum.*`` defaults);
* :class:`IncrementCusumDetector` (``cusum_z``): the earlier one-sided CUSUM on -z / sqrt(lrv)
  alone.
  z is white N(0, 1) when the filter's model holds, but after a gain drop it is negative only
  while sigma_hat moves (~6 s), so with a long-ARL threshold it misses about half of the faults.

* :class:`AdaptiveGainDetector` (default, ``detector: adaptive``): the mean-shift likelihood
  ratio of sigma_hat through an online AR(2) model (:mod:`hawt_fdi_common.ar_whitener`) in a
  CUSUM whose fault-free drift and long-run variance are learnt online
  (:mod:`hawt_fdi_common.adaptive_cusum`): no constant fitted on one wind.

Detector inputs per sample: ``update(t, sigma_hat, z)`` with t the sample time [s].
"""

from __future__ import annotations

import math

import numpy as np

from hawt_fdi_common.adaptive_cusum import AdaptiveCusum, siegmund_threshold
from hawt_fdi_common.alarm import ERROR, OK, AlarmState
from hawt_fdi_common.ar_whitener import ARWhitener
from hawt_fdi_common.cusum import CusumAlarm, siegmund_arl
from hawt_fdi_common.hysteresis import HoldHysteresis

__all__ = [
    "AdaptiveGainDetector",
    "DerivativeDetector",
    "GainCusumDetector",
    "HoldHysteresis",
    "IncrementCusumDetector",
    "ThresholdDetector",
    "cusum_threshold",
    "long_run_variance",
    "make_detector",
    "siegmund_arl",
]

FAULT = "pitch_gain"
NOMINAL_GAIN = 1.0  # sigma of a healthy actuator (H0 of the gain CUSUM)
_isfinite = math.isfinite


def _state(level: int, sigma_hat: float, onset: float | None, name: str, msg: str) -> AlarmState:
    if level == OK:
        return AlarmState(OK, "none", sigma_hat, None, "no fault", name)
    return AlarmState(level, FAULT, sigma_hat, onset, msg, name)


class ThresholdDetector:
    """sigma_hat below ``threshold_raise`` for ``hold`` s -> ERROR; above ``threshold_clear`` for
    ``hold`` s -> OK; WARN while below but before the hold elapsed."""

    name = "threshold"

    def __init__(self, *, threshold_raise: float, threshold_clear: float, hold: float) -> None:
        self.raise_ = threshold_raise
        self.clear = threshold_clear
        self.hh = HoldHysteresis(hold, hold)

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        """One sample: sigma_hat(k|k) (z is not used)."""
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
    for ``hold`` s raises; the alarm clears when sigma_hat is above ``threshold_clear`` for
    ``hold``."""

    name = "derivative"

    def __init__(self, *, derivative_threshold: float, threshold_clear: float, hold: float) -> None:
        self.thr = derivative_threshold
        self.clear = threshold_clear
        self.hh = HoldHysteresis(hold, hold)
        self._prev: tuple[float, float] | None = None
        self.derivative = 0.0

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        """One sample: sigma_hat(k|k) (z is not used)."""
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


def cusum_threshold(arl0_samples: float, shift: float) -> float:
    """h of the CUSUM g = max(0, g + shift*w - shift^2/2) on w ~ N(0, 1) under H0 (a mean shift
    ``shift`` of w under H1) with ARL0 = ``arl0_samples``: the increments have drift
    -shift^2/2 and standard deviation shift (:func:`siegmund_threshold`)."""
    return siegmund_threshold(arl0_samples, -0.5 * shift * shift, shift)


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
    ERROR when g > h (onset = the first sample after g's last zero, the CUSUM change-time
    estimate), WARN when g > :data:`~hawt_fdi_common.cusum.WARN_FRACTION` h. The alarm clears
    when sigma_hat is above ``threshold_clear`` for ``hold`` s; then g restarts from 0.
    """

    name = "cusum_z"

    def __init__(
        self,
        *,
        mtbfa_hours: float,
        shift: float,
        lrv: float,
        Ts: float,
        threshold_clear: float,
        hold: float,
    ) -> None:
        self.shift = shift
        self.scale = 1.0 / math.sqrt(lrv)
        self.arl0 = mtbfa_hours * 3600.0 / Ts
        h = cusum_threshold(self.arl0, shift)
        self.clear = threshold_clear
        self.cusum = CusumAlarm(1, h, hold, warmup_s=0.0)

    @property
    def h(self) -> float:
        """The CUSUM threshold."""
        return self.cusum.h

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        """One sample: sigma_hat(k|k) and the normalized increment z(k)."""
        w = -z * self.scale if math.isfinite(z) else 0.0
        llr = self.shift * w - 0.5 * self.shift * self.shift
        return _cusum_state(self.cusum, t, llr, sigma_hat, self.clear, self.name)


def _cusum_state(
    cusum: CusumAlarm, t: float, llr: float, sigma_hat: float, clear: float, name: str
) -> AlarmState:
    """The alarm of a one-hypothesis CUSUM on sigma_hat, cleared when sigma_hat > ``clear``."""
    level = cusum.update(t, (llr,), sigma_hat > clear)
    if level == OK:
        return AlarmState(OK, "none", sigma_hat, None, "no fault", name)
    bound = f"h {cusum.h:.2f}" if level == ERROR else f"{cusum.warn:.2f}"
    return AlarmState(
        level, FAULT, sigma_hat, cusum.onset_time, f"CUSUM {cusum.g:.2f} > {bound}", name
    )


class GainCusumDetector:
    """CUSUM of the log-likelihood ratio H1 "sigma = nominal - shift" vs H0 "sigma = nominal" on z.

    Model (fault-free calibration, ``studies/calibration_kf.py``): the sigma increment of the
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
    (nominal 1 h: 8 false alarms in 112 h; 3 h: 1; 10, 30, 100 h: 0), median delay for
    sigma 1 -> 2/3: 1.2 / 1.3 / 1.5 / 1.75 / 2.3 s (50 seeds, none missed).

    Onset = time of the first sample after the last zero of g (the CUSUM change-time estimate).
    WARN when g > :data:`~hawt_fdi_common.cusum.WARN_FRACTION` h. An ERROR clears when
    sigma_hat > ``threshold_clear`` for ``hold`` s; then g restarts from 0. The first
    ``warmup_s`` s after the first sample carry no evidence (the filter's start-up transient
    from P0: sigma_hat dips to ~0.9 in the first 2 s, outside the calibrated model; without it
    1 start-up false alarm in 50 runs). Samples with z == 0 or non-finite inputs (filter reset,
    skipped update) carry no evidence.
    """

    name = "cusum"

    def __init__(
        self,
        *,
        mtbfa_hours: float,
        shift: float,
        beta: float,
        z_var: float,
        mean_vsg: float,
        Ts: float,
        threshold_clear: float,
        hold: float,
        h: float | None,
        warmup_s: float,
    ) -> None:
        if shift <= 0 or beta <= 0 or z_var <= 0 or mean_vsg <= 0:
            raise ValueError("shift, beta, z_var and mean_vsg must be positive")
        self.shift = float(shift)
        self.beta = float(beta)
        self.z_var = float(z_var)
        self.nominal = NOMINAL_GAIN
        self.arl0 = mtbfa_hours * 3600.0 / Ts
        self.b_eff = self.shift * self.beta * math.sqrt(mean_vsg / self.z_var)
        h = float(h) if h is not None else cusum_threshold(self.arl0, self.b_eff)
        self.clear = threshold_clear
        self.cusum = CusumAlarm(1, h, hold, warmup_s)
        self.llr = 0.0
        self._prev: float | None = None

    @property
    def h(self) -> float:
        """The CUSUM threshold."""
        return self.cusum.h

    @property
    def g(self) -> float:
        """The CUSUM value."""
        return self.cusum.g

    def log_likelihood_ratio(self, sigma_hat: float, z: float) -> float:
        """L(k) of the class docstring; 0 without an update, after a reset or at the start."""
        prev, self._prev = self._prev, sigma_hat
        if z == 0.0 or not (_isfinite(z) and _isfinite(sigma_hat)):
            self._prev = None  # the next difference is not one increment
            return 0.0
        if prev is None:
            return 0.0
        c = self.beta * abs((sigma_hat - prev) / z)
        return -self.shift * c * (z - (self.nominal - prev) * c + 0.5 * self.shift * c) / self.z_var

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        """One sample: sigma_hat(k|k) and the normalized increment z(k)."""
        self.llr = self.log_likelihood_ratio(sigma_hat, z)
        return _cusum_state(self.cusum, t, self.llr, sigma_hat, self.clear, self.name)


class AdaptiveGainDetector:
    """sigma 1 -> 1 - ``shift``: an online-whitened mean-shift CUSUM (module docstring).

    The threshold follows from the target mean time between false alarms ``mtbfa_hours`` and
    the fault-free model learnt online; ERROR when the CUSUM crosses it, WARN from half of it.
    An ERROR clears when the reverse CUSUM has gathered as much evidence for sigma = 1 and
    sigma_hat has been above ``threshold_clear`` for ``hold`` s.
    """

    name = "adaptive"

    def __init__(
        self,
        *,
        shift: float,
        Ts: float,
        threshold_clear: float,
        hold: float,
        warmup_s: float,
        adaptive: dict,
    ) -> None:
        a = adaptive
        memory = max(2, int(round(a["memory"] / Ts)))
        self.whitener = ARWhitener(shift=shift, nominal=NOMINAL_GAIN, memory=memory, clip=a["clip"])
        block = max(1, int(round(a["block"] / Ts)))
        self.cusum = AdaptiveCusum(
            1,
            mtbfa_samples=a["mtbfa_hours"] * 3600.0 / Ts,
            drift=0.0,
            lrv=a["prior_lrv"],  # of the whitened residual w: 1 if the AR model holds
            memory=memory,
            block=block,
            prior_blocks=a["prior_time"] / (block * Ts),
            clip=a["clip"],
            max_pending=max(1, int(round(a["max_pending"] / Ts))),
            clear_hold_s=hold,
            warmup_s=warmup_s,
            learner=self.whitener.learn,
            affine=self._affine(),
        )
        self.clear = threshold_clear
        self.llr = 0.0

    @property
    def h(self) -> float:
        """The current CUSUM threshold."""
        return self.cusum.h[0]

    def restart(self, warmup_s: float) -> None:
        """The CUSUM from 0 after a warm-up of ``warmup_s``, keeping the learnt fault-free
        model and whitener (the estimator re-initialised; the wind and sensors did not change)."""
        self.cusum.restart(warmup_s)
        self.llr = 0.0

    def _affine(self) -> tuple[float, float]:
        """(a, c) of the LLR l = a w + c of the whitened residual w: a = -b, c = -b^2/2."""
        b = self.whitener.b
        return -b, -0.5 * b * b

    def update(self, t: float, sigma_hat: float, z: float = 0.0) -> AlarmState:
        """One sample: sigma_hat(k|k) (z == 0 or a non-finite input: no evidence)."""
        cusum = self.cusum
        if z == 0.0 or not _isfinite(sigma_hat):
            level = cusum.update(t, None, sigma_hat > self.clear, None, self._affine())
        else:
            w, item = self.whitener.statistic(sigma_hat)
            affine = self._affine()
            self.llr = affine[0] * w + affine[1]
            level = cusum.update(t, (w,), sigma_hat > self.clear, item, affine)
        if level == OK:
            return AlarmState(OK, "none", sigma_hat, None, "no fault", self.name)
        bound = f"h {cusum.h[0]:.2f}" if level == ERROR else f"{0.5 * cusum.h[0]:.2f}"
        return AlarmState(
            level,
            FAULT,
            sigma_hat,
            cusum.onset_time,
            f"CUSUM {cusum.g * cusum.h[0]:.2f} > {bound}",
            self.name,
        )


Detector = (
    ThresholdDetector
    | DerivativeDetector
    | IncrementCusumDetector
    | GainCusumDetector
    | AdaptiveGainDetector
)


def make_detector(kf: dict, Ts: float) -> Detector:
    """The detector selected by ``estimators.kf.detector`` of a validated scenario: "adaptive"
    (:class:`AdaptiveGainDetector`), "threshold", "derivative", "cusum"
    (:class:`GainCusumDetector`) or "cusum_z"
    (:class:`IncrementCusumDetector`). Every parameter comes from the scenario's schema
    (:mod:`hawt_fdi_kf.schema`): each detector's knobs under its name; the clearing rule
    ``threshold.clear``/``threshold.hold`` is shared, as are ``cusum.shift``/``cusum.warmup``
    (adaptive) and ``cusum.mtbfa_hours`` (cusum_z)."""
    kind, th, cu = kf["detector"], kf["threshold"], kf["cusum"]
    clear = {"threshold_clear": th["clear"], "hold": th["hold"]}
    if kind == "adaptive":
        return AdaptiveGainDetector(
            shift=cu["shift"], Ts=Ts, warmup_s=cu["warmup"], adaptive=kf["adaptive"], **clear
        )
    if kind == "threshold":
        return ThresholdDetector(threshold_raise=th["raise"], **clear)
    if kind == "derivative":
        d = kf["derivative"]
        return DerivativeDetector(
            derivative_threshold=d["threshold"], threshold_clear=th["clear"], hold=d["hold"]
        )
    if kind == "cusum_z":
        z = kf["cusum_z"]
        return IncrementCusumDetector(
            mtbfa_hours=cu["mtbfa_hours"], shift=z["shift"], lrv=z["lrv"], Ts=Ts, **clear
        )
    return GainCusumDetector(
        mtbfa_hours=cu["mtbfa_hours"],
        shift=cu["shift"],
        beta=cu["beta"],
        z_var=cu["z_var"],
        mean_vsg=cu["mean_vsg"],
        Ts=Ts,
        h=cu["h"],
        warmup_s=cu["warmup"],
        **clear,
    )
