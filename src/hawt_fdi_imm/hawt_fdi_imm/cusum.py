"""Likelihood-ratio CUSUM on the IMM's model-conditional likelihoods (the ``cusum`` detector).

Basseville & Nikiforov (section 2.2) for a change from the nominal mode to one of the faulty
modes: per faulty mode j a CUSUM of the log-likelihood ratio of its filter against the nominal
filter, from the same IMM cycle (table 7.1, step 3),

    l_j(k) = log L_j(k) - log L_nom(k),    g_j(k) = max(0, g_j(k-1) + l_j(k)),

ERROR when max_j g_j > h, WARN above h / 2; the alarm names the mode of the largest g_j and its
onset is the first sample after that CUSUM's last zero (the change-time estimate). An ERROR
clears when the probability of the faulty modes stays below ``threshold_clear`` for
``clear_hold`` s; then every g restarts from 0. Samples without a measurement update carry no
evidence, nor do the first ``warmup_s`` s (the filters' start-up).

Why: the probability rule waits until the IMM's mixing has moved the probability mass, which
with pi11 = 0.999 takes several seconds of evidence more than the likelihoods themselves carry.
The l_j are not exact log-likelihood ratios (the interacting filters share mixed states), so h is
set from fault-free runs rather than from Siegmund's formula: see ``docs/evaluation/gain_detection_limit.md``.
"""

from __future__ import annotations

from hawt_fdi_common.alarm import ERROR, OK, WARN
from hawt_fdi_common.detectors import _EPS_T, HoldHysteresis


class ModeCusum:
    """A bank of CUSUMs, one per faulty mode, against the nominal mode."""

    def __init__(
        self,
        n_modes: int,
        nominal: int,
        h: float,
        warmup_s: float,
        threshold_clear: float,
        clear_hold_s: float,
    ) -> None:
        if not h > 0.0:
            raise ValueError(f"cusum_h: expected a positive threshold, found {h!r}")
        self.nominal = nominal
        self.faulty = [j for j in range(n_modes) if j != nominal]
        self.h = float(h)
        self.warn = 0.5 * self.h
        self.warmup = max(0.0, float(warmup_s))
        self.clear = float(threshold_clear)
        self.hh = HoldHysteresis(
            0.0, clear_hold_s
        )  # ERROR and its clearing, as the KF's CUSUM does
        self.reset()

    def reset(self) -> None:
        self.g = {j: 0.0 for j in self.faulty}
        self.start: dict[int, float | None] = {j: None for j in self.faulty}
        self.level = OK
        self.mode = self.faulty[0]
        self.onset_time: float | None = None
        self._t0: float | None = None
        self.hh.reset()

    def update(self, t: float, log_likelihoods: list[float] | None, p_fault: float) -> int:
        """One sample: ``log_likelihoods`` of every mode (None: no update this sample), the
        probability of the faulty modes together. Returns the level; ``mode`` and
        ``onset_time`` describe the alarm."""
        if self._t0 is None:
            self._t0 = t
        if self.level == ERROR:
            if self.hh.update(t, False, p_fault < self.clear) != ERROR:
                self.reset()
                self._t0 = t - self.warmup  # no new warm-up after a clear
            return self.level
        if log_likelihoods is not None and t - self._t0 >= self.warmup - _EPS_T:
            ref = log_likelihoods[self.nominal]
            g, start = self.g, self.start
            for j in self.faulty:
                v = g[j] + (log_likelihoods[j] - ref)
                if v <= 0.0:
                    g[j] = 0.0
                    start[j] = None
                else:
                    g[j] = v
                    if start[j] is None:
                        start[j] = t
        j = self.faulty[0] if len(self.faulty) == 1 else max(self.faulty, key=self.g.__getitem__)
        top = self.g[j]
        self.mode = j
        if top > self.h:
            self.hh.update(t, True, False)
            self.level = ERROR
            self.onset_time = self.start[j]
        elif top > self.warn:
            self.level = WARN
            self.onset_time = self.start[j]
        else:
            self.level = OK
            self.onset_time = None
        return self.level
