"""How fast can the rotor tell an actuator gain fault from a pitch sensor gain fault? (issue 21)

When the pitch path shows a gain g (the diagnosis's gain anomaly: measured pitch = g times the
actuator model's pitch), either the actuator has the gain (the rotor sees the pitch scaled) or the
pitch sensor has it (the rotor sees the commanded pitch). From the anomaly's onset, two
wind-augmented KFs (estimators.kf.config=wind, sigma 1) run side by side, one on the command
scaled by g (the actuator's gain), one on the command itself (the sensor's), and Wald's
sequential test sums their log-likelihood ratio, -1/2 (NIS_act - NIS_sens) per sample (the two
share P and S: same model, only the input differs), until |sum| > 9.2 (alpha = 1e-4). With the
true g and both hypotheses exact this is the fastest test at that error rate: its delay is what
the rotor's evidence allows, whatever detector decides.

python studies/gain_isolation_sprt.py     # one line per (actuator, fault, seed)
"""

from __future__ import annotations

import copy
import math
import sys
from typing import Any

FAULTS = {
    "actuator_gain_0.667": ["faults.gain.kind=abrupt", "faults.gain.value=0.667",
                            "faults.gain.start=150"],  # fmt: skip
    "pitch_sensor_gain_1.2": ["faults.sensors.pitch_angle.kind=gain",
                              "faults.sensors.pitch_angle.value=1.2",
                              "faults.sensors.pitch_angle.start=150"],  # fmt: skip
}
THRESHOLD = 9.2  # ln(1e4)
COLUMNS = ("rotor_speed", "generator_speed", "acc_nodding", "pitch_command", "pitch_angle")


def trial(over: list[str], seed: int, actuator: str) -> dict[str, Any]:
    """The test's verdict and delay after the diagnosis's gain anomaly, for one run."""
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate
    from hawt_fdi_diag.diagnoser import Diagnoser
    from hawt_fdi_kf.estimator import KFEstimator

    cfg = load_scenario(None, ["duration=260", f"seed={seed}", "faults.gain.kind=none",
                               f"actuator.model={actuator}",
                               f"estimator_model.actuator={actuator}", *over])  # fmt: skip
    run = simulate(cfg)
    diag = Diagnoser(cfg)
    kf = {**cfg["estimators"]["kf"], "config": "wind"}
    base = KFEstimator.from_config({**cfg, "estimators": {**cfg["estimators"], "kf": kf}})
    theta = base.theta_bar
    rows = zip(run.stamps_ns.tolist(), *(run[c].tolist() for c in COLUMNS))
    onset, lam, verdict, g = None, 0.0, None, 1.0
    act = sens = base
    for st, rs, gs, acc, cmd, pa in rows:
        d = diag.diagnose(st, rs, gs, acc, cmd, pa)
        if onset is None:
            base.advance(st, rs, acc, cmd)
            if d.fault_type in ("pitch_gain", "pitch_sensor") and d.level >= 1:
                onset, act, sens = st * 1e-9, copy.deepcopy(base), copy.deepcopy(base)
                g = d.estimate if math.isfinite(d.estimate) else 1.0
            continue
        if d.fault_type == "pitch_gain" and math.isfinite(d.estimate):
            g = d.estimate  # the pitch path's current gain
        act.advance(st, rs, acc, theta + g * (cmd - theta))
        sens.advance(st, rs, acc, cmd)
        lam += -0.5 * (float(act._out[-1]) - float(sens._out[-1]))
        if verdict is None and abs(lam) > THRESHOLD:
            verdict = ("actuator" if lam > 0 else "sensor", round(st * 1e-9 - onset, 1))
    return {"actuator": actuator, "seed": seed, "anomaly_after_s":
            None if onset is None else round(onset - 150.0, 1),
            "verdict": verdict and verdict[0], "decided_after_anomaly_s": verdict and verdict[1],
            "llr_at_end": round(lam, 1)}  # fmt: skip


def main() -> int:
    """Every actuator x fault x seed."""
    import json

    for actuator in ("pade", "transport", "second_order"):
        for name, over in FAULTS.items():
            for seed in (1, 2, 3):
                print(json.dumps({"fault": name, **trial(over, seed, actuator)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
