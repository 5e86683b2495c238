"""A CUSUM whose fault-free model is learnt online, so that its false-alarm rate follows from it.

Page's CUSUM g(k) = max(0, g(k-1) + l(k)) of a per-sample log-likelihood ratio l with a
negative drift before the change and a positive one after it raises when g > h. For increments
whose fault-free drift is mu0 < 0 and whose long-run variance (the variance per sample of their
partial sums) is s^2, Siegmund's approximation (Basseville & Nikiforov, eq. 5.2.44;
:func:`~hawt_fdi_common.cusum.siegmund_arl`) gives the mean time between false alarms
ARL0(h; mu0, s); :func:`siegmund_threshold` inverts it for a target ARL0. A detector fitted once
on one site's data fixes mu0 and s; wind that the estimator's model cannot follow changes both,
and the false-alarm rate with them (issue 10: from 0 to 150 alarms an hour). Here l = a x + c is
affine in a statistic x (the IMM's mode log-likelihood ratio itself: a = 1, c = 0; the KF's
whitened residual w: a = -b, c = -b^2/2), and mu0 = a E[x] + c and s^2 = a^2 lrv(x) are
estimated online from x, per hypothesis:

* **Batch means.** x is summed over blocks of ``block`` samples; the exponentially weighted mean
  and variance of the block sums (memory ``memory`` samples) estimate B E[x] and B lrv(x) (the
  batch-means estimator of the long-run variance: it includes the autocorrelation up to about
  the block length). Before data the prior (``drift``, ``lrv`` of x) counts as
  ``prior_blocks`` blocks.
* **Delayed commit.** The samples of an excursion of g (from its last zero) enter the model only
  when every g is back at 0 without an alarm: a fault's own evidence, which drives g to h, never
  teaches the detector that it is normal, and the samples of an alarm are discarded. An
  excursion longer than ``max_pending`` samples commits its oldest samples one by one.
* **Bounded influence.** x is clipped to E[x] +- ``clip`` long-run standard deviations: one
  absurd sample cannot raise an alarm on its own.

The hypotheses' CUSUMs are normalised by their thresholds (l_j / h_j into a
:class:`~hawt_fdi_common.cusum.CusumAlarm` with h = 1), so that one alarm logic serves them all.
**Clearing** needs evidence too: while in ERROR a reverse CUSUM of -l of the alarmed hypothesis
(the evidence for "no fault" against it) runs, and the alarm clears only when it has crossed the
same threshold and the caller's clear condition has held for ``clear_hold_s``: a standing fault
keeps its alarm (one rise per fault episode).

``learner(item)`` is called for every committed sample (the front end's own model, e.g. the AR
whitener of :mod:`hawt_fdi_common.ar_whitener`), under the same delayed-commit rule.

Example: increments with drift -0.5 and unit variance, then a change to +0.5:
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> det = AdaptiveCusum(1, mtbfa_samples=1e6, drift=-0.5, lrv=1.0, memory=10_000, block=10,
    ...                     prior_blocks=50, clip=6.0, max_pending=1000, clear_hold_s=1.0,
    ...                     warmup_s=0.0)
    >>> levels = [det.update(0.1 * k, [rng.normal(-0.5, 1.0)], True) for k in range(5000)]
    >>> max(levels)
    0
    >>> levels = [det.update(500 + 0.1 * k, [rng.normal(0.5, 1.0)], False) for k in range(200)]
    >>> levels[-1], round(det.drift[0], 1)
    (2, -0.5)
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from hawt_fdi_common.alarm import ERROR
from hawt_fdi_common.cusum import CusumAlarm, siegmund_arl

AFFINE_TOLERANCE = 0.02  # the thresholds follow a change of (a, c) larger than this, relative
MIN_DRIFT = 1e-3  # |mu0| floor, in long-run standard deviations: a drift >= 0 has no finite ARL


def siegmund_threshold(arl0: float, drift: float, sd: float) -> float:
    """The CUSUM threshold h with Siegmund's ARL(h; ``drift``, ``sd``) = ``arl0`` (bisection).

    >>> h = siegmund_threshold(1e6, -0.5, 1.0)
    >>> round(siegmund_arl(h, -0.5, 1.0) / 1e6, 6)
    1.0
    """
    if not (sd > 0.0 and drift < 0.0 and arl0 > 1.0):
        raise ValueError(f"expected sd > 0, drift < 0, arl0 > 1, found {sd}, {drift}, {arl0}")
    lo, hi = 0.0, sd
    while siegmund_arl(hi, drift, sd) < arl0:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if siegmund_arl(mid, drift, sd) < arl0:
            lo = mid
        else:
            hi = mid
    return hi


class BlockMoments:
    """Exponentially weighted batch means of a sequence: its drift and long-run variance."""

    def __init__(
        self, drift: float, lrv: float, block: int, memory: int, prior_blocks: float
    ) -> None:
        self.block = int(block)
        self.forget = 1.0 - self.block / float(memory)  # per block
        self.w = float(prior_blocks)
        self.s1 = self.w * drift * self.block
        self.s2 = self.w * (lrv * self.block + (drift * self.block) ** 2)
        self._sum, self._n = 0.0, 0

    def add(self, x: float) -> bool:
        """One sample; True when it completed a block (the estimates changed)."""
        self._sum += x
        self._n += 1
        if self._n < self.block:
            return False
        s, f = self._sum, self.forget
        self._sum, self._n = 0.0, 0
        self.w = f * self.w + 1.0
        self.s1 = f * self.s1 + s
        self.s2 = f * self.s2 + s * s
        return True

    @property
    def drift(self) -> float:
        """Mean per sample."""
        return self.s1 / self.w / self.block

    @property
    def lrv(self) -> float:
        """Long-run variance per sample (variance of the block sums / block length)."""
        m = self.s1 / self.w
        return max(self.s2 / self.w - m * m, 1e-300) / self.block


class AdaptiveCusum:
    """CUSUMs of ``n`` hypotheses with an online fault-free model (see the module docstring)."""

    def __init__(
        self,
        n: int,
        *,
        mtbfa_samples: float,
        drift: float,
        lrv: float,
        memory: int,
        block: int,
        prior_blocks: float,
        clip: float,
        max_pending: int,
        clear_hold_s: float,
        warmup_s: float,
        learner: Callable[[Any], None] | None = None,
        affine: tuple[float, float] = (1.0, 0.0),
    ) -> None:
        self.n = int(n)
        self.arl0 = float(mtbfa_samples) * self.n  # Bonferroni over the hypotheses
        self.clip = float(clip)
        self.max_pending = int(max_pending)
        self.learner = learner
        self.models = [BlockMoments(drift, lrv, block, memory, prior_blocks) for _ in range(n)]
        self.alarm = CusumAlarm(self.n, 1.0, clear_hold_s, warmup_s)
        self._pending: deque[tuple[Sequence[float], Any]] = deque()
        self.reverse = 0.0  # the evidence for "no fault" while in ERROR, in units of h
        self.h = [0.0] * self.n
        self.drift = [0.0] * self.n  # of the LLR l, per sample
        self._bounds = [(0.0, 0.0)] * self.n  # of x
        self._affine = affine
        self._thresholds()

    def _thresholds(self) -> None:
        a, c = self._affine
        for j, m in enumerate(self.models):
            sd_x = math.sqrt(m.lrv)
            sd = abs(a) * sd_x
            mu = min(a * m.drift + c, -MIN_DRIFT * sd)
            self.h[j] = siegmund_threshold(self.arl0, mu, sd)
            self.drift[j] = mu
            self._bounds[j] = (m.drift - self.clip * sd_x, m.drift + self.clip * sd_x)

    @property
    def level(self) -> int:
        """The alarm level."""
        return self.alarm.level

    @property
    def winner(self) -> int:
        """The hypothesis of the largest normalised CUSUM."""
        return self.alarm.winner

    @property
    def onset_time(self) -> float | None:
        """The change-time estimate of the alarm (None while OK)."""
        return self.alarm.onset_time

    @property
    def g(self) -> float:
        """The largest CUSUM, in units of its threshold (an alarm at 1)."""
        return self.alarm.g

    def reset(self) -> None:
        """Every CUSUM to 0, a new warm-up; the learnt model is kept (the conditions are)."""
        self.alarm.reset()
        self._pending.clear()
        self.reverse = 0.0

    def restart(self, warmup_s: float) -> None:
        """:meth:`reset` with a warm-up of ``warmup_s`` from the next sample (the estimator
        re-initialised its filter: the wind and the sensors are what the model learnt)."""
        self.alarm.warmup = max(0.0, float(warmup_s))
        self.reset()

    def _commit(self, samples: Iterable[tuple[Sequence[float], Any]]) -> None:
        """Teach the fault-free model (and the learner) these samples."""
        changed = False
        learner = self.learner
        for llrs, item in samples:
            if learner is not None:
                learner(item)
            for m, x in zip(self.models, llrs):
                changed |= m.add(x)
        if changed:
            self._thresholds()

    def update(
        self,
        t: float,
        xs: Sequence[float] | None,
        clear_condition: bool,
        item: Any = None,
        affine: tuple[float, float] = (1.0, 0.0),
    ) -> int:
        """One sample: the statistic x of each hypothesis (None: no evidence this sample), the
        caller's clear condition, the front end's ``item`` to learn from, and (a, c) of
        l = a x + c. Returns the level."""
        alarm = self.alarm
        a, c = affine
        a0, c0 = self._affine
        if abs(a - a0) > AFFINE_TOLERANCE * abs(a0) or abs(c - c0) > AFFINE_TOLERANCE * abs(c0):
            self._affine = affine
            self._thresholds()
        if alarm.level == ERROR:
            if xs is not None and math.isfinite(xs[alarm.winner]):
                j = alarm.winner
                lo, hi = self._bounds[j]
                llr = a * min(max(xs[j], lo), hi) + c
                self.reverse = max(0.0, self.reverse - llr / self.h[j])
            level = alarm.update(t, None, clear_condition and self.reverse > 1.0)
            if level != ERROR:
                self.reverse = 0.0
            return level
        if xs is None or alarm.warming_up(t) or not all(map(math.isfinite, xs)):
            return alarm.update(t, None, False)  # no evidence (a NaN would poison g for good)
        clipped = [min(max(x, lo), hi) for x, (lo, hi) in zip(xs, self._bounds)]
        level = alarm.update(t, [(a * x + c) / h for x, h in zip(clipped, self.h)], False)
        if level == ERROR:
            self._pending.clear()  # an alarm's samples never enter the fault-free model
            self.reverse = 0.0
            return level
        pending = self._pending
        pending.append((clipped, item))
        if all(cu.g == 0.0 for cu in alarm.cusums):
            self._commit(pending)
            pending.clear()
        elif len(pending) > self.max_pending:
            self._commit((pending.popleft(),))
        return level
