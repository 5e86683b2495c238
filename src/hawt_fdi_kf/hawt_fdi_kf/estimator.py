"""Streaming KF estimator: one paired sample in, filtered estimates and an alarm out.

Used identically by the ROS node, bag replay and offline evaluation. Inputs and outputs are
absolute physical values; inside, the augmented model (wind, or wind+sigma, section 6.1) works in
operating-point deviations: y = [Omega_r - Omega_r_bar, xdd_nd] (mimo) or [Omega_r - Omega_r_bar]
(siso), known input u = pitch_command - theta_bar (the controller's command, not the applied pitch).
Per sample k: A(k), C(k) from u(k); measurement update with the finite rows of y(k) (6.1)-(6.3);
outputs from x(k|k); time update to k+1 (6.4)-(6.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from hawt_fdi_kf.alarm import AlarmState
from hawt_fdi_kf.augmented import augment, pieces_for, r_smn
from hawt_fdi_kf.detectors import make_detector
from hawt_fdi_kf.kalman import AugmentedKalman


class Sample(NamedTuple):
    """One paired sample, absolute values as on the topics (NaN = missing/bad).

    Immutable; a NamedTuple rather than a frozen dataclass because it is built once per sample on
    the replay hot path (a frozen dataclass costs a microsecond per construction)."""

    stamp_ns: int
    rotor_speed: float  # rad/s
    acc_nodding: float  # m/s^2
    pitch_command: float  # rad; NaN -> the last valid command is used


class Output(NamedTuple):
    """One estimator output (immutable, see :class:`Sample` for the choice of NamedTuple)."""

    stamp_ns: int
    values: dict[str, float]
    alarm: AlarmState
    updated: bool  # False if the measurement update was skipped


OUTPUT_KEYS = ("wind_speed", "wind_speed_std", "pitch_gain", "pitch_gain_std", "innovation_rotor_speed", "innovation_acc_nodding")


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


@dataclass
class KFEstimator:
    model: Any
    Omega_bar: float
    theta_bar: float
    V_bar: float
    measurements: str
    detector: Any
    x0: np.ndarray
    P0: np.ndarray
    counters: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.kf = AugmentedKalman(self.model, self.x0, self.P0)
        self.iw = self.model.wind_index
        self.isg = self.model.sigma_index
        self.kf.watch = (self.iw,) if self.isg is None else (self.iw, self.isg)
        self.mimo = self.measurements == "mimo"
        self.last_u = 0.0
        for k in ("samples", "updates", "skipped_nonfinite", "skipped_missing", "partial_updates", "command_held", "resets", "out_of_order"):
            self.counters.setdefault(k, 0)
        self._last_stamp: int | None = None
        self._last_good: dict[str, float] | None = None

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> KFEstimator:
        kf = cfg["estimators"]["kf"]
        with_sigma = kf["config"] == "wind_sigma"
        R = kf["R_scale"] * r_smn(cfg, kf["measurements"])
        model = augment(pieces_for(cfg).series_d, kf["measurements"], kf["Q_vw"], R, with_sigma=with_sigma, Psi=kf["Psi"])
        n = model.n
        p0 = [kf["P0_x"]] * model.n_plant + [kf["P0_vw"]] + ([kf["P0_sigma"]] if with_sigma else [])
        x0 = np.zeros(n)
        if with_sigma:
            x0[model.sigma_index] = 1.0
        t = cfg["turbine"]
        return cls(model, t["Omega_r"], t["theta_p"], t["V_w"], kf["measurements"], make_detector(kf, cfg["sample_time"]), x0, np.diag(p0))

    def reset(self) -> None:
        self.kf = AugmentedKalman(self.model, self.x0, self.P0)
        self.kf.watch = (self.iw,) if self.isg is None else (self.iw, self.isg)

    def step(self, sample: Sample) -> Output:
        c = self.counters
        c["samples"] += 1
        stamp = sample.stamp_ns
        if self._last_stamp is not None and stamp <= self._last_stamp:
            c["out_of_order"] += 1
        self._last_stamp = stamp
        t = stamp * 1e-9
        pc = sample.pitch_command
        if _finite(pc):
            u = float(pc) - self.theta_bar
            self.last_u = u
        else:
            u = self.last_u
            c["command_held"] += 1
        kf = self.kf
        rs, acc = sample.rotor_speed, sample.acc_nodding
        mimo = self.mimo
        if _finite(rs) and (not mimo or _finite(acc)):
            # all rows valid (the common case): the fused filter step
            kf.fast_step(u, [float(rs) - self.Omega_bar, float(acc)] if mimo else [float(rs) - self.Omega_bar])
            updated = ok0 = ok1 = True
            c["updates"] += 1
        else:
            raw = [rs, acc] if mimo else [rs]
            ok = [_finite(v) for v in raw]
            if any(isinstance(v, float) and math.isnan(v) for v in raw):
                c["skipped_missing"] += 1
            else:
                c["skipped_nonfinite"] += 1
            y = [float(v) if good else 0.0 for v, good in zip(raw, ok)]
            if ok[0]:
                y[0] -= self.Omega_bar
            kf.set_input(u)
            updated = kf.measurement_update(np.array(y), mask=np.array(ok))
            kf.watch_post = kf._watch_from_general(updated)
            kf.time_update()
            if updated:
                c["partial_updates"] += 1
                c["updates"] += 1
            ok0 = ok[0]
            ok1 = mimo and ok[1]
        post = kf.watch_post
        vw, pvw = post[0][0], post[0][1]
        if self.isg is not None:
            sg, psg, dsg, vsg = post[1]
            z = dsg / math.sqrt(vsg) if vsg > 0.0 else 0.0
        else:
            sg, psg, z = 1.0, 0.0, 0.0
        inn = kf.y_innov
        ws = self.V_bar + vw
        ws_std = math.sqrt(pvw) if pvw > 0.0 else 0.0
        sg_std = math.sqrt(psg) if psg > 0.0 else 0.0
        i0 = float(inn[0]) if updated and ok0 else 0.0
        i1 = float(inn[1]) if updated and mimo and ok1 else 0.0
        isf = math.isfinite
        if isf(ws) and isf(ws_std) and isf(sg) and isf(sg_std) and isf(i0) and isf(i1) and isf(z):
            values = {
                "wind_speed": ws,
                "wind_speed_std": ws_std,
                "pitch_gain": sg,
                "pitch_gain_std": sg_std,
                "innovation_rotor_speed": i0,
                "innovation_acc_nodding": i1,
            }
            self._last_good = values
        else:
            c["resets"] += 1
            self.reset()
            values = dict(self._last_good) if self._last_good else {
                "wind_speed": self.V_bar, "wind_speed_std": 0.0, "pitch_gain": 1.0, "pitch_gain_std": 0.0,
                "innovation_rotor_speed": 0.0, "innovation_acc_nodding": 0.0,
            }
            z = 0.0
            updated = False
        self.last_z = z
        alarm = self.detector.update(t, values["pitch_gain"], z)
        return Output(stamp, values, alarm, updated)


def run_offline(cfg: dict[str, Any], run=None) -> dict[str, np.ndarray]:
    """Run the estimator over a closed-loop simulation (or a given Run): arrays per output key,
    plus ``level``, ``z`` and ``time``."""
    from hawt_controller.closed_loop import simulate

    run = run if run is not None else simulate(cfg)
    est = KFEstimator.from_config(cfg)
    n = len(run.stamps_ns)
    out = {k: np.empty(n) for k in OUTPUT_KEYS}
    out["level"] = np.empty(n, dtype=int)
    out["z"] = np.empty(n)
    rs, acc, cmd = run["rotor_speed"].tolist(), run["acc_nodding"].tolist(), run["pitch_command"].tolist()
    for k, st in enumerate(run.stamps_ns.tolist()):
        o = est.step(Sample(st, rs[k], acc[k], cmd[k]))
        for key in OUTPUT_KEYS:
            out[key][k] = o.values[key]
        out["level"][k] = o.alarm.level
        out["z"][k] = est.last_z
    out["time"] = run.stamps_ns * 1e-9
    out["counters"] = dict(est.counters)
    return out
