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
  ``threshold_raise`` -> WARN, held ``hold`` seconds -> ERROR; cleared when it stays below
  ``threshold_clear`` for ``clear_hold`` seconds (default: ``hold``). The alarm names the most
  probable faulty mode.
* ``cusum`` (:class:`~hawt_fdi_imm.cusum.ModeCusum`): a CUSUM of each faulty mode's
  log-likelihood ratio against the nominal mode, threshold ``cusum_h``; same clearing. The alarm
  names the mode of the largest CUSUM and gives its parameter value as the estimate.

Timing: sample k carries y(k) and the command u(k); one cycle predicts with u(k-1) and updates
with y(k) and the D-term D u(k). Missing samples (a stamp gap) become prediction-only cycles with
the last command held; a long gap re-initializes the filter bank. Outputs are never NaN.
"""

from __future__ import annotations

import math
from operator import mul
from typing import Any

import numpy as np
import scipy.linalg
from hawt_fdi_common.alarm import ERROR, OK, AlarmState
from hawt_fdi_common.detectors import HoldHysteresis
from hawt_fdi_common.estimator import Output, Sample

from hawt_fdi_imm.banks import ModelBank, build_bank
from hawt_fdi_imm.cusum import ModeCusum
from hawt_fdi_imm.imm import IMM, IMMError, check_probability

__all__ = ["IMMEstimator", "Output", "Sample", "initial_covariance"]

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
    """The IMM over a gain or delay bank, with detection and counters."""

    def __init__(
        self,
        bank: ModelBank,
        *,
        pi11: float,
        transition: Any = None,
        prob_floor: float = 1e-6,
        threshold_raise: float = 0.9,
        threshold_clear: float = 0.5,
        hold: float = 0.5,
        clear_hold: float | None = None,
        Ts: float = 0.1,
        theta_bar: float = 0.0,
        Omega_bar: float = 0.0,
        V_w_bar: float = 0.0,
        detector: str = "probability",
        cusum_h: float = 2.5,
        cusum_warmup: float = 30.0,
    ) -> None:
        self.bank = bank
        self.threshold_raise = check_probability("threshold_raise", threshold_raise)
        self.threshold_clear = check_probability("threshold_clear", threshold_clear)
        if self.threshold_clear > self.threshold_raise:
            raise IMMError(
                f"threshold_clear ({threshold_clear}) must not exceed threshold_raise ({threshold_raise})"
            )
        hold = float(hold)
        if not (hold >= 0.0 and math.isfinite(hold)):
            raise IMMError(f"hold: expected a non-negative number of seconds, found {hold!r}")
        self.hold = hold
        self.clear_hold = hold if clear_hold is None else float(clear_hold)
        self.Ts = float(Ts)
        self.theta_bar, self.Omega_bar, self.V_w_bar = (
            float(theta_bar),
            float(Omega_bar),
            float(V_w_bar),
        )
        self.values = np.array(bank.values)
        self.nominal = bank.nominal
        nom = bank.models[bank.nominal]
        self._mu0 = np.full(bank.n_modes, prob_floor)
        self._mu0[bank.nominal] = 1.0 - prob_floor * (
            bank.n_modes - 1
        )  # thesis: start in the nominal mode
        self._P0 = initial_covariance(nom)
        self.imm = IMM(
            bank.models,
            pi11=pi11,
            transition=transition,
            mu0=self._mu0,
            P0=self._P0,
            prob_floor=prob_floor,
        )
        self.wind_index = nom.wind_index
        # rows of y whose D-term involves the command (masked when the command is missing)
        self._d_rows = np.any(np.abs(np.stack([m.D[:, 0] for m in bank.models])) > 0.0, axis=0)
        self.m = nom.C.shape[0]
        self._meas = nom.C.shape[0]
        self.detector = HoldHysteresis(self.hold, self.clear_hold)
        if detector not in ("probability", "cusum"):
            raise IMMError(f"detector: expected 'probability' or 'cusum', found {detector!r}")
        self.detector_kind = detector
        self._cusum = (
            ModeCusum(
                bank.n_modes,
                bank.nominal,
                cusum_h,
                cusum_warmup,
                self.threshold_clear,
                self.clear_hold,
            )
            if detector == "cusum"
            else None
        )
        self._faulty = np.array([j for j in range(bank.n_modes) if j != bank.nominal])
        self._faulty_list = self._faulty.tolist()
        self.output_keys = (
            *(f"p_{j}" for j in range(bank.n_modes)),
            self.estimate_key,
            "wind_speed",
            "most_likely",
        )
        self._mode_range = range(bank.n_modes)
        self._two_modes = bank.n_modes == 2
        self._dt_ns = int(round(self.Ts * 1e9))  # the stamp step of consecutive samples
        self._value_list = [float(v) for v in self.values]
        self._detector_name = self.detector_name
        self._messages: dict[tuple[int, int], str] = {}
        self.alarm_mode: int | None = None  # the mode the current alarm names (None: no alarm)
        self.counters = {
            "samples": 0,
            "updates": 0,
            "skipped_updates": 0,
            "rows_skipped": 0,
            "missing_command": 0,
            "stale_samples": 0,
            "gap_predictions": 0,
            "resets": 0,
            "non_finite_outputs": 0,
        }
        self._y = np.empty(self.m)
        self._valid = np.ones(self.m, dtype=bool)
        self._last_stamp: int | None = None
        self._u_last = 0.0
        self._started = False
        self._values = self._initial_values()
        self._alarm = AlarmState(detector=self.detector_name)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, cfg: dict[str, Any], kind: str) -> IMMEstimator:
        if kind not in ("gain", "delay"):
            raise IMMError(f"IMM kind: expected 'gain' or 'delay', found {kind!r}")
        e = cfg["estimators"][f"imm_{kind}"]
        t = cfg["turbine"]
        return cls(
            build_bank(cfg, kind),
            pi11=e["pi11"],
            transition=e.get("transition"),
            prob_floor=e.get("prob_floor", 1e-6),
            threshold_raise=e.get("threshold_raise", 0.9),
            threshold_clear=e.get("threshold_clear", 0.5),
            hold=e.get("hold", 0.5),
            clear_hold=e.get("clear_hold"),
            Ts=cfg["sample_time"],
            theta_bar=t["theta_p"],
            Omega_bar=t["Omega_r"],
            V_w_bar=t["V_w"],
            detector=e.get("detector", "probability"),
            cusum_h=e.get("cusum_h", 2.5),
            cusum_warmup=e.get("cusum_warmup", 30.0),
        )

    # ------------------------------------------------------------------ properties
    @property
    def kind(self) -> str:
        return self.bank.kind

    @property
    def fault_type(self) -> str:
        return self.bank.fault_type

    @property
    def estimate_key(self) -> str:
        return self.bank.fault_type  # 'pitch_gain' | 'pitch_delay'

    @property
    def detector_name(self) -> str:
        return f"imm_{self.bank.kind}" + ("_cusum" if self.detector_kind == "cusum" else "")

    @property
    def mode_names(self) -> tuple[str, ...]:
        return self.bank.names

    @property
    def last_probabilities(self) -> np.ndarray:
        return self.imm.mu.copy()

    @property
    def alarm(self) -> AlarmState:
        return self._alarm

    def reset(self) -> None:
        self.imm.reset(self._mu0, None, self._P0)
        self.detector.reset()
        if self._cusum is not None:
            self._cusum.reset()
        self.alarm_mode = None
        self._started = False
        self._last_stamp = None
        self._u_last = 0.0
        self._values = self._initial_values()
        self._alarm = AlarmState(detector=self.detector_name)

    # ------------------------------------------------------------------ per sample
    def _initial_values(self) -> tuple[float, ...]:
        mu = self._mu0
        return (*(float(p) for p in mu), float(mu @ self.values), self.V_w_bar, float(self.nominal))

    def step(self, sample: Sample) -> Output:
        """One sample in, one :class:`Output` out (the node's entry; :meth:`advance` does the work)."""
        values, alarm, updated = self.advance(*sample)
        return Output(int(sample.stamp_ns), dict(zip(self.output_keys, values)), alarm, updated)

    def advance(
        self, stamp: int, rotor_speed: float, acc_nodding: float, pitch_command: float
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """:meth:`step` without the wrappers: (the values in :attr:`output_keys` order, the alarm,
        whether the update ran). Bag replay calls it directly, the node through :meth:`step`."""
        c = self.counters
        c["samples"] += 1
        stamp = int(stamp)
        imm = self.imm
        last = self._last_stamp
        if last is not None and stamp <= last:
            c["stale_samples"] += 1
            c["skipped_updates"] += 1
            return self._values, self._alarm, False
        gap = 1
        if (
            last is not None and stamp - last != self._dt_ns
        ):  # not the next sample: count the missing ones
            gap = max(1, int(round((stamp - last) * 1e-9 / self.Ts)))
            if gap > MAX_GAP_SAMPLES:
                c["resets"] += 1
                imm.reset(self._mu0, None, self._P0)
                if self._cusum is not None:
                    self._cusum.reset()  # with a new warm-up
                self._started = False
                gap = 1
        self._last_stamp = stamp

        u = float(pitch_command) - self.theta_bar
        y0 = float(rotor_speed) - self.Omega_bar
        y = (
            (y0, float(acc_nodding)) if self.m > 1 else (y0,)
        )  # the operating-point acceleration is zero
        u_ok = _isfinite(u)
        fast = u_ok and _isfinite(sum(y))  # the common case: every row valid (fused fast path)
        before = imm.counters["probability_update_skipped"]
        if self._started:
            u_last = self._u_last
            for _ in range(gap - 1):  # missing samples: predictions only, command held
                imm.predict(u_last)
                c["gap_predictions"] += 1
            if fast:
                imm.cycle(u_last, y, u)
            else:
                imm.predict(u_last)
        elif fast:
            imm.update_full(y, u)
        self._started = True
        if fast:
            updated = imm.counters["probability_update_skipped"] == before
        else:
            valid = self._valid
            yv = self._y
            yv[:] = y
            np.isfinite(yv, out=valid)
            if not u_ok:
                c["missing_command"] += 1
                valid &= ~self._d_rows
            nvalid = int(valid.sum())
            updated = nvalid > 0
            imm.update(yv, u if u_ok else self._u_last, valid)
            if nvalid < self.m:
                c["rows_skipped"] += self.m - nvalid
            if imm.counters["probability_update_skipped"] != before:
                updated = False
        if updated:
            c["updates"] += 1
        else:
            c["skipped_updates"] += 1
        if u_ok:
            self._u_last = u

        mu = imm.mu_list
        est = sum(map(mul, mu, self._value_list))
        wind = self.V_w_bar + imm.x_at(self.wind_index)
        most = (
            (1.0 if mu[1] > mu[0] else 0.0)
            if self._two_modes
            else float(max(self._mode_range, key=mu.__getitem__))
        )
        values = (*mu, est, wind, most)
        if not _isfinite(sum(mu) + est + wind):
            c["non_finite_outputs"] += 1
            values = tuple(v if _isfinite(v) else old for v, old in zip(values, self._values))
        self._values = values
        self._alarm = self._detect(stamp * 1e-9, values[:-3], values[-3], updated)
        return values, self._alarm, updated

    def _detect(self, t: float, mu: Any, estimate: float, updated: bool = True) -> AlarmState:
        p_fault = 1.0 - mu[self.nominal]
        cusum = self._cusum
        if cusum is None:
            level = self.detector.update(
                t, p_fault > self.threshold_raise, p_fault < self.threshold_clear
            )
        else:
            ll = self.imm.log_likelihood_list if updated else None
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
        msg = self._messages.get((level, j))
        if (
            msg is None
        ):  # the identified estimate is in the key-values, the probabilities on their topic
            state = "detected" if level == ERROR else "suspected"
            how = (
                "most likely"
                if cusum is None
                else f"(likelihood-ratio CUSUM > {cusum.h:g})"
                if level == ERROR
                else "(likelihood-ratio CUSUM)"
            )
            msg = self._messages[(level, j)] = (
                f"{self.fault_type} fault {state}: mode {self.mode_names[j]} {how}"
            )
        return AlarmState(level, self.fault_type, estimate, onset, msg, self._detector_name)

    def run(self, samples) -> list[Output]:
        return [self.step(s) for s in samples]
