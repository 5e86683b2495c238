"""Streaming KF estimator: one paired sample in, filtered estimates and an alarm out.

Used identically by the ROS node, bag replay and offline evaluation. Inputs and outputs are
absolute physical values; inside, the augmented model (wind, or wind+sigma, section 6.1) works in
operating-point deviations: y = [Omega_r - Omega_r_bar, xdd_nd] (mimo) or [Omega_r - Omega_r_bar]
(siso), known input u = pitch_command - theta_bar (the controller's command, not the applied pitch).
Per sample k: one :func:`hawt_fdi_kf.kalman.kf_step` (A(k), C(k) from u(k); measurement update
with the finite rows of y(k); time update to k+1); the outputs are read from x(k|k), P(k|k).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from hawt_fdi_common.alarm import AlarmState
from hawt_fdi_common.detectors import make_detector
from hawt_fdi_common.estimator import Output, Sample

from hawt_fdi_kf.augmented import AugmentedModel, augment, pieces_for, r_smn
from hawt_fdi_kf.kalman import AugmentedKalman

OUTPUT_KEYS = (
    "wind_speed",
    "wind_speed_std",
    "pitch_gain",
    "pitch_gain_std",
    "innovation_rotor_speed",
    "innovation_acc_nodding",
)

# the input and health counters, one set of names for every estimator (see the IMM's)
COUNTER_NAMES = (
    "samples",
    "updates",  # samples with a measurement update
    "skipped_updates",  # samples without one (no valid row, or S not positive definite)
    "rows_skipped",  # missing or non-finite measurement rows
    "command_held",  # non-finite command: the last valid one is used
    "stale_samples",  # stamp not after the previous one (the KF still steps them)
    "gap_predictions",  # (IMM only: the KF does not bridge gaps)
    "resets",  # filter re-initialised
    "non_finite_outputs",  # ... because its outputs were not finite
)

_isfinite = math.isfinite
_NAN = math.nan


def _value(v: object) -> float:
    """A measurement as a float, NaN if it is not a finite number (None, inf, a string...)."""
    return float(v) if isinstance(v, (int, float)) and _isfinite(v) else _NAN


@dataclass
class KFEstimator:
    """The KF estimator of section 6.1: :class:`AugmentedKalman` on the wind (or wind + sigma)
    model, with the alarm detector on (sigma(k|k), z(k)); z is the sigma increment normalized by
    its standard deviation."""

    model: AugmentedModel
    Omega_bar: float
    theta_bar: float
    V_bar: float
    measurements: str
    new_detector: Callable[[], Any]  # builds the alarm detector (again on :meth:`reset`)
    x0: np.ndarray
    P0: np.ndarray
    counters: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTER_NAMES, 0))

    kind = "kf"
    output_keys = OUTPUT_KEYS  # the order of the values :meth:`advance` returns

    def __post_init__(self) -> None:
        self.iw = self.model.wind_index
        self.isg = self.model.sigma_index
        watch = (self.iw,) if self.isg is None else (self.iw, self.isg)
        self.kf = AugmentedKalman(self.model, self.x0, self.P0, watch)
        self.mimo = self.measurements == "mimo"
        self.m = 2 if self.mimo else 1
        self._y, self._out, self._kf_step = self.kf.y, self.kf.out, self.kf.step_u
        self.detector = self.new_detector()
        self.last_u = 0.0
        self.last_z = 0.0
        self._last_stamp: int | None = None
        self._last_good: tuple[float, ...] | None = None

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> KFEstimator:
        """The estimator of ``cfg["estimators"]["kf"]`` of a validated scenario (its schema in
        :mod:`hawt_common.config` holds every default)."""
        kf = cfg["estimators"]["kf"]
        with_sigma = kf["config"] == "wind_sigma"
        model = augment(
            pieces_for(cfg).series_d,
            kf["measurements"],
            kf["Q_vw"],
            kf["R_scale"] * r_smn(cfg, kf["measurements"]),
            with_sigma=with_sigma,
            Psi=kf["Psi"],
        )
        p0 = [kf["P0_x"]] * model.n_plant + [kf["P0_vw"]] + ([kf["P0_sigma"]] if with_sigma else [])
        x0 = np.zeros(model.n)
        if with_sigma:
            x0[model.sigma_index] = 1.0
        t, Ts = cfg["turbine"], cfg["sample_time"]
        return cls(
            model,
            t["Omega_r"],
            t["theta_p"],
            t["V_w"],
            kf["measurements"],
            lambda: make_detector(kf, Ts),
            x0,
            np.diag(p0),
        )

    def reset(self) -> None:
        """Re-initialise the filter (x0, P0), the detector and the input state."""
        self.kf.reset()
        self.detector = self.new_detector()
        self.last_u = 0.0
        self.last_z = 0.0
        self._last_stamp = None
        self._last_good = None

    def step(self, sample: Sample) -> Output:
        """One sample in, one :class:`Output` out (the node's entry; :meth:`advance` computes)."""
        values, alarm, updated = self.advance(*sample)
        return Output(sample.stamp_ns, dict(zip(OUTPUT_KEYS, values)), alarm, updated)

    def advance(
        self, stamp: int, rotor_speed: float, acc_nodding: float, pitch_command: float
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """:meth:`step` without the wrappers: (the values in :data:`OUTPUT_KEYS` order, the alarm,
        whether the measurement update ran). Bag replay calls it directly, the node through
        :meth:`step`: the same arithmetic, so the same numbers to the last bit.

        The measurement rows that are missing or not finite are skipped (a prediction only if
        none is left); a non-finite command is replaced by the last valid one.
        """
        c = self.counters
        c["samples"] += 1
        if self._last_stamp is not None and stamp <= self._last_stamp:
            c["stale_samples"] += 1
        self._last_stamp = stamp
        pc = pitch_command
        # finite? (x - x == 0 only for a finite float: the fast test for the usual Python floats)
        if (pc - pc == 0.0) if type(pc) is float else _isfinite(_value(pc)):
            u = self.last_u = float(pc) - self.theta_bar
        else:
            u = self.last_u
            c["command_held"] += 1
        y = self._y
        y[0] = (rotor_speed if type(rotor_speed) is float else _value(rotor_speed)) - self.Omega_bar
        if self.mimo:
            y[1] = acc_nodding if type(acc_nodding) is float else _value(acc_nodding)
        status = self._kf_step(u)  # rows used; 0: none valid; < 0: update rejected
        if status > 0:
            c["updates"] += 1
        else:
            c["skipped_updates"] += 1
        if status != self.m and status != -self.m:
            c["rows_skipped"] += self.m - abs(status)
        return self._outputs(stamp, status > 0)

    def _outputs(self, stamp: int, updated: bool) -> tuple[tuple[float, ...], AlarmState, bool]:
        """Values and alarm from the filter outputs; a reset if they are not finite."""
        out, m = self._out.tolist(), self.m  # [nu(k), then (x_i, P_ii, dx_i, var dx_i) per state]
        i0, i1 = out[0], (out[1] if self.mimo else 0.0)
        vw, pvw = out[m], out[m + 1]
        if self.isg is None:
            sg, psg, z = 1.0, 0.0, 0.0
        else:
            sg, psg, dsg, vsg = out[m + 4 : m + 8]
            z = dsg / math.sqrt(vsg) if vsg > 0.0 else 0.0
        values = (
            self.V_bar + vw,
            math.sqrt(pvw) if pvw > 0.0 else 0.0,
            sg,
            math.sqrt(psg) if psg > 0.0 else 0.0,
            i0,
            i1,
        )
        if _isfinite(sum(values)) and _isfinite(z + pvw + psg):  # (sqrt hides a NaN variance)
            self._last_good = values
        else:
            self.counters["resets"] += 1
            self.counters["non_finite_outputs"] += 1
            self.kf.reset()
            values = self._last_good or (self.V_bar, 0.0, 1.0, 0.0, 0.0, 0.0)
            z = 0.0
            updated = False
        self.last_z = z
        return values, self.detector.update(stamp * 1e-9, values[2], z), updated
