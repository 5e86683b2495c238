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
set from fault-free runs rather than from Siegmund's formula: see
``docs/evaluation/gain_detection_limit.md``.
"""

from __future__ import annotations

from hawt_fdi_common.adaptive_cusum import AdaptiveCusum
from hawt_fdi_common.cusum import CusumAlarm

# prior fault-free model of l_j for the adaptive detector (default point, gain bank: drift -0.24,
# long-run variance 2.4 nats^2 per sample; forgotten within the memory)
PRIOR_DRIFT = -0.25
PRIOR_LRV = 1.25


class ModeCusum:
    """A CUSUM per faulty mode against the nominal mode (one :class:`CusumAlarm`)."""

    def __init__(
        self,
        n_modes: int,
        nominal: int,
        h: float,
        warmup_s: float,
        threshold_clear: float,
        clear_hold_s: float,
    ) -> None:
        self.nominal = nominal
        self.faulty = [j for j in range(n_modes) if j != nominal]
        self.clear = float(threshold_clear)
        self.alarm = CusumAlarm(len(self.faulty), h, clear_hold_s, warmup_s)

    @property
    def h(self) -> float:
        """The CUSUM threshold [nats]."""
        return self.alarm.h

    @property
    def g(self) -> dict[int, float]:
        """The CUSUM of each faulty mode."""
        return {j: c.g for j, c in zip(self.faulty, self.alarm.cusums)}

    @property
    def mode(self) -> int:
        """The faulty mode of the largest CUSUM: the one an alarm names."""
        return self.faulty[self.alarm.winner]

    @property
    def onset_time(self) -> float | None:
        """The change-time estimate of the alarm (None while OK)."""
        return self.alarm.onset_time

    @property
    def level(self) -> int:
        """The alarm level."""
        return self.alarm.level

    def reset(self) -> None:
        """Every CUSUM to 0 and a new warm-up (the filters were re-initialised)."""
        self.alarm.reset()

    def restart(self, warmup_s: float) -> None:
        """:meth:`reset` with a warm-up of ``warmup_s`` (a health re-initialisation); an
        adaptive CUSUM keeps its learnt fault-free model."""
        self.alarm.warmup = max(0.0, float(warmup_s))
        self.alarm.reset()

    def update(self, t: float, log_likelihoods: list[float] | None, p_fault: float) -> int:
        """One sample: ``log_likelihoods`` of every mode (None: no update this sample), the
        probability of the faulty modes together. Returns the level; ``mode`` and
        ``onset_time`` describe the alarm."""
        llrs = None
        if log_likelihoods is not None:
            ref = log_likelihoods[self.nominal]
            llrs = [log_likelihoods[j] - ref for j in self.faulty]
        return self.alarm.update(t, llrs, p_fault < self.clear)


class AdaptiveModeCusum(ModeCusum):
    """:class:`ModeCusum` whose threshold follows from an online fault-free model (the
    ``adaptive`` detector, :class:`~hawt_fdi_common.adaptive_cusum.AdaptiveCusum`).

    The l_j are not exact log-likelihood ratios (the interacting filters share mixed states, and
    wind the model cannot follow biases them), so their fault-free drift and long-run variance are
    learnt online per faulty mode instead of assumed, and h_j follows from the design mean time
    between false alarms. An ERROR clears when the reverse CUSUM has gathered as much evidence for
    the nominal mode and the faulty modes' probability has stayed below ``threshold_clear`` for
    ``clear_hold`` s.
    """

    def __init__(
        self,
        n_modes: int,
        nominal: int,
        *,
        Ts: float,
        warmup_s: float,
        threshold_clear: float,
        clear_hold_s: float,
        adaptive: dict,
    ) -> None:
        self.nominal = nominal
        self.faulty = [j for j in range(n_modes) if j != nominal]
        self.clear = float(threshold_clear)
        a = adaptive
        block = max(1, int(round(a["block"] / Ts)))
        self.alarm = AdaptiveCusum(
            len(self.faulty),
            mtbfa_samples=a["mtbfa_hours"] * 3600.0 / Ts,
            drift=PRIOR_DRIFT,
            lrv=a["prior_lrv"] * PRIOR_LRV,
            memory=max(2, int(round(a["memory"] / Ts))),
            block=block,
            prior_blocks=a["prior_time"] / (block * Ts),
            clip=a["clip"],
            max_pending=max(1, int(round(a["max_pending"] / Ts))),
            clear_hold_s=clear_hold_s,
            warmup_s=warmup_s,
        )

    @property
    def h(self) -> float:
        """The largest of the current thresholds [nats]."""
        return max(self.alarm.h)
