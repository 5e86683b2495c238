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
from typing import Any

import numpy as np
from hawt_fdi_common.alarm import AlarmState
from hawt_fdi_common.detectors import make_detector
from hawt_fdi_common.estimator import Output, Sample

from hawt_fdi_kf.augmented import augment, pieces_for, r_smn
from hawt_fdi_kf.kalman import AugmentedKalman

OUTPUT_KEYS = (
    "wind_speed",
    "wind_speed_std",
    "pitch_gain",
    "pitch_gain_std",
    "innovation_rotor_speed",
    "innovation_acc_nodding",
)


_isfinite = math.isfinite


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and _isfinite(v)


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
        for k in (
            "samples",
            "updates",
            "skipped_nonfinite",
            "skipped_missing",
            "partial_updates",
            "command_held",
            "resets",
            "out_of_order",
        ):
            self.counters.setdefault(k, 0)
        self._last_stamp: int | None = None
        self._last_good: tuple[float, ...] | None = None

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> KFEstimator:
        kf = cfg["estimators"]["kf"]
        with_sigma = kf["config"] == "wind_sigma"
        R = kf["R_scale"] * r_smn(cfg, kf["measurements"])
        model = augment(
            pieces_for(cfg).series_d,
            kf["measurements"],
            kf["Q_vw"],
            R,
            with_sigma=with_sigma,
            Psi=kf["Psi"],
        )
        n = model.n
        p0 = [kf["P0_x"]] * model.n_plant + [kf["P0_vw"]] + ([kf["P0_sigma"]] if with_sigma else [])
        x0 = np.zeros(n)
        if with_sigma:
            x0[model.sigma_index] = 1.0
        t = cfg["turbine"]
        return cls(
            model,
            t["Omega_r"],
            t["theta_p"],
            t["V_w"],
            kf["measurements"],
            make_detector(kf, cfg["sample_time"]),
            x0,
            np.diag(p0),
        )

    def reset(self) -> None:
        self.kf = AugmentedKalman(self.model, self.x0, self.P0)
        self.kf.watch = (self.iw,) if self.isg is None else (self.iw, self.isg)

    output_keys = OUTPUT_KEYS  # the order of the values :meth:`advance` returns

    def step(self, sample: Sample) -> Output:
        """One sample in, one :class:`Output` out (the node's entry; :meth:`advance` does the work)."""
        values, alarm, updated = self.advance(*sample)
        return Output(sample.stamp_ns, dict(zip(OUTPUT_KEYS, values)), alarm, updated)

    def advance(
        self, stamp: int, rs: float, acc: float, pc: float
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """:meth:`step` without the wrappers: (the values in :data:`OUTPUT_KEYS` order, the alarm,
        whether the measurement update ran). Bag replay calls it directly, the node through
        :meth:`step`: the same arithmetic, so the same numbers to the last bit."""
        c = self.counters
        c["samples"] += 1
        if self._last_stamp is not None and stamp <= self._last_stamp:
            c["out_of_order"] += 1
        self._last_stamp = stamp
        # finite? (x - x == 0 only for a finite float: the fast test for the usual Python floats)
        if (pc - pc == 0.0) if type(pc) is float else _finite(pc):
            u = float(pc) - self.theta_bar
            self.last_u = u
        else:
            u = self.last_u
            c["command_held"] += 1
        kf = self.kf
        mimo = self.mimo
        rs_ok = (rs - rs == 0.0) if type(rs) is float else _finite(rs)
        if rs_ok and (not mimo or ((acc - acc == 0.0) if type(acc) is float else _finite(acc))):
            # all rows valid (the common case): the fused filter step
            kf.fast_step(
                u,
                [float(rs) - self.Omega_bar, float(acc)] if mimo else [float(rs) - self.Omega_bar],
            )
            updated = True
            c["updates"] += 1
            inn = kf.y_innov.tolist()
            i0 = inn[0]
            i1 = inn[1] if mimo else 0.0
        else:
            updated, i0, i1 = self._partial_step(u, rs, acc)
        post = kf.watch_post
        vw, pvw = post[0][0], post[0][1]
        if self.isg is not None:
            sg, psg, dsg, vsg = post[1]
            z = dsg / math.sqrt(vsg) if vsg > 0.0 else 0.0
        else:
            sg, psg, z = 1.0, 0.0, 0.0
        values = (
            self.V_bar + vw,
            math.sqrt(pvw) if pvw > 0.0 else 0.0,
            sg,
            math.sqrt(psg) if psg > 0.0 else 0.0,
            i0,
            i1,
        )
        if _isfinite(sum(values)) and _isfinite(z):
            self._last_good = values
        else:
            c["resets"] += 1
            self.reset()
            values = self._last_good or (self.V_bar, 0.0, 1.0, 0.0, 0.0, 0.0)
            z = 0.0
            updated = False
        self.last_z = z
        return values, self.detector.update(stamp * 1e-9, values[2], z), updated

    def _partial_step(self, u: float, rs: float, acc: float) -> tuple[bool, float, float]:
        """A sample with a missing or non-finite measurement: update with the valid rows, if any."""
        c, kf, mimo = self.counters, self.kf, self.mimo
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
        inn = kf.y_innov.tolist()
        i0 = inn[0] if updated and ok[0] else 0.0
        i1 = inn[1] if updated and mimo and ok[1] else 0.0
        return updated, i0, i1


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
    rs, acc, cmd = (
        run["rotor_speed"].tolist(),
        run["acc_nodding"].tolist(),
        run["pitch_command"].tolist(),
    )
    for k, st in enumerate(run.stamps_ns.tolist()):
        o = est.step(Sample(st, rs[k], acc[k], cmd[k]))
        for key in OUTPUT_KEYS:
            out[key][k] = o.values[key]
        out["level"][k] = o.alarm.level
        out["z"][k] = est.last_z
    out["time"] = run.stamps_ns * 1e-9
    out["counters"] = dict(est.counters)
    return out
