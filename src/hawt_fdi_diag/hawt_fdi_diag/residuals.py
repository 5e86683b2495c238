"""Analytical-redundancy residuals of the turbine's own sensors (issue 21), sample by sample.

Three relations that hold on a healthy turbine whatever the wind:

* **speed:** the rotor and generator speeds differ only by the shaft's twist rate,
  Omega_r - Omega_g = gamma' (3.27), zero in the mean;
* **pitch:** the measured pitch is the command through the actuator, theta_m = A(q) u + noise,
  with A the estimators' actuator model (``estimator_model``,
  :func:`hawt_turbine.linear.pitch_actuator`);
* **liveness:** a sensor with noise never repeats itself: a reading whose sample-to-sample
  changes collapse is stuck.

Every noise level is learned online (:class:`Learned`: an exponentially weighted mean and
variance with a long memory, updated only while its channel sees nothing), from a prior that is
the scenario's nominal sensor noise. Each test is a log-likelihood ratio of a Gaussian residual
with that variance, so its threshold follows from the false-alarm rate asked for
(:func:`chi2_threshold`), not from tuning on a simulator:

* :class:`SpeedChannel`: the window mean of Omega_r - Omega_g, a chi-square(1) statistic; at
  detection, the sensor whose reading made the physically impossible step is the faulty one
  (a rotor of 10^7 kg m^2 does not change speed by 0.1 rad/s in one sample);
* :class:`PitchChannel`: over a window of W samples, the measured pitch regressed on each
  hypothesis's prediction (both high-passed, so the operating point drops out): the nominal
  actuator at gain 1 (healthy), the nominal actuator at a fitted gain g (a gain in the pitch
  path: the actuator's or the pitch sensor's), the actuator behind the delay fault's delay, and
  behind the benchmark's two dynamics faults (Odgaard, Stoustrup & Kinnaert 2013: pressure drop
  wn 5.73, zeta 0.45; air in the oil 3.42, 0.9). The gain: the residual sums of squares over
  the learned variance, a chi-square(1) statistic over the window. The structures, whose
  signature is small (the pitch rate times a tenth of a second): a CUSUM per hypothesis of the
  log-likelihood ratio against the nominal, both at the nominal's gain over the window (so a
  gain fault is not read as a structure; Page 1954; its false alarms come no sooner than e^h
  samples on average, :func:`cusum_threshold`). And the step: the pitch of an actuator is
  continuous, so a jump of the absolute residual theta_m - A(q) u beyond ``step_sigmas`` of its
  learned std in one sample is the sensor's, unless a change of the actuator's gain could have
  made it through a model actuator that passes steps (the jump is then no larger than the
  pitch's deviation from its operating point);
* :class:`StuckDetector`: the mean square sample-to-sample change over N samples against the
  learned one.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from hawt_turbine.linear import StateSpace

DYNAMICS_FAULTS = {"pressure_drop": (5.73, 0.45), "air_in_oil": (3.42, 0.9)}  # (wn, zeta)


def chi2_threshold(mtbfa_hours: float, Ts: float, dof: int = 1) -> float:
    """The chi-square(dof) level exceeded once per ``mtbfa_hours`` when tested every sample
    (a union bound over the samples of that time: conservative for overlapping windows)."""
    from scipy.stats import chi2

    alpha = Ts / (3600.0 * mtbfa_hours)
    return float(chi2.isf(alpha, dof))


def cusum_threshold(mtbfa_hours: float, Ts: float) -> float:
    """The CUSUM level h with a mean time between false alarms of at least ``mtbfa_hours``
    (the average run length of a log-likelihood-ratio CUSUM is at least e^h samples)."""
    return math.log(3600.0 * mtbfa_hours / Ts)


class Learned:
    """An exponentially weighted mean and variance of a residual with memory ``memory`` samples,
    from a prior (mean, variance) worth ``prior_weight`` samples; :meth:`update` only while the
    caller sees no fault, so a fault is never learned as normal."""

    def __init__(self, mean: float, var: float, memory: float, prior_weight: float) -> None:
        self.mean, self.var = float(mean), float(var)
        self.a = 1.0 / memory
        self.n = float(prior_weight)

    def update(self, x: float) -> None:
        """Learn one healthy value (the weight is 1/n while n < memory: a running mean)."""
        self.n += 1.0
        a = max(self.a, 1.0 / self.n)
        d = x - self.mean
        self.mean += a * d
        self.var = (1.0 - a) * (self.var + a * d * d)


class Actuator:
    """Discrete SISO actuator models run side by side on one command (absolute values: their DC
    gain is 1), one block-diagonal system, started in its steady state at the first command."""

    def __init__(self, *models: StateSpace) -> None:
        from scipy.linalg import block_diag

        self.A = block_diag(*[m.A for m in models]) if models else np.zeros((0, 0))
        self.b = np.concatenate([m.B[:, 0] for m in models])
        self.C = block_diag(*[m.C[0:1] for m in models])
        self.d = np.array([float(m.D[0, 0]) for m in models])
        self.x: np.ndarray | None = None

    def step(self, u: float) -> np.ndarray:
        """Each model's pitch at this sample for the command ``u`` of this sample."""
        if self.x is None:
            n = self.A.shape[0]
            self.x = np.linalg.solve(np.eye(n) - self.A, self.b) * u if n else np.zeros(0)
        y = self.C @ self.x + self.d * u
        self.x = self.A @ self.x + self.b * u
        return y


class HighPass:
    """y - (its exponential mean over ``tau`` samples), elementwise: removes the operating
    point."""

    def __init__(self, tau: float) -> None:
        self.a = 1.0 / tau
        self.m: np.ndarray | None = None

    def step(self, y: np.ndarray) -> np.ndarray:
        """The high-passed value of ``y``."""
        if self.m is None:
            self.m = np.array(y, dtype=float)
        else:
            self.m += self.a * (y - self.m)
        return y - self.m


@dataclass(frozen=True)
class PitchVerdict:
    """One sample of :class:`PitchChannel`: the gain seen in the pitch path's fluctuations and
    its chi-square statistic against 1, the structural hypothesis with the largest CUSUM and that
    CUSUM, the ratio of the absolute measured pitch to the nominal prediction (a pitch sensor's
    gain) over the window, the residual's step, and whether the channel has settled."""

    gain: float
    gain_stat: float
    structure: str  # "nominal", "delay", "pressure_drop", "air_in_oil": the largest CUSUM
    structure_stat: float  # its CUSUM
    absolute_ratio: float
    step: float  # this sample's change of the absolute residual, in its learned stds
    # the prediction's deviation from the operating point (the window's, or the trim the gain
    # scales about, the larger), in the same stds: the largest jump a change of the actuator's
    # gain (sigma in [0, 2]) makes through an actuator that passes steps (a delay line, the Pade
    # block's direct path), which a physical actuator never does
    deviation: float
    rate: float  # the prediction's change this sample, in the same stds (a delay change's jump)
    # the structure that, at unit gain, fits the window better than the nominal model at its
    # best gain, and by how much (the log-likelihood ratio; <= 0: none does): a delay that
    # lags the pitch also lowers the nominal model's fitted gain, but is no gain fault
    unit_structure: str
    unit_structure_stat: float
    ready: bool  # the window is full and the high-pass has settled (three time constants)


class PitchChannel:
    """The pitch relation over a sliding window (module docstring). The window's sums are kept
    recursively (added and dropped per sample, recomputed every ``refresh`` samples)."""

    def __init__(
        self,
        models: dict[str, StateSpace],
        window: int,
        noise_var: float,
        memory: float,
        hp_tau: float,
        refresh: int = 10_000,
    ) -> None:
        self.names = tuple(models)  # "nominal" first
        self.k = len(models)
        self.models = Actuator(*models.values())
        self.hp = HighPass(hp_tau)  # [measured, each prediction]
        self.window, self.refresh = window, refresh
        self.warmup = int(3 * hp_tau)  # samples: the high-pass's start (5 % left) and the model
        self.rows: deque[np.ndarray] = deque(maxlen=window)
        self.sums = np.zeros(self._width())
        self.count = 0
        self.noise = Learned(0.0, noise_var, memory, prior_weight=memory)
        self.cusum = np.zeros(self.k - 1)
        self.last_residual: float | None = None
        self.last_prediction = 0.0
        self.step_var = Learned(0.0, 2.0 * noise_var, memory, prior_weight=memory)

    def _width(self) -> int:
        return 5 + 3 * self.k  # y, yy, y_abs, p0_abs, n; p_i; yp_i; pp_i

    def step(
        self, command: float, measured: float, learn: bool, trim: float = math.nan
    ) -> PitchVerdict | None:
        """One sample (None if either value is not finite: the sample is skipped); ``trim``: the
        pitch about which a gain fault scales the command (the estimators' operating point)."""
        if not (math.isfinite(command) and math.isfinite(measured)):
            return None
        preds = self.models.step(command)
        k = self.k
        hp = self.hp.step(np.concatenate([[measured], preds]))
        y, p = float(hp[0]), hp[1:]
        self._add(y, p, measured, float(preds[0]))
        r_abs = measured - preds[0]
        jump = 0.0 if self.last_residual is None else r_abs - self.last_residual
        rate = 0.0 if self.last_residual is None else float(preds[0]) - self.last_prediction
        self.last_residual, self.last_prediction = r_abs, float(preds[0])
        step_std = math.sqrt(max(self.step_var.var, 1e-30))
        step = abs(jump) / step_std
        sy, syy, y_abs, p0_abs, n = self.sums[:5]
        sp, syp, spp = self.sums[5 : 5 + k], self.sums[5 + k : 5 + 2 * k], self.sums[5 + 2 * k :]
        # the gain: the high-passed signals about zero (their slow content carries it)
        g0 = float(syp[0] / spp[0]) if spp[0] > 0 else 1.0
        ss_one = syy - 2.0 * syp[0] + spp[0]
        ss_fit0 = syy - g0 * syp[0]
        # the structures: centred over the window, so that an offset (a sensor's step through
        # the high-pass) is no evidence for a slower actuator
        cyp0 = syp[0] - sy * sp[0] / n
        cpp0 = spp[0] - sp[0] * sp[0] / n
        g_c = float(cyp0 / cpp0) if cpp0 > 0 else 1.0
        if learn:
            self.noise.update(y - p[0])
            self.step_var.update(jump)
        s2 = max(self.noise.var, 1e-30)
        ym, pm = sy / n, sp / n
        e = (y - ym) - g_c * (p - pm)
        self.cusum = np.maximum(0.0, self.cusum + (e[0] ** 2 - e[1:] ** 2) / (2.0 * s2))
        best = int(np.argmax(self.cusum)) + 1
        ss_units = syy - 2.0 * syp[1:] + spp[1:]  # each structure at unit gain
        j = int(np.argmin(ss_units)) if len(ss_units) else -1
        unit_stat = float(ss_fit0 - ss_units[j]) / s2 if j >= 0 else 0.0
        return PitchVerdict(
            g0,
            max(0.0, float(ss_one - ss_fit0)) / s2,
            self.names[best] if self.cusum[best - 1] > 0.0 else "nominal",
            float(self.cusum[best - 1]),
            float(y_abs / p0_abs) if p0_abs != 0.0 else math.nan,
            step,
            max(abs(float(p[0])), abs(float(preds[0]) - trim) if trim == trim else 0.0) / step_std,
            abs(rate) / step_std,
            self.names[j + 1] if j >= 0 else "nominal",
            unit_stat,
            self.count >= max(self.window, self.warmup),
        )

    def _add(self, y: float, p: np.ndarray, measured: float, pred: float) -> None:
        """The sample's row (high-passed reading and predictions, their products, the absolute
        reading and prediction) into the window's running sums."""
        k = self.k
        row = np.empty(5 + 3 * k)
        row[:5] = (y, y * y, measured, pred, 1.0)
        row[5 : 5 + k], row[5 + k : 5 + 2 * k], row[5 + 2 * k :] = p, y * p, p * p
        if len(self.rows) == self.window:
            self.sums -= self.rows[0]
        self.rows.append(row)
        self.sums += row
        self.count += 1
        if self.count % self.refresh == 0:
            self.sums = np.sum(self.rows, axis=0)

    def reset_structures(self) -> None:
        """Forget the structural evidence (a gain anomaly has polluted it)."""
        self.cusum[:] = 0.0


class MeanChannel:
    """A reading whose long-run mean is zero, the tower's nodding acceleration (the tower does not
    move away): the means of blocks of ``block`` samples against the learned mean square of
    healthy block means (about zero, so that an offset is never learned as the mean); the last
    ``blocks`` of them summed as a chi-square(blocks) statistic. ``ready`` after ``warmup``
    blocks were learned. A block with a missing value is dropped."""

    def __init__(self, block: int, blocks: int, prior: float, memory: float, warmup: int) -> None:
        self.block, self.warmup = block, warmup
        self.sum, self.n, self.gap = 0.0, 0, False
        self.means: deque[float] = deque(maxlen=blocks)
        self.square = Learned(prior, 0.0, memory, prior_weight=1.0)  # E[m^2] as its mean
        self.learned = 0

    def step(self, x: float, learn: bool) -> tuple[float, float, int] | None:
        """At the end of a block: (the statistic, the mean of the last blocks: the offset, how
        many of the last blocks lie three stds out: since when), or None (mid-block, not ready
        yet)."""
        if x != x:
            self.gap = True
        else:
            self.sum += x
        self.n += 1
        if self.n < self.block:
            return None
        m, gap = self.sum / self.n, self.gap
        self.sum, self.n, self.gap = 0.0, 0, False
        if gap:
            return None
        self.means.append(m)
        ready = self.learned >= self.warmup and len(self.means) == self.means.maxlen
        stat = sum(v * v for v in self.means) / max(self.square.mean, 1e-30)
        if learn and not (ready and m * m > 9.0 * self.square.mean):
            self.square.update(m * m)  # (not a block three of its stds out)
            self.learned += 1
        if not ready:
            return None
        out = 0
        for v in reversed(self.means):
            if v * v <= 9.0 * self.square.mean:
                break
            out += 1
        return stat, sum(self.means) / len(self.means), out


class StuckDetector:
    """A reading whose changes collapse: the mean square sample-to-sample change over the last
    ``n`` samples below ``fraction`` of the learned one."""

    def __init__(self, n: int, diff_var: float, memory: float, fraction: float = 1e-3) -> None:
        self.n = n
        self.diffs: deque[float] = deque(maxlen=n)
        self.total = 0.0  # the sum of ``diffs``
        self.last: float | None = None
        self.learned = Learned(0.0, diff_var, memory, prior_weight=memory)
        self.fraction = fraction

    def step(self, value: float, learn: bool) -> bool:
        """True when the last ``n`` changes are all but zero (a NaN is no evidence)."""
        if not math.isfinite(value):
            return False
        if self.last is not None:
            d = value - self.last
            if len(self.diffs) == self.n:
                self.total -= self.diffs[0]
            self.diffs.append(d * d)
            self.total = max(0.0, self.total + d * d)
            if learn:
                self.learned.update(d)
        self.last = value
        if len(self.diffs) < self.n:
            return False
        return self.total / self.n < self.fraction * self.learned.var


@dataclass(frozen=True)
class SpeedVerdict:
    """One sample of :class:`SpeedChannel`: the chi-square(1) statistic of the window mean of
    Omega_r - Omega_g less its learned mean and, for each sensor, the largest of its last
    ``window`` steps in units of its learned healthy step."""

    stat: float
    rotor_step: float
    generator_step: float
    ratio: float  # window mean of Omega_r over that of Omega_g


class SpeedChannel:
    """The speed relation Omega_r - Omega_g = gamma' (module docstring)."""

    def __init__(self, window: int, noise_var: float, memory: float) -> None:
        self.speeds: deque[tuple[float, float]] = deque(maxlen=window)
        self.sum_r = self.sum_g = 0.0  # the window's sums of each speed
        self.steps: dict[str, deque[float]] = {s: deque(maxlen=window) for s in ("r", "g")}
        self.last: dict[str, float | None] = {"r": None, "g": None}
        self.learned = Learned(0.0, noise_var, memory, prior_weight=memory)
        self.step_var = {s: Learned(0.0, 2 * noise_var, memory, memory) for s in ("r", "g")}

    def step(self, rotor: float, generator: float, learn: bool) -> SpeedVerdict | None:
        """One sample (None if either speed is not finite)."""
        if not (math.isfinite(rotor) and math.isfinite(generator)):
            return None
        for s, v in (("r", rotor), ("g", generator)):
            last = self.last[s]
            if last is not None:
                d = v - last
                sd = math.sqrt(max(self.step_var[s].var, 1e-30))
                self.steps[s].append(abs(d) / sd)
                if learn:
                    self.step_var[s].update(d)
            self.last[s] = v
        x = rotor - generator
        if len(self.speeds) == self.speeds.maxlen:
            r0, g0 = self.speeds[0]
            self.sum_r -= r0
            self.sum_g -= g0
        self.speeds.append((rotor, generator))
        self.sum_r += rotor
        self.sum_g += generator
        if learn:
            self.learned.update(x)
        n = len(self.speeds)
        m = (self.sum_r - self.sum_g) / n - self.learned.mean
        stat = m * m * n / max(self.learned.var, 1e-30)
        return SpeedVerdict(
            stat,
            max(self.steps["r"]) if self.steps["r"] else 0.0,
            max(self.steps["g"]) if self.steps["g"] else 0.0,
            self.sum_r / self.sum_g if self.sum_g != 0.0 else math.nan,
        )
