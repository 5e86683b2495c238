"""IMM fault estimator for the pitch actuator gain or delay: samples in, estimates and alarm out.

``IMMEstimator.from_config(cfg, "gain" | "delay")`` builds the model bank (:mod:`.banks`) and the
IMM (:mod:`.imm`); :meth:`IMMEstimator.step` takes one :class:`Sample` (absolute values, NaN =
missing) and returns an :class:`Output` with

* ``p_<j>``: mode probabilities (names in :attr:`IMMEstimator.mode_names`),
* ``pitch_gain`` = sum_j mu_j sigma_j (7.9) or ``pitch_delay`` = sum_j mu_j T_j,
* ``wind_speed``: absolute rotor-effective wind estimate [m/s],
* ``most_likely``: index of the most probable mode (as a float).

Detection, ``detector``:

* ``probability`` (:class:`HoldHysteresis`, section 7.3): the probability of the faulty modes
  together, 1 - mu_nominal (for two modes: the faulty mode's probability), above
  ``probability.raise`` -> WARN, held ``probability.hold`` seconds -> ERROR; cleared when it stays
  below ``probability.clear`` for ``probability.clear_hold`` seconds (default: ``hold``). The
  alarm names the most probable faulty mode.
* ``cusum`` (:class:`~hawt_fdi_imm.cusum.ModeCusum`): a CUSUM of each faulty mode's
  log-likelihood ratio against the nominal mode, threshold ``cusum.h``; same clearing. The alarm
  names the mode of the largest CUSUM and gives its parameter value as the estimate.

Timing: sample k carries y(k) and the command u(k); one cycle predicts with u(k-1) and updates
with y(k) and the D-term D u(k). Missing samples (a stamp gap) become prediction-only cycles with
the last command held; a gap of more than ``MAX_GAP_SAMPLES`` re-initializes the filter bank and
the detectors through the guard (:meth:`IMMEstimator._reinitialise`: counted in ``resets``, the
alarm says ``estimator_reset`` while the bank re-converges). Outputs are never NaN.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg
from hawt_common.config import defaults
from hawt_fdi_common.alarm import ERROR, OK, AlarmState
from hawt_fdi_common.estimator import COUNTERS, Output, Sample, output_of
from hawt_fdi_common.guard import Guard, GuardSettings
from hawt_fdi_common.hysteresis import HoldHysteresis
from hawt_fdi_common.schema import ADAPTIVE
from hawt_fdi_kf.schedule import OperatingPoint, Schedule, ScheduledState, shift

from hawt_fdi_imm.banks import ModelBank, build_bank
from hawt_fdi_imm.cusum import AdaptiveModeCusum, ModeCusum
from hawt_fdi_imm.imm import IMM, IMMError, check_probability, stacked_models

__all__ = ["IMMEstimator", "Output", "Sample", "initial_covariance"]

DETECTORS = ("probability", "cusum", "adaptive")

_isfinite = math.isfinite
MAX_GAP_SAMPLES = 50  # longer stamp gaps re-initialize the filters [samples]


def initial_covariance(model: Any) -> np.ndarray:
    """Steady-state prior covariance of the nominal model (DARE), or a diagonal fallback."""
    n = model.A.shape[0]
    try:
        P = scipy.linalg.solve_discrete_are(
            model.A.T, model.C.T, model.Q + 1e-12 * np.eye(n), model.R
        )
        P = 0.5 * (P + P.T)
        if np.all(np.isfinite(P)) and np.min(np.linalg.eigvalsh(P)) > -1e-9 * max(
            1.0, np.abs(P).max()
        ):
            return P + 1e-12 * np.eye(n)
    except (np.linalg.LinAlgError, ValueError):
        pass
    P = 1e-6 * np.eye(n)
    P[n - 1, n - 1] = 1.0
    return P


class IMMEstimator:
    """The IMM over a gain or delay bank, with detection and counters (the Estimator protocol)."""

    def __init__(
        self,
        bank: ModelBank,
        *,
        pi11: float,
        transition: Any,
        prob_floor: float,
        threshold_raise: float,
        threshold_clear: float,
        hold: float,
        clear_hold: float | None,
        Ts: float,
        theta_bar: float,
        Omega_bar: float,
        V_w_bar: float,
        detector: str,
        cusum_h: float,
        cusum_warmup: float,
        guard: GuardSettings | None = None,
        adaptive: dict | None = None,
        likelihood: str = "norm",
        schedule: Schedule | None = None,
    ) -> None:
        self.bank = bank
        self.schedule = schedule
        self._detection(threshold_raise, threshold_clear, hold, clear_hold, Ts)
        self.theta_bar, self.Omega_bar, self.V_w_bar = map(float, (theta_bar, Omega_bar, V_w_bar))
        self.values = np.array(bank.values)
        self._value_list = [float(v) for v in self.values]
        self.nominal = bank.nominal
        nom = bank.models[bank.nominal]
        self.imm = self._make_imm(pi11, transition, prob_floor, likelihood)
        self.wind_index = nom.wind_index
        self.m = nom.C.shape[0]
        # rows of y whose D-term involves the command (masked when the command is missing)
        self._d_rows = np.any(np.abs(np.stack([m.D[:, 0] for m in bank.models])) > 0.0, axis=0)
        self._cusum_args = (cusum_h, cusum_warmup)
        self._adaptive = adaptive if adaptive is not None else defaults(ADAPTIVE)
        self._detector_rule(detector, cusum_h, cusum_warmup)
        self.output_keys = (
            *(f"p_{j}" for j in range(bank.n_modes)),
            self.estimate_key,
            "wind_speed",
            "most_likely",
        )
        self._dt_ns = int(round(self.Ts * 1e9))  # the stamp step of consecutive samples
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._y, self._valid = np.empty(self.m), np.ones(self.m, dtype=bool)
        self._u_prev, self._u = np.zeros(1), np.zeros(1)
        self._messages: dict[tuple[int, int], str] = {}
        used = (True, self.m > 1, True)  # (rotor speed, acceleration, command)
        self.guard = None if guard is None else Guard(guard, self.counters, self.detector_name,
                                                      used)  # fmt: skip
        self._gates: list[float] | None = None  # the guard's gates imm.gates holds (None: inf)
        self._start = (bank, self.theta_bar, self.V_w_bar)
        self.operating = None if schedule is None else ScheduledState(schedule, self.V_w_bar)
        self.reset()

    def _make_imm(self, pi11: float, transition: Any, prob_floor: float, likelihood: str) -> IMM:
        """The IMM of the bank, started in the nominal mode (as the thesis) with the nominal
        model's initial covariance."""
        bank = self.bank
        self._mu0 = np.full(bank.n_modes, prob_floor)
        self._mu0[bank.nominal] = 1.0 - prob_floor * (bank.n_modes - 1)
        self._P0 = initial_covariance(bank.models[bank.nominal])
        return IMM(
            bank.models,
            pi11=pi11,
            transition=transition,
            mu0=self._mu0,
            P0=self._P0,
            prob_floor=prob_floor,
            likelihood=likelihood,
        )

    def _detection(
        self,
        threshold_raise: float,
        threshold_clear: float,
        hold: float,
        clear_hold: float | None,
        Ts: float,
    ) -> None:
        """Check and keep the probability rule's thresholds and hold times."""
        self.threshold_raise = check_probability("threshold_raise", threshold_raise)
        self.threshold_clear = check_probability("threshold_clear", threshold_clear)
        if self.threshold_clear > self.threshold_raise:
            raise IMMError(
                f"threshold_clear ({threshold_clear}) must not exceed "
                f"threshold_raise ({threshold_raise})"
            )
        hold = float(hold)
        if not (hold >= 0.0 and math.isfinite(hold)):
            raise IMMError(f"hold: expected a non-negative number of seconds, found {hold!r}")
        self.hold = hold
        self.clear_hold = hold if clear_hold is None else float(clear_hold)
        self.Ts = float(Ts)

    def _detector_rule(self, detector: str, cusum_h: float, cusum_warmup: float) -> None:
        """The probability rule and, for ``detector == 'cusum'`` or ``'adaptive'``, the
        likelihood-ratio CUSUM (fixed or online threshold)."""
        if detector not in DETECTORS:
            raise IMMError(f"detector: expected one of {list(DETECTORS)}, found {detector!r}")
        self.detector_kind = detector
        self.detector = HoldHysteresis(self.hold, self.clear_hold)
        self._cusum = None
        if detector == "adaptive":
            self._cusum = AdaptiveModeCusum(
                self.bank.n_modes,
                self.nominal,
                Ts=self.Ts,
                warmup_s=cusum_warmup,
                threshold_clear=self.threshold_clear,
                clear_hold_s=self.clear_hold,
                adaptive=self._adaptive,
            )
        if detector == "cusum":
            self._cusum = ModeCusum(
                self.bank.n_modes,
                self.nominal,
                cusum_h,
                cusum_warmup,
                self.threshold_clear,
                self.clear_hold,
            )
        self._faulty_list = [j for j in range(self.bank.n_modes) if j != self.nominal]
        self._detector_name = self.detector_name

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, cfg: dict[str, Any], kind: str) -> IMMEstimator:
        """The estimator of the bank ``kind`` ('gain' | 'delay') from a validated scenario."""
        if kind not in ("gain", "delay"):
            raise IMMError(f"IMM kind: expected 'gain' or 'delay', found {kind!r}")
        e = cfg["estimators"][f"imm_{kind}"]
        t = cfg["turbine"]
        keys = ("pi11", "transition", "prob_floor", "detector", "adaptive", "likelihood")
        p, c = e["probability"], e["cusum"]
        bank, op, schedule = None, (t["theta_p"], t["V_w"]), None
        if cfg["estimator_model"]["schedule"] == "operating_point":
            schedule = Schedule(cfg, lambda params: build_bank(cfg, kind, params=params))
            start = schedule.point(schedule.index(t["V_w"]))
            bank, op = start.model, (start.theta, start.V)
        return cls(
            bank or build_bank(cfg, kind),
            **{k: e[k] for k in keys},
            threshold_raise=p["raise"],
            threshold_clear=p["clear"],
            hold=p["hold"],
            clear_hold=p["clear_hold"],
            cusum_h=c["h"],
            cusum_warmup=c["warmup"],
            Ts=cfg["sample_time"],
            theta_bar=op[0],
            Omega_bar=t["Omega_r"],
            V_w_bar=op[1],
            guard=GuardSettings.from_config(cfg),
            schedule=schedule,
        )

    # ------------------------------------------------------------------ properties
    @property
    def kind(self) -> str:
        """The estimator kind, 'imm_gain' or 'imm_delay'."""
        return f"imm_{self.bank.kind}"

    @property
    def fault_type(self) -> str:
        """'pitch_gain' or 'pitch_delay'."""
        return self.bank.fault_type

    @property
    def estimate_key(self) -> str:
        """The output key of the combined estimate (7.9): the fault type."""
        return self.bank.fault_type

    @property
    def detector_name(self) -> str:
        """The detector named in the alarms, e.g. 'imm_gain' or 'imm_gain_cusum'."""
        return self.kind + ("" if self.detector_kind == "probability" else f"_{self.detector_kind}")

    @property
    def mode_names(self) -> tuple[str, ...]:
        """The names of the modes, e.g. ('sigma=1', 'sigma=0.667')."""
        return self.bank.names

    @property
    def last_probabilities(self) -> np.ndarray:
        """A copy of the current mode probabilities."""
        return self.imm.mu.copy()

    @property
    def alarm(self) -> AlarmState:
        """The alarm of the last sample."""
        return self._alarm

    def reset(self) -> None:
        """Re-initialise the filter bank and the detectors (new ones: an adaptive CUSUM
        forgets what it learnt, the estimator may be re-used on another turbine's data)."""
        if self.operating is not None:
            self._use(self.operating.reset(self._start[2]))
        self.imm.reset(self._mu0, None, self._P0)
        self._detector_rule(self.detector_kind, *self._cusum_args)
        self.alarm_mode: int | None = None  # the mode the current alarm names (None: no alarm)
        self._started = False
        self._last_stamp: int | None = None
        self._u_last = 0.0
        self._values = self._initial_values()
        self._alarm = self._detector_alarm = AlarmState(detector=self.detector_name)
        if self.guard is not None:
            self.guard.reset()

    def _reinitialise(self, t: float) -> None:
        """A health re-initialisation: the bank from its prior, the detectors from zero (the
        CUSUM with the short warm-up of ``guard.reset_warmup``, so a standing fault is re-raised
        within seconds; the adaptive one keeps the fault-free model it learnt: re-learning it
        from the prior after every gap made the false-alarm rate the prior's)."""
        self.counters["resets"] += 1
        if self.operating is not None:
            self._use(self.operating.reset(self._start[2]))
        self.imm.reset(self._mu0, None, self._P0)
        self.detector.reset()
        if self._cusum is not None:
            self._cusum.restart(self.guard.settings.reset_warmup if self.guard is not None else 0.0)
        self._started = False
        self._last_stamp = None
        self._gates = None  # no gate while re-converging (guard.reinitialised), from now on
        self.imm.gates[:] = math.inf
        if self.guard is not None:
            self.guard.reinitialised(t)

    # ------------------------------------------------------------------ per sample
    def _initial_values(self) -> tuple[float, ...]:
        mu = self._mu0
        return (*(float(p) for p in mu), float(mu @ self.values), self.V_w_bar, float(self.nominal))

    def step(self, sample: Sample) -> Output:
        """One sample in, one :class:`Output` out (the node's entry; :meth:`advance` works)."""
        return output_of(self, sample)

    def advance(
        self, stamp: int, rotor_speed: float, acc_nodding: float, pitch_command: float
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """:meth:`step` without the wrappers: (the values in :attr:`output_keys` order, the alarm,
        whether the update ran). Bag replay calls it directly, the node through :meth:`step`."""
        c = self.counters
        c["samples"] += 1
        stamp = int(stamp)
        guard = self.guard
        bad = 0
        if guard is not None:
            admitted = guard.admit_stamp(stamp)
            if admitted == 0:
                c["skipped_updates"] += 1
                self._alarm = guard.rejected_alarm(self._alarm)
                return self._values, self._alarm, False
            if admitted == 2:
                self._reinitialise(stamp * 1e-9)
            gates = guard.active_gates
            if gates is not self._gates:  # (the guard's list is new whenever it changes)
                self._gates = gates
                self.imm.gates[:] = math.inf if gates is None else gates[: self.m + 1]
            rotor_speed, acc_nodding, pitch_command, bad = guard.clean(
                rotor_speed, acc_nodding, pitch_command
            )
        gap = self._gap(stamp)
        if gap == 0:
            c["stale_samples"] += 1
            c["skipped_updates"] += 1
            return self._values, self._alarm, False
        u = self._measurement(rotor_speed, acc_nodding, pitch_command)
        gated_before = self.imm.counters["gated"]
        seeing = guard is None or guard.observe_pitch(stamp * 1e-9, pitch_command)
        mu_before = None if seeing else self.imm.mu.copy()
        updated = self._filter(gap, u)
        if mu_before is not None:  # an open pitch loop: the modes learn nothing (Guard)
            self.imm.mu[:] = mu_before
        gated = self.imm.counters["gated"] != gated_before
        if guard is not None and (updated or gated):  # the gate's level, and its lifting
            guard.observe_nis(stamp * 1e-9, self.imm.last_nis, self.imm.last_rows, gated)
        c["updates" if updated else "skipped_updates"] += 1
        non_finite = c["non_finite_outputs"]
        values = self._outputs()
        t = stamp * 1e-9
        if seeing:
            alarm = self._detector_alarm = self._detect(t, values[:-3], values[-3], updated)
        else:
            alarm = self._detector_alarm
        if guard is not None:
            c["gated"] += gated
            diverged = c["non_finite_outputs"] != non_finite or guard.out_of_bounds(values[-2])
            if bad or gated or diverged or not guard.quiet:
                alarm, reset = guard.verdict(t, alarm, bad > 0, gated, diverged)
                if reset:
                    self._reinitialise(t)
                    self._values = self._initial_values()
        self._alarm = alarm
        if self.operating is not None:
            self._reschedule(values[-2])
        return values, alarm, updated

    def _reschedule(self, wind: float) -> None:
        """Follow the operating point (:mod:`hawt_fdi_kf.schedule`): a new grid point shifts
        every mode's state and the held command, and brings its bank in."""
        old = self.operating.current
        new = self.operating.observe(wind)
        if new is None:
            return
        for j, model in enumerate(new.model.models):
            du = shift(self.imm.X[j], old, new, model, 1.0)
        shift(self.imm.x, old, new, new.model.models[self.nominal], 1.0)
        self._u_last += du
        self._use(new)

    def _use(self, op: OperatingPoint) -> None:
        """Run about operating point ``op``: its bank's matrices into the IMM (in place), its
        trim and wind."""
        st = stacked_models(op.model.models)
        for arr, key in zip(self.imm.model[1:5], ("A", "B", "C", "D")):
            arr[:] = st[key]
        self.bank, self.theta_bar, self.V_w_bar = op.model, op.theta, op.V

    def _gap(self, stamp: int) -> int:
        """Samples since the last one (0: stale or repeated stamp); a long gap resets the bank."""
        last = self._last_stamp
        if last is not None and stamp <= last:
            return 0
        self._last_stamp = stamp
        if last is None or stamp - last == self._dt_ns:
            return 1
        gap = max(1, int(round((stamp - last) * 1e-9 / self.Ts)))
        if gap > MAX_GAP_SAMPLES:  # the guard's re-initialisation: estimator_reset on the alarm
            self._reinitialise(stamp * 1e-9)
            self._last_stamp = stamp
            return 1
        return gap

    def _measurement(self, rotor_speed: float, acc_nodding: float, pitch_command: float) -> float:
        """Deviations from the operating point into y and its valid rows; the command u(k) (the
        last valid one, and the D-term rows masked, when it is missing)."""
        u = float(pitch_command) - self.theta_bar
        self._y[0] = float(rotor_speed) - self.Omega_bar
        if self.m > 1:
            self._y[1] = float(acc_nodding)  # the operating-point acceleration is zero
        np.isfinite(self._y, out=self._valid)
        held = not _isfinite(u)
        if held:
            self.counters["command_held"] += 1
            self._valid &= ~self._d_rows
        self.counters["rows_skipped"] += self.m - int(np.count_nonzero(self._valid))
        return self._u_last if held else u

    def _filter(self, gap: int, u: float) -> bool:
        """The IMM cycles of this sample: ``gap - 1`` predictions for the missing samples (command
        held), then one cycle (the first sample: an update only). Whether the update ran."""
        imm, c = self.imm, self.counters
        before = imm.counters["updates"]
        self._u[0] = u
        if self._started:
            self._u_prev[0] = self._u_last
            for _ in range(gap - 1):
                imm.predict(self._u_prev)
                c["gap_predictions"] += 1
            imm.step(self._u_prev, self._y, self._u, self._valid)
        else:
            imm.update(self._y, self._u, self._valid)
        self._started = True
        self._u_last = u
        return imm.counters["updates"] != before

    def _outputs(self) -> tuple[float, ...]:
        """Probabilities, the combined estimate (7.9), wind speed and most likely mode; a non-finite
        value keeps its last finite one (counted)."""
        mu = self.imm.mu.tolist()
        estimate = sum(p * v for p, v in zip(mu, self._value_list))
        wind = self.V_w_bar + float(self.imm.x[self.wind_index])
        values = (*mu, estimate, wind, float(mu.index(max(mu))))
        if not _isfinite(sum(mu) + estimate + wind):
            self.counters["non_finite_outputs"] += 1
            values = tuple(v if _isfinite(v) else old for v, old in zip(values, self._values))
        self._values = values
        return values

    def _detect(self, t: float, mu: Any, estimate: float, updated: bool) -> AlarmState:
        """The alarm of this sample (probability rule or CUSUM, see the module docstring)."""
        p_fault = 1.0 - mu[self.nominal]
        cusum = self._cusum
        if cusum is None:
            level = self.detector.update(
                t, p_fault > self.threshold_raise, p_fault < self.threshold_clear
            )
        else:
            ll = self.imm.log_likelihood.tolist() if updated else None
            level = cusum.update(
                t, ll if ll is None or _isfinite(ll[self.nominal]) else None, p_fault
            )
        if level == OK:
            self.alarm_mode = None
            return AlarmState(OK, "none", estimate, None, "no fault", self._detector_name)
        if cusum is None:
            j, onset = max(self._faulty_list, key=mu.__getitem__), self.detector.onset_time
        else:  # the hypothesis that won identifies the fault
            j, onset, estimate = cusum.mode, cusum.onset_time, self._value_list[cusum.mode]
        self.alarm_mode = j
        return AlarmState(
            level, self.fault_type, estimate, onset, self._message(level, j), self._detector_name
        )

    def _message(self, level: int, j: int) -> str:
        """The alarm text for ``level`` naming mode ``j`` (cached)."""
        msg = self._messages.get((level, j))
        if msg is None:  # the identified estimate is in the key-values
            state = "detected" if level == ERROR else "suspected"
            if self._cusum is None:
                how = "most likely"
            elif level == ERROR:
                how = f"(likelihood-ratio CUSUM > {self._cusum.h:g})"
            else:
                how = "(likelihood-ratio CUSUM)"
            msg = f"{self.fault_type} fault {state}: mode {self.mode_names[j]} {how}"
            self._messages[(level, j)] = msg
        return msg
