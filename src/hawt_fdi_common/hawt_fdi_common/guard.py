"""Input guard and health state machine shared by every estimator (KF and both IMMs).

Every estimator calls one :class:`Guard` from its ``advance()``, so the live node, bag replay and
offline runs reject the same samples and raise the same alarms. Plain Python, no rclpy.

Per sample, in this order:

1. **Stamp sanity** (:meth:`Guard.admit_stamp`) against the estimator's notion of "now", the last
   accepted stamp: a stamp not after it (old or duplicated) or more than ``guard.future_samples``
   sample times ahead of it is rejected and does NOT move "now" (three samples stamped 1e6 s do not
   make every later sample old). Within one run the plant clock never jumps (losing the plant
   ends the run), so "now" is re-synchronised only at the start, when the very first stamp was
   the absurd one: while fewer than ``guard.resync_samples`` stamps have been accepted, a run of
   that many consecutive refused stamps one sample time apart moves "now" (``resyncs``; the
   estimator re-initialises). A gap in the stamps (samples lost, item 5) must therefore be
   shorter than the window: after a longer one every later sample is refused (here and by the
   pairer, ``dropped_future``); raise ``guard.future_samples`` for links that may be cut longer
   (docs/across_hosts.md).
2. **Physical plausibility** (:meth:`Guard.clean`): rotor speed in [``controller.rotor_speed_min``,
   ``controller.rotor_speed_max``], |nodding acceleration| <= ``guard.acc_max``, pitch command in
   [``controller.pitch_min``, ``controller.pitch_max``] (the range the controller can command);
   anything else (+-inf, 1e308) is replaced by NaN, i.e. a skipped measurement row or a held
   command (counted in ``rejected_inputs``). A missing input (NaN: a sensor that publishes
   NaN, or a topic the pairer released the sample without) is skipped the same way and
   counted in ``missing_inputs``, if the estimator uses it (``used``: the SISO KF does not
   use the acceleration). Either way the estimator does not see that sample whole, and its
   alarm says so (below), as it does for a refused stamp.
3. **Innovation gating**: the estimator's filter skips the measurement update when the normalized
   innovation squared nu' S^-1 nu exceeds the chi-square quantile of m degrees of freedom at the
   tail probability ``gate_probability`` (:meth:`Guard.gate`; counted in ``gated``). A single
   outlier inside the physical bounds therefore never enters the state. The gate applies from
   ``reconverge_time`` s after the first sample or a re-initialisation on (while the filter
   converges from its prior, large innovations are expected and must enter the state).
   The quantile assumes the innovations have the covariance S the filter computes; on a noisier
   sensor or a wind the model does not follow they are larger, and a fixed gate would reject
   ordinary samples (measured: 1 % with the noise doubled). So the gate is scaled by the
   innovations' own level, covariance matching (:meth:`Guard.observe_nis`): the running mean
   of nu' S^-1 nu per row over the accepted updates (memory ``gate_adapt_time`` s; each sample's
   share bounded by the gate, so an outlier cannot widen it), never below 1 (never tighter than
   designed). An outlier is isolated; an abrupt fault is not: sigma 1 -> 1/2 in rough wind makes
   the innovations exceed the gate again and again from its first sample on, and a gate that
   kept rejecting them would blind the estimator to the fault (measured, turbulence intensity
   0.25: input_invalid flicker at the onset and, in 1 of 8 seeds, a divergence reset instead of
   the fault's alarm). With ``gate_lift_window`` > 0 a second gated sample within that many s
   of the last one lifts the gate (:attr:`Guard.active_gates`): the updates are taken, and the
   gate re-arms once no innovation has exceeded it for ``reconverge_time`` s. It is off by
   default: a burst of plausible but wrong samples (a sensor offset for 2 s) then enters the
   state and raises a false fault alarm, where the gate held would show ``input_invalid`` and
   re-initialise: a wrong diagnosis is worse than an honest "cannot see".
4. **Health** (:meth:`Guard.verdict`): the filter has diverged when its outputs are not finite,
   when a state leaves its bounds (wind speed outside [``wind_speed_min``, ``wind_speed_max``],
   the KF's gain outside [``gain_min``, ``gain_max``] or its wind standard deviation above
   ``wind_std_max``) or after ``max_gated`` consecutive gated samples (the filter no longer
   follows the plant; with ``gate_lift_window`` > 0 the gate lifts before that). The
   estimator then re-initialises itself (``resets``, ``diverged``) and re-converges for
   ``reconverge_time`` s.

5. **Gaps** (:meth:`Guard.admit_stamp`): an accepted stamp more than one sample time after
   "now" means samples were lost on the way (a cut link across hosts, a BEST_EFFORT stream);
   they are counted (``input_gaps``, ``gap_samples``: the samples missing). A gap longer than
   ``guard.gap_warn`` s is shown as WARN ``input_gap`` (estimate: the gap length [s], onset:
   the last stamp before it) until ``reconverge_time`` s after it, with the chi-square gate off
   meanwhile, so the stale state re-converges. Up to ``guard.gap_reset`` s the estimator
   bridges the gap (the IMM by prediction-only cycles, the KF by its one step); after a longer
   gap its state is too stale (over 10 s the wind moves by about 1 m/s, which a one-step KF
   prediction blames on sigma: a false pitch_gain ERROR), so it re-initialises before the
   sample, as on a re-synchronisation. Samples that arrive late but complete (a
   RELIABLE/KEEP_ALL stream after the link is back) leave no gap in the stamps: they give the
   numbers an uncut run gives.
6. **Observability** (:meth:`Guard.observe_pitch`): with the pitch command within
   ``guard.limit_margin`` of ``controller.pitch_min`` or ``pitch_max`` (below rated the
   controller holds the fine pitch; in a saturation the loop is open) the actuator cannot be
   seen. Until ``guard.observable_after`` s after it left the limit, the estimator learns
   nothing (the KF holds sigma-hat and its variance, the IMM its mode probabilities, neither
   detector takes evidence) and the alarm is WARN ``not_observable``, never a fault.

The alarm never says "OK, no fault" while the estimator cannot see: while a sample is rejected
(stamp, bounds or gate) or lacks an input the alarm is WARN with ``fault_type: input_invalid``,
ERROR once inputs have been rejected or missing continuously for ``error_after`` s; while
re-converging it is WARN ``estimator_reset`` (ERROR after ``error_after`` s). The detector's own
alarm wins when it is more severe (a standing fault re-raised during the re-convergence shows at
once); after it, the alarm is the detector's verdict again. The node publishes the same alarm
on /diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hawt_fdi_common.alarm import ERROR, WARN, AlarmState

INPUT_INVALID = "input_invalid"
ESTIMATOR_RESET = "estimator_reset"
INPUT_GAP = "input_gap"
NOT_OBSERVABLE = "not_observable"
# the guard's counters, merged into the estimator's one set (hawt_fdi_common.estimator.COUNTERS)
GUARD_COUNTERS = ("rejected_inputs", "missing_inputs", "rejected_stamps", "gated", "diverged",
                  "resyncs", "input_gaps", "gap_samples")  # fmt: skip

_HEALTH = (INPUT_INVALID, ESTIMATOR_RESET, INPUT_GAP, NOT_OBSERVABLE)


def chi2_quantile(dof: int, tail: float) -> float:
    """The chi-square quantile of ``dof`` degrees of freedom, upper tail probability ``tail``."""
    from scipy.stats import chi2

    return float(chi2.isf(tail, dof))


class StampWindow:
    """Stamp sanity against "now", the last accepted stamp [ns] (module text, item 1).

    A stamp is accepted when it is after "now" and at most ``ahead_ns`` ahead of it. A refused
    stamp never moves "now"; it is counted under ``old_key`` (not after "now") or ``future_key``
    and always under ``future_key``'s sibling ``rejected_key`` if given. Only while fewer than
    ``resync_samples`` stamps have been accepted (the start: the very first stamp may be the
    absurd one) does a run of ``resync_samples`` consecutive refused stamps one sample time apart
    re-synchronise "now" (``resyncs``); ``resync_samples`` 0 never re-synchronises.
    """

    def __init__(
        self,
        dt_ns: int,
        ahead_ns: int,
        resync_samples: int,
        counters: dict[str, int],
        old_key: str,
        rejected_key: str,
    ) -> None:
        self.dt_ns, self.ahead_ns, self.resync_samples = dt_ns, ahead_ns, resync_samples
        self.counters, self.old_key, self.rejected_key = counters, old_key, rejected_key
        for key in (old_key, rejected_key, "resyncs"):
            counters.setdefault(key, 0)
        self.reset()

    @classmethod
    def from_settings(
        cls, s: GuardSettings, counters: dict[str, int], old_key: str, rejected_key: str
    ) -> StampWindow:
        """The window of ``guard.future_samples`` sample times of a scenario's settings."""
        dt_ns = int(round(s.Ts * 1e9))
        return cls(dt_ns, s.future_samples * dt_ns, s.resync_samples, counters, old_key,
                   rejected_key)  # fmt: skip

    def reset(self) -> None:
        """Forget "now"."""
        self.now: int | None = None
        self.chain: tuple[int, int] | None = None  # (last refused stamp, run length)
        self.accepted = 0

    def admit(self, stamp: int) -> int:
        """1: accepted (now = stamp); 0: refused; 2: a re-synchronisation (now = stamp)."""
        now = self.now
        if now is None or now < stamp <= now + self.ahead_ns:
            self.now, self.chain = stamp, None
            self.accepted += 1
            return 1
        c = self.counters
        c[self.rejected_key] += 1
        if stamp <= now:
            c[self.old_key] += 1
        chain = self.chain
        run = chain[1] + 1 if chain is not None and 0 < stamp - chain[0] <= 2 * self.dt_ns else 1
        if self.accepted < self.resync_samples <= run:
            c["resyncs"] += 1
            self.now, self.chain = stamp, None
            self.accepted = 1
            return 2
        self.chain = (stamp, run)
        return 0


def command_deviation(
    pitch_command: float, theta_bar: float, last: float, counters: dict[str, int]
) -> float:
    """u(k) = theta(k) - theta_bar of a cleaned command; a missing one (NaN: absent or refused by
    :meth:`Guard.clean`) holds ``last``, the previous u (counted in ``command_held``)."""
    if pitch_command == pitch_command:
        return pitch_command - theta_bar
    counters["command_held"] += 1
    return last


@dataclass(frozen=True)
class GuardSettings:
    """The bounds and health settings of ``cfg["guard"]`` resolved against the operating point."""

    Ts: float
    rotor_speed_min: float
    rotor_speed_max: float
    acc_max: float
    pitch_min: float
    pitch_max: float
    gate_probability: float
    gate_adapt_time: float
    gate_lift_window: float
    future_samples: int
    resync_samples: int
    error_after: float
    max_gated: int
    reconverge_time: float
    reset_warmup: float
    gap_warn: float
    gap_reset: float
    wind_speed_min: float
    wind_speed_max: float
    gain_min: float
    gain_max: float
    wind_std_max: float
    limit_margin: float
    observable_after: float

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> GuardSettings:
        """The settings of a validated scenario (defaults in :mod:`hawt_fdi_common.schema`)."""
        g, c = cfg["guard"], cfg["controller"]
        bounds = ("rotor_speed_min", "rotor_speed_max", "pitch_min", "pitch_max")
        names = set(cls.__dataclass_fields__) - {"Ts", *bounds}
        return cls(
            Ts=float(cfg["sample_time"]),
            **{k: c[k] for k in bounds},  # the controller's ranges: one source for both
            **{k: g[k] for k in names},
        )


class Guard:
    """Stamp sanity, plausibility bounds, the chi-square gate thresholds and the health state
    machine of one estimator (module text). ``counters`` is the estimator's counter dict;
    ``used`` says which of (rotor speed, acceleration, command) the estimator uses (a missing
    input it does not use is no evidence lost)."""

    def __init__(
        self,
        settings: GuardSettings,
        counters: dict[str, int],
        detector: str,
        used: tuple[bool, bool, bool] = (True, True, True),
    ) -> None:
        s = self.settings = settings
        self.counters = counters
        for key in GUARD_COUNTERS:
            counters.setdefault(key, 0)
        self.detector = detector
        self.used = used
        self.window = StampWindow.from_settings(s, counters, "stale_samples", "rejected_stamps")
        self._reconverge_ns = int(round(s.reconverge_time * 1e9))
        # gate thresholds by the number of measurement rows used (index 0: unused): the design
        # quantiles, and those scaled by the innovations' level (item 3, observe_nis)
        self.design_gates = [math.inf] + [chi2_quantile(m, s.gate_probability) for m in (1, 2, 3)]
        self._nis_alpha = min(1.0, s.Ts / s.gate_adapt_time) if s.gate_adapt_time > 0 else 0.0
        self._lo = (s.rotor_speed_min, -s.acc_max, s.pitch_min)
        self._hi = (s.rotor_speed_max, s.acc_max, s.pitch_max)
        self.state_bounds = (s.wind_speed_min, s.wind_speed_max, s.gain_min, s.gain_max,
                             s.wind_std_max)  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Forget "now", the rejection run and the re-convergence (a full estimator reset)."""
        self.window.reset()
        self._bad_since: float | None = None  # start [s] of the current rejection run
        self._bad_samples = 0  # its length in samples
        self._reset_at: float | None = None  # time [s] of the last health re-initialisation
        self._reset_since = 0.0  # start [s] of the re-convergence episode (resets in a row)
        self._gated_run = 0
        # the gate's level (kept through a health re-initialisation: the conditions stay)
        self.gates = list(self.design_gates)
        self.seeing = True  # the pitch loop is closed (observe_pitch)
        self._limit_at: float | None = None  # last time [s] the command sat at a pitch limit
        self.nis_level = 1.0  # running mean of nu' S^-1 nu per row (1: the model's S is right)
        self.lifted = False  # the gate lifted: repeated exceedances are a change (item 3)
        self._last_gated = self._last_exceeded = -math.inf  # times [s]
        self.quiet = True  # no rejection run, no re-convergence, no gated run: verdict is a no-op
        self._gate_from = 0  # stamp [ns] from which the gate applies
        self.gating = False  # whether the chi-square gate applies (not while converging)
        self._gap: tuple[float, float] | None = None  # (start, end) [s] of the gap shown

    # ------------------------------------------------------------------ inputs
    def admit_stamp(self, stamp: int) -> int:
        """1 if ``stamp`` is accepted (it becomes "now"), 0 if rejected, 2 if it re-synchronises
        "now" at the start (:class:`StampWindow`) or follows a gap longer than ``gap_reset``
        (item 5): the caller then re-initialises its filter before using the sample."""
        before = self.window.now
        admitted = self.window.admit(stamp)
        if admitted and before is not None and stamp - before > self.window.dt_ns * 3 // 2:
            if self._gap_seen(before, stamp):  # (a jump back at the start is no gap)
                admitted = 2
        if admitted == 2 or before is None:
            self._gate_from, self.gating = stamp + self._reconverge_ns, False
        elif admitted == 1:  # (a refused stamp leaves the gate as it was)
            self.gating = stamp >= self._gate_from
        return admitted

    def _gap_seen(self, before: int, stamp: int) -> bool:
        """Samples between the stamps ``before`` and ``stamp`` [ns] were lost (item 5); whether
        the filter must re-initialise (a gap longer than ``gap_reset``)."""
        dt = self.window.dt_ns
        c = self.counters
        c["input_gaps"] += 1
        c["gap_samples"] += max(1, round((stamp - before) / dt) - 1)
        lost = (stamp - before - dt) * 1e-9
        if lost <= self.settings.gap_warn:
            return False
        self._gap, self.quiet = (before * 1e-9, stamp * 1e-9), False
        self._gate_from, self.gating = stamp + self._reconverge_ns, False
        return lost > self.settings.gap_reset

    def clean(
        self, rotor_speed: float, acc_nodding: float, pitch_command: float
    ) -> tuple[float, float, float, int]:
        """The three inputs with every implausible one (or not a finite number) replaced by NaN,
        and how many of those the estimator uses were implausible (``rejected_inputs``) or
        missing (NaN, ``missing_inputs``): the sample's alarm shows ``input_invalid`` if any."""
        lo, hi = self._lo, self._hi
        if (
            type(rotor_speed) is float
            and type(acc_nodding) is float
            and type(pitch_command) is float
            and lo[0] <= rotor_speed <= hi[0]
            and lo[1] <= acc_nodding <= hi[1]
            and lo[2] <= pitch_command <= hi[2]
        ):
            return rotor_speed, acc_nodding, pitch_command, 0  # the usual case
        out = []
        bad = missing = 0
        for i, v in enumerate((rotor_speed, acc_nodding, pitch_command)):
            try:
                f = float(v)
            except (TypeError, ValueError):
                f = math.inf  # not a number at all: implausible, not missing
            if lo[i] <= f <= hi[i]:
                out.append(f)
                continue
            out.append(math.nan)
            if self.used[i]:
                if f != f:
                    missing += 1
                else:
                    bad += 1
        c = self.counters
        c["rejected_inputs"] += bad
        c["missing_inputs"] += missing
        return out[0], out[1], out[2], bad + missing

    @property
    def active_gates(self) -> list[float] | None:
        """The thresholds by rows used for this sample's update; None: no gate (converging, or
        lifted by repeated exceedances: item 3)."""
        return self.gates if self.gating and not self.lifted else None

    def observe_nis(self, t: float, nis: float, rows: int, gated: bool) -> None:
        """The nu' S^-1 nu of the sample at ``t`` [s] on ``rows`` rows, ``gated`` if the gate
        rejected it (item 3): a second gated sample within ``gate_lift_window`` s lifts the
        gate, which re-arms after ``reconverge_time`` s without an exceedance; an accepted
        update moves the running mean per row towards it (its share bounded by the design
        gate), and the gates are the design quantiles times max(1, that mean)."""
        if not 0 < rows < len(self.gates) or not nis >= 0.0:  # (NaN: no evidence)
            return
        s = self.settings
        if gated:
            if t - self._last_gated <= s.gate_lift_window:
                self.lifted, self._last_exceeded = True, t
            self._last_gated = t
            return
        if self.lifted:
            if nis > self.gates[rows]:
                self._last_exceeded = t
            elif t - self._last_exceeded >= s.reconverge_time:
                self.lifted = False
        a = self._nis_alpha
        if a == 0.0:
            return
        design = self.design_gates
        self.nis_level += a * (min(nis, design[rows]) / rows - self.nis_level)
        if self.nis_level > 1.0 or self.gates[1] != design[1]:  # (at the design: no new list)
            scale = self.nis_level if self.nis_level > 1.0 else 1.0
            self.gates = [math.inf, design[1] * scale, design[2] * scale, design[3] * scale]

    def out_of_bounds(self, wind: float, gain: float = 1.0, wind_std: float = 0.0) -> bool:
        """Whether the filter's states have left their bounds (or are not finite)."""
        w0, w1, g0, g1, smax = self.state_bounds
        return not (w0 <= wind <= w1 and g0 <= gain <= g1 and 0.0 <= wind_std <= smax)

    # ------------------------------------------------------------------ health
    def reinitialised(self, t: float) -> None:
        """The estimator re-initialised itself at ``t`` [s] (a clock re-synchronisation): the
        alarm shows ``estimator_reset`` while it re-converges. A re-initialisation before the
        last one has re-converged continues its episode: an estimator that keeps resetting
        shows ERROR after ``error_after`` s, as one whose inputs keep being rejected."""
        if self._reset_at is None or t - self._reset_at >= self.settings.reconverge_time:
            self._reset_since = t
        self._reset_at, self._gated_run, self.quiet = t, 0, False
        self._gate_from = int(round(t * 1e9)) + self._reconverge_ns
        self.gating = self.lifted = False

    def observe_pitch(self, t: float, pitch_command: float) -> bool:
        """Whether the pitch loop is closed at sample time ``t`` [s] (item 6): False while the
        cleaned command sits within ``guard.limit_margin`` of a pitch limit (below rated the
        controller holds the fine pitch; the loop is open and sigma cannot be seen) and for
        ``guard.observable_after`` s after it left. The estimator then learns nothing from the
        sample (no sigma update, no detector evidence) and its alarm is WARN not_observable."""
        s = self.settings
        if pitch_command == pitch_command and (
            pitch_command <= s.pitch_min + s.limit_margin
            or pitch_command >= s.pitch_max - s.limit_margin
        ):
            self._limit_at = t
        seeing = self._limit_at is None or t - self._limit_at >= s.observable_after
        if not seeing:
            self.quiet = False
            if self.seeing:
                self.counters["not_observable"] = self.counters.get("not_observable", 0) + 1
        self.seeing = seeing
        return seeing

    def verdict(
        self, t: float, alarm: AlarmState, rejected: bool, gated: bool, diverged: bool
    ) -> tuple[AlarmState, bool]:
        """The alarm of this sample and whether the estimator must re-initialise now.

        ``rejected``: an input of the sample was refused (stamp or bounds); ``gated``: the
        update was gated out; ``diverged``: the filter's outputs are not finite or out of bounds.
        """
        self.quiet = False  # (recomputed below)
        if gated:
            self._gated_run += 1
            if self._gated_run >= self.settings.max_gated:
                diverged = True
        elif not rejected:
            self._gated_run = 0
        reset = False
        if diverged:
            self.counters["diverged"] += 1
            self.reinitialised(t)
            reset = True
        if rejected or gated:
            if self._bad_since is None:
                self._bad_since, self._bad_samples = t, 0
            self._bad_samples += 1
            age = max(t - self._bad_since, self._bad_samples * self.settings.Ts)
            return self._worse(alarm, INPUT_INVALID, age, t), reset
        self._bad_since = None
        if self._gap is not None:
            start, end = self._gap
            if t - end < self.settings.reconverge_time:
                return self._gap_alarm(alarm, start, end), reset
            self._gap = None
        if self._reset_at is not None:
            if t - self._reset_at < self.settings.reconverge_time:
                return self._worse(alarm, ESTIMATOR_RESET, t - self._reset_since, t), reset
            self._reset_at = None
        if not self.seeing:
            return self._not_observable(alarm), reset
        self.quiet = self._gated_run == 0
        return alarm, reset

    def _not_observable(self, alarm: AlarmState) -> AlarmState:
        """WARN ``not_observable`` unless ``alarm`` is worse (a fault found before stays)."""
        if alarm.level > WARN or (alarm.level == WARN and alarm.fault_type not in _HEALTH):
            return alarm
        what = "pitch at its limit (below rated or saturated): the pitch loop is open, " \
            "the actuator cannot be seen"
        onset = self._limit_at if self._limit_at is not None else math.nan
        return AlarmState(WARN, NOT_OBSERVABLE, math.nan, onset, what, self.detector)

    def rejected_alarm(self, last: AlarmState) -> AlarmState:
        """The alarm of a sample whose stamp was refused (time: the estimator's "now")."""
        t = self.window.now * 1e-9  # the estimator's "now" (set: a stamp was refused against it)
        self.quiet = False
        if self._bad_since is None:
            self._bad_since, self._bad_samples = t, 0
        # the plant time does not advance on refused stamps: their count measures the duration
        self._bad_samples += 1
        age = max(t - self._bad_since, self._bad_samples * self.settings.Ts)
        return self._worse(last, INPUT_INVALID, age, t)

    def _gap_alarm(self, alarm: AlarmState, start: float, end: float) -> AlarmState:
        """WARN ``input_gap`` (estimate: the gap [s], onset: its start) unless ``alarm`` is
        worse."""
        if alarm.level > WARN or (alarm.level == WARN and alarm.fault_type not in _HEALTH):
            return alarm
        gap = end - start - self.settings.Ts
        what = (f"input gap: {gap:.1f} s of samples lost before t = {end:.1f} s; "
                "re-converging")  # fmt: skip
        return AlarmState(WARN, INPUT_GAP, gap, start, what, self.detector)

    def _worse(self, alarm: AlarmState, fault_type: str, age: float, t: float) -> AlarmState:
        """The health alarm (WARN, ERROR after ``error_after`` s) unless ``alarm`` is worse."""
        level = ERROR if age >= self.settings.error_after else WARN
        if alarm.level > level or (alarm.level == level and alarm.fault_type not in _HEALTH):
            return alarm
        if fault_type == INPUT_INVALID:
            what = "input rejected or missing: the estimator cannot see the plant"
        else:
            what = "estimator re-initialised: re-converging"
        onset = t - age
        return AlarmState(level, fault_type, math.nan, onset, what, self.detector)

    @property
    def healthy(self) -> bool:
        """No rejection run, no re-convergence, no gap and no open pitch loop shown."""
        return (
            self._bad_since is None and self._reset_at is None and self._gap is None and self.seeing
        )
