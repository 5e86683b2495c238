"""The CUSUM accumulator and the alarm logic every CUSUM detector shares.

Page's CUSUM (Basseville & Nikiforov, section 2.2) of a log-likelihood ratio l(k):

    g(k) = max(0, g(k-1) + l(k)),

with the change-time estimate "first sample after the last zero of g". :class:`CusumAlarm` turns
one or several such CUSUMs (one per fault hypothesis) into alarm levels: ERROR when the largest g
exceeds h, WARN ("suspected") once it passes :data:`WARN_FRACTION` h, until that CUSUM is
back at 0 (no WARN/OK chattering within one excursion); an ERROR stands until a clear
condition has held for ``clear_hold`` seconds, then every g restarts from 0. The first
``warmup_s`` seconds after the start (or a :meth:`CusumAlarm.reset`) carry no evidence: the
filter's start-up transient.

Example:
    >>> alarm = CusumAlarm(n=1, h=2.0, clear_hold_s=0.5, warmup_s=0.0)
    >>> [alarm.update(0.1 * k, [0.8], False) for k in range(4)]
    [0, 1, 2, 2]
    >>> alarm.onset_time
    0.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hawt_fdi_common.alarm import ERROR, OK, WARN
from hawt_fdi_common.hysteresis import EPS_T, HoldHysteresis

WARN_FRACTION = 0.5  # WARN when the largest CUSUM passes this fraction of h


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


class Cusum:
    """g(k) = max(0, g(k-1) + l(k)), and ``start``: the first sample after the last zero."""

    def __init__(self) -> None:
        self.g = 0.0
        self.start: float | None = None

    def reset(self) -> None:
        """g = 0, no change-time estimate."""
        self.g = 0.0
        self.start = None

    def add(self, t: float, llr: float) -> float:
        """Accumulate the log-likelihood ratio ``llr`` of the sample at time ``t``; returns g."""
        g = self.g + llr
        if g <= 0.0:
            g = 0.0
            self.start = None
        elif self.start is None:
            self.start = t
        self.g = g
        return g


class CusumAlarm:
    """Alarm levels from ``n`` CUSUMs, one per fault hypothesis (see the module docstring)."""

    def __init__(self, n: int, h: float, clear_hold_s: float, warmup_s: float) -> None:
        if not h > 0.0:
            raise ValueError(f"cusum_h: expected a positive CUSUM threshold, found {h!r}")
        self.cusums = [Cusum() for _ in range(n)]
        self.h = float(h)
        self.warn = WARN_FRACTION * self.h
        self.warmup = max(0.0, float(warmup_s))
        self.hold = HoldHysteresis(0.0, clear_hold_s)  # an ERROR and its clearing
        self.reset()

    def reset(self) -> None:
        """Every g to 0, level OK, and a new warm-up from the next sample."""
        self.restart()
        self._t0: float | None = None

    def restart(self) -> None:
        """Every g to 0 and level OK (after a cleared alarm: no new warm-up)."""
        for c in self.cusums:
            c.reset()
        self.hold.reset()
        self.level = OK
        self.winner = 0  # the hypothesis of the largest g
        self.onset_time: float | None = None

    def warming_up(self, t: float) -> bool:
        """Whether the sample at ``t`` falls in the warm-up (it would carry no evidence)."""
        return self._t0 is None or t - self._t0 < self.warmup - EPS_T

    @property
    def g(self) -> float:
        """The largest CUSUM value."""
        return self.cusums[self.winner].g

    def update(self, t: float, llrs: Sequence[float] | None, clear_condition: bool) -> int:
        """One sample: the log-likelihood ratio of each hypothesis (None: no evidence this
        sample) and whether the clear condition holds. Returns the level."""
        if self._t0 is None:
            self._t0 = t
        if self.level == ERROR:
            if self.hold.update(t, False, clear_condition) != ERROR:
                self.restart()
            return self.level
        cusums = self.cusums
        if llrs is not None and t - self._t0 >= self.warmup - EPS_T:
            for c, llr in zip(cusums, llrs):
                c.add(t, llr)
        j = 0 if len(cusums) == 1 else max(range(len(cusums)), key=lambda i: cusums[i].g)
        self.winner = j
        g = cusums[j].g
        if g > self.h:
            self.hold.update(t, True, False)
            self.level = ERROR
        elif g > self.warn or (self.level == WARN and g > 0.0):
            self.level = WARN  # a WARN stands until its excursion ends (g back at 0)
        else:
            self.level = OK
        self.onset_time = cusums[j].start if self.level != OK else None
        return self.level
