"""One diagnosis per turbine (issue 21): the residuals of :mod:`hawt_fdi_diag.residuals` and the
KF's sigma-hat fused into one verdict, isolation first.

The order of the rules is the isolation: a sensor that the estimators read is judged before
anything the estimators say, because a faulty sensor makes every model-based estimator see an
actuator fault.

0. **An implausible reading** (outside the estimators' guard bounds,
   :class:`~hawt_fdi_common.guard.GuardSettings`: +-inf, 1e308) is a missing one, so that it
   never enters a channel's filters or sums.
1. **A reading that stops** (NaN) for ``dropout_samples``: that sensor's fault; shorter: WARN
   ``input_invalid``. A sensor that never gave a reading (a turbine or bag without it) is
   absent, not failed.
2. **A stuck reading** (:class:`~hawt_fdi_diag.residuals.StuckDetector`): that sensor. **An
   accelerometer offset** (:class:`~hawt_fdi_diag.residuals.MeanChannel`): the tower does not
   move away, so the nodding acceleration's block means are zero but for their learned spread.
3. **The speeds disagree** (:class:`~hawt_fdi_diag.residuals.SpeedChannel`): the sensor whose
   reading made the impossible step; if neither did (a slow drift), WARN naming both.
4. **The pitch path** (:class:`~hawt_fdi_diag.residuals.PitchChannel`): a structural change
   (the delay fault's delay, a dynamics fault) is the actuator's: ``pitch_delay`` or
   ``pitch_dynamics``. A gain g in the path is either the actuator's (the rotor then sees the
   pitch scaled too) or the pitch sensor's (the rotor sees the commanded pitch): the KF's
   sigma-hat, which knows the rotor and not the pitch sensor, decides: ``agree_factor`` times
   nearer g than 1 for ``agree_samples`` in a row (``pitch_gain``), or nearer 1 than g for as
   many, ``sensor_wait`` s after the gain anomaly began (``pitch_sensor``: the KF needs that
   long to follow a real gain change, so a sigma-hat still at 1 just after the onset is no
   evidence); until then WARN. A structure is named only after ``gain_clear`` s without a gain
   anomaly and ``structure_hold`` s of its CUSUM above the threshold. Relative,
   because sigma-hat has a bias of its own on a physical actuator (docs/physical_plant.md). A
   one-sample step of the pitch reading comes first: no physical actuator makes one, so it is
   the sensor's. If the estimators' actuator model passes steps (``pade``, ``transport``: a
   gain or delay change then steps the pitch too), only a step larger than what those could
   make: the pitch's deviation from its operating point (a gain in [0, 2]) plus twice its
   change over ``delay_step`` (a switched delay).
5. **No pitch sensor** (older bags): the KF's alarm alone (``pitch_gain``), with its
   ``not_observable`` and ``input_invalid`` WARNs (a KF reset: ``not_observable``). While the
   pitch path still learns its operating point (the first ``3 hp_tau`` samples) the KF's alarm
   is a WARN ``pitch_gain``, which the pitch path then confirms or not.

ERROR diagnoses are latched with their onset (the first sample of the evidence that named
them); the estimate follows the evidence. Channels learn only while no rule has anything to
say, so a fault is never learned as normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from hawt_fdi_common.alarm import AlarmState
from hawt_fdi_common.estimator import COUNTERS, output_of
from hawt_fdi_common.guard import GuardSettings
from hawt_fdi_kf.model_schema import model_delay
from hawt_turbine.linear import pitch_actuator

from hawt_fdi_diag.residuals import (
    DYNAMICS_FAULTS,
    MeanChannel,
    PitchChannel,
    PitchVerdict,
    SpeedChannel,
    StuckDetector,
    chi2_threshold,
    cusum_threshold,
)
from hawt_fdi_diag.settings import DiagnoserSettings
from hawt_fdi_diag.topics import FAULT_TYPES, STATE_KEYS

OK, WARN, ERROR = 0, 1, 2
SENSOR_OF = {
    "rotor": "rotor_speed_sensor",
    "generator": "generator_speed_sensor",
    "acc": "accelerometer",
    "pitch": "pitch_sensor",
}


@dataclass(frozen=True)
class Diagnosis:
    """The turbine's diagnosis at one sample."""

    level: int  # 0 OK, 1 WARN (suspicion, or cannot see), 2 ERROR (diagnosed)
    fault_type: str  # none, pitch_gain, pitch_delay, pitch_dynamics, <sensor>, ...
    estimate: float  # the fault's size in its own unit (NaN: none)
    onset_time: float  # [s] (NaN: none)
    confidence: float  # the deciding statistic over its threshold (>= 1 at ERROR)
    evidence: tuple[str, ...] = field(default_factory=tuple)


NONE = Diagnosis(OK, "none", math.nan, math.nan, 0.0)
# the sensor of each reading of advance() (None: the command)
_READINGS = ("rotor", "generator", "acc", None, "pitch")
# the KF's counters that are the diagnosis's too (its own: samples and the readings it refused)
KF_COUNTERS = tuple(c for c in COUNTERS if c not in ("samples", "rejected_inputs",
                                                      "missing_inputs"))  # fmt: skip


def alarm_of(d: Diagnosis) -> AlarmState:
    """The diagnosis as the alarm the node publishes on ``fdi/diagnosis`` (its key values:
    fault_type, estimate, onset_time, confidence, evidence)."""
    onset = d.onset_time if math.isfinite(d.onset_time) else None
    if d.level == OK:
        message = "no fault"
    else:
        size = f" {d.estimate:.3g}" if math.isfinite(d.estimate) else ""
        since = f" since {onset:.1f} s" if onset is not None else ""
        message = f"{d.fault_type}{size}{since} ({', '.join(d.evidence)})"
    details = (("confidence", f"{d.confidence:.3g}"), ("evidence", ", ".join(d.evidence)))
    return AlarmState(d.level, d.fault_type, d.estimate, onset, message, "diagnosis", details)


class Diagnoser:
    """The diagnosis as an estimator (:class:`~hawt_fdi_common.estimator.Estimator`): step
    :meth:`advance` once per sample with the stamp and the five readings (absolute, NaN:
    missing); :meth:`diagnose` gives the :class:`Diagnosis` itself."""

    kind = "diagnosis"
    output_keys = STATE_KEYS

    def __init__(self, cfg: dict[str, Any], settings: DiagnoserSettings | None = None) -> None:
        self.cfg, self.settings = cfg, settings or DiagnoserSettings()
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._init()

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> Diagnoser:
        """The diagnosis of a validated scenario (``estimators.diagnosis``)."""
        return cls(cfg, DiagnoserSettings.from_config(cfg))

    def reset(self) -> None:
        """Forget everything learned and latched (the counters stay)."""
        self._init()

    def advance(
        self,
        stamp_ns: int,
        rotor: float,
        generator: float,
        acc: float,
        command: float,
        pitch: float,
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """One sample: ([level, fault code, confidence], the alarm, True); the estimate and the
        onset are the alarm's."""
        d = self.diagnose(stamp_ns, rotor, generator, acc, command, pitch)
        if d is not self._shown:
            self._shown, self._alarm = d, alarm_of(d)
            conf = d.confidence if math.isfinite(d.confidence) else 0.0
            self._values = (float(d.level), float(FAULT_TYPES.index(d.fault_type)), conf)
        return self._values, self._alarm, True

    @property
    def guard(self) -> Any:
        """The guard that refuses the diagnosis's stamps: its KF's."""
        return self.kf.guard

    def step(self, sample: Any) -> Any:
        """:meth:`advance` wrapped into an :class:`~hawt_fdi_common.estimator.Output`."""
        return output_of(self, sample)

    def _init(self) -> None:
        from hawt_fdi_kf.estimator import KFEstimator

        cfg = self.cfg
        s = self.settings
        self.Ts = cfg["sample_time"]
        noise, em = cfg["noise"], cfg["estimator_model"]
        T = self.nominal_delay = model_delay(cfg)
        # the model actuator passes a step of its command (the delay line, the Pade block's
        # direct path): a gain fault then steps the pitch, and a step is no proof of the sensor
        self.passes_steps = em["actuator"] in ("pade", "transport")
        models = {"nominal": pitch_actuator(em["actuator"], T, self.Ts, em["wn"], em["zeta"])}
        models["delay"] = pitch_actuator(em["actuator"], T + s.delay_step, self.Ts, em["wn"],
                                         em["zeta"])  # fmt: skip
        for name, (wn, z) in DYNAMICS_FAULTS.items():
            models[name] = pitch_actuator("second_order", T, self.Ts, wn, z)
        sp, sg = noise["std_rotor_speed"], noise["std_generator_speed"]
        self.pitch = PitchChannel(models, s.pitch_window, noise["std_pitch_angle"] ** 2,
                                  s.memory, s.hp_tau)  # fmt: skip
        self.speed = SpeedChannel(s.speed_window, sp**2 + sg**2, s.memory)
        prior = {"rotor": sp, "generator": sg, "acc": noise["std_acceleration"],
                 "pitch": noise["std_pitch_angle"]}  # fmt: skip
        self.stuck = {k: StuckDetector(s.stuck_samples, 2 * v * v, s.memory)
                      for k, v in prior.items()}  # fmt: skip
        self.missing = dict.fromkeys(prior, 0)
        acc_var = noise["std_acceleration"] ** 2 / s.acc_block  # a white sensor's block mean
        self.acc_mean = MeanChannel(s.acc_block, s.acc_blocks, acc_var, s.memory / s.acc_block,
                                    s.acc_warmup)  # fmt: skip
        self.h_acc = chi2_threshold(s.mtbfa_hours, s.acc_block * self.Ts, s.acc_blocks)
        self.seen: set[str] = set()  # the sensors that have given a reading
        self.h = chi2_threshold(s.mtbfa_hours, self.Ts)
        self.h_cusum = cusum_threshold(s.mtbfa_hours, self.Ts)
        self.kf = KFEstimator.with_sigma(cfg)
        self._kf_base = {k: self.counters[k] for k in KF_COUNTERS}  # the KFs before a reset
        g = GuardSettings.from_config(cfg)
        speeds, pitches = (g.rotor_speed_min, g.rotor_speed_max), (g.pitch_min, g.pitch_max)
        self.bounds = (speeds, speeds, (-g.acc_max, g.acc_max), pitches, pitches)
        self._sigma = self.kf.output_keys.index("pitch_gain")
        self.latched: Diagnosis | None = None
        self.agree = ("", 0)  # which of g or 1 sigma-hat is nearer, for how many samples
        self.gain_onset: float | None = None  # when the pitch path's gain test first fired
        self.gain_quiet = 10**9  # samples since the gain test last fired
        self.structure_held = 0  # samples the structural CUSUM has been above its threshold
        self.last = NONE
        self._shown: Diagnosis | None = None
        self._alarm, self._values = alarm_of(NONE), (0.0, 0.0, 0.0)

    def _plausible(self, readings: tuple[float, ...]) -> list[float]:
        """The readings, those outside the guard's bounds NaN (counted: ``rejected_inputs``;
        NaN ones: ``missing_inputs``, but not a sensor that has never given a reading: absent,
        not missing)."""
        out = []
        c = self.counters
        for v, (lo, hi), name in zip(readings, self.bounds, _READINGS):
            if lo <= v <= hi:
                out.append(v)
                continue
            if v == v:
                c["rejected_inputs"] += 1
            elif name is None or name in self.seen:
                c["missing_inputs"] += 1
            out.append(math.nan)
        return out

    def diagnose(
        self,
        stamp_ns: int,
        rotor: float,
        generator: float,
        acc: float,
        command: float,
        pitch: float,
    ) -> Diagnosis:
        """The diagnosis after the sample at ``stamp_ns``."""
        c = self.counters
        c["samples"] += 1
        refused = c["rejected_inputs"]
        rotor, generator, acc, command, pitch = self._plausible(
            (rotor, generator, acc, command, pitch)
        )
        t = stamp_ns * 1e-9
        values, kf_alarm, _ = self.kf.advance(stamp_ns, rotor, acc, command)
        kc = self.kf.counters
        for key in KF_COUNTERS:
            c[key] = self._kf_base[key] + kc[key]
        kf_sigma = float(values[self._sigma])
        readings = {"rotor": rotor, "generator": generator, "acc": acc, "pitch": pitch}
        learn = self.last.level == OK and self.latched is None
        found = self._sensors(t, readings, learn)
        offset = self.acc_mean.step(acc, learn)
        if found is None and offset is not None and offset[0] > self.h_acc:
            span = self.settings.acc_block * max(1, offset[2]) * self.Ts  # the blocks out
            found = Diagnosis(ERROR, "accelerometer", offset[1], t - span, offset[0] / self.h_acc,
                              ("nodding acceleration's mean not zero",))  # fmt: skip
        speed = self.speed.step(rotor, generator, learn)
        verdict = self.pitch.step(command, pitch, learn, self.kf.theta_bar)
        if found is None and speed is not None and speed.stat > self.h:
            found = self._speed(t, speed.stat, speed.rotor_step, speed.generator_step,
                                speed.ratio)  # fmt: skip
        if found is None and verdict is not None and verdict.ready:
            found = self._pitch(t, verdict, kf_sigma)
        if found is None and (verdict is None or not verdict.ready or not math.isfinite(pitch)):
            found = self._kf_only(t, kf_alarm, kf_sigma)
        if found is None and c["rejected_inputs"] > refused:
            found = Diagnosis(WARN, "input_invalid", math.nan, math.nan, 0.0,
                              ("implausible reading",))  # fmt: skip
        if found is None:
            found = self._watch(kf_alarm)
        return self._latch(t, found)

    def _sensors(self, t: float, readings: dict[str, float], learn: bool) -> Diagnosis | None:
        """Rules 1 and 2: a reading that stops or sticks."""
        s, warn = self.settings, None
        for name, v in readings.items():
            if math.isfinite(v):
                self.seen.add(name)
            elif name not in self.seen:
                continue  # a sensor this turbine (or bag) does not have is not a failed one
            self.missing[name] = 0 if math.isfinite(v) else self.missing[name] + 1
            n = self.missing[name]
            if n >= s.dropout_samples:
                return Diagnosis(ERROR, SENSOR_OF[name], math.nan, t - n * self.Ts,
                                 n / s.dropout_samples, ("dropout",))  # fmt: skip
            if n:
                warn = Diagnosis(WARN, "input_invalid", math.nan, math.nan, 0.0,
                                 (f"{name} missing",))  # fmt: skip
            if self.stuck[name].step(v, learn):
                return Diagnosis(ERROR, SENSOR_OF[name], v, t - s.stuck_samples * self.Ts, 1.0,
                                 ("stuck",))  # fmt: skip
        return warn

    def _speed(self, t: float, stat: float, r_step: float, g_step: float, ratio: float
               ) -> Diagnosis:  # fmt: skip
        """Rule 3: which speed sensor stepped; the estimate is its reading over the other's."""
        conf = stat / self.h
        if r_step > 3.0 * g_step and r_step > 5.0:
            return Diagnosis(ERROR, "rotor_speed_sensor", ratio, t, conf,
                             ("speed mismatch", "rotor step"))  # fmt: skip
        if g_step > 3.0 * r_step and g_step > 5.0:
            return Diagnosis(ERROR, "generator_speed_sensor", 1.0 / ratio, t, conf,
                             ("speed mismatch", "generator step"))  # fmt: skip
        return Diagnosis(WARN, "rotor_speed_sensor", ratio, t, conf,
                         ("speed mismatch", "rotor or generator: no step"))  # fmt: skip

    def _pitch(self, t: float, v: PitchVerdict, kf_sigma: float) -> Diagnosis | None:
        """Rule 4: a step of the pitch reading (the sensor's), the pitch path's structure, then
        its gain, the KF deciding whose gain."""
        h = self.h
        st = self.settings
        # what a gain (in [0, 2]) or delay change (by delay_step: up to twice the pitch's
        # change over it) of an actuator model that passes steps could make jump
        could = v.deviation + 2.0 * v.rate * st.delay_step / self.Ts if self.passes_steps else 0.0
        limit = st.step_sigmas + could
        if v.step > limit:  # a jump that no change of the actuator makes
            conf = v.step / limit
            return Diagnosis(ERROR, "pitch_sensor", v.absolute_ratio, t, conf,
                             ("pitch reading stepped",))  # fmt: skip
        if v.gain_stat > h:
            self.gain_quiet = 0
        else:
            self.gain_quiet += 1
        pending = self.gain_onset is not None or self.gain_quiet * self.Ts < st.gain_clear
        # a structure at unit gain explains the window better than any gain of the nominal
        explained = v.unit_structure_stat > h and v.unit_structure == v.structure
        structural = (abs(v.gain - 1.0) < st.structure_gain_band and not pending) or explained
        above = v.structure != "nominal" and structural and v.structure_stat > self.h_cusum
        self.structure_held = self.structure_held + 1 if above else 0
        if above and self.structure_held * self.Ts >= st.structure_hold:
            kind = "pitch_delay" if v.structure == "delay" else "pitch_dynamics"
            est = self.nominal_delay + self.settings.delay_step if kind == "pitch_delay" else 1.0
            return Diagnosis(ERROR, kind, est, t, v.structure_stat / self.h_cusum,
                             ("pitch residual cusum", v.structure))  # fmt: skip
        if explained:  # a structure, not yet held: suspected
            kind = "pitch_delay" if v.structure == "delay" else "pitch_dynamics"
            return Diagnosis(WARN, kind, math.nan, t, v.unit_structure_stat / h,
                             ("pitch residual: structure at unit gain", v.structure))  # fmt: skip
        if v.gain_stat <= h:
            if self.gain_quiet * self.Ts >= self.settings.gain_clear:
                self.gain_onset = None
            return None
        if self.gain_onset is None:
            self.gain_onset = t
            self.pitch.reset_structures()
        g, f = v.gain, self.settings.agree_factor
        d_g, d_1 = abs(kf_sigma - g), abs(kf_sigma - 1.0)
        side = "g" if f * d_g < d_1 else "1" if f * d_1 < d_g else ""
        self.agree = (side, self.agree[1] + 1) if side and side == self.agree[0] else (side, 1)
        ev = ("pitch residual gain", f"kf sigma {kf_sigma:.2f}")
        lasted = t - self.gain_onset >= self.settings.gain_hold  # longer than a transient
        if side == "g" and self.agree[1] >= self.settings.agree_samples and lasted:
            return Diagnosis(ERROR, "pitch_gain", g, self.gain_onset, v.gain_stat / h,
                             (*ev, "kf agrees"))  # fmt: skip
        waited = t - self.gain_onset >= self.settings.sensor_wait
        if side == "1" and self.agree[1] >= self.settings.agree_samples and waited:
            return Diagnosis(ERROR, "pitch_sensor", v.absolute_ratio, self.gain_onset,
                             v.gain_stat / h, (*ev, "kf sees 1"))  # fmt: skip
        return Diagnosis(WARN, "pitch_gain", g, self.gain_onset, v.gain_stat / h,
                         (*ev, "kf undecided"))  # fmt: skip

    def _kf_only(self, t: float, alarm: Any, kf_sigma: float) -> Diagnosis | None:
        """Rule 5: no pitch sensor: the KF's ERROR is a pitch gain fault. With a pitch sensor
        whose channel is still learning, only a suspicion (WARN): the pitch path will confirm
        it or not once it can, and the KF alone has false alarms of its own."""
        if alarm.level >= ERROR and alarm.fault_type == "pitch_gain":
            if "pitch" in self.seen:
                return Diagnosis(WARN, "pitch_gain", kf_sigma, t, 1.0, ("kf", "pitch learning"))
            return Diagnosis(ERROR, "pitch_gain", kf_sigma, t, 1.0, ("kf",))
        return None

    def _watch(self, alarm: Any) -> Diagnosis:
        """Nothing found: WARN when the KF cannot see, else OK."""
        if alarm.level >= WARN and alarm.fault_type in ("not_observable", "input_invalid"):
            return Diagnosis(WARN, alarm.fault_type, math.nan, math.nan, 0.0, ("kf",))
        if alarm.level >= WARN and alarm.fault_type == "estimator_reset":  # it cannot see yet
            return Diagnosis(WARN, "not_observable", math.nan, math.nan, 0.0, ("kf reset",))
        return NONE

    def _latch(self, t: float, found: Diagnosis) -> Diagnosis:
        """ERROR latches (its estimate follows later evidence of the same fault)."""
        if self.latched is not None:
            if found.fault_type == self.latched.fault_type and math.isfinite(found.estimate):
                self.latched = Diagnosis(ERROR, self.latched.fault_type, found.estimate,
                                         self.latched.onset_time, self.latched.confidence,
                                         self.latched.evidence)  # fmt: skip
            self.last = self.latched
            return self.latched
        if found.level == ERROR:
            self.latched = found
        self.last = found
        return found
