"""The diagnosis (hawt_fdi_diag) on every fault kind: the first ERROR's fault type and delay.

python studies/diagnosis_study.py [--seeds 0,1] [--plant pade|transport|second_order]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np

T_FAULT = 150.0
S = "faults.sensors"
CASES = {  # name -> (the true fault type, overrides)
    "fault_free": ("none", []),
    "pitch_gain_0.6": ("pitch_gain", ["faults.gain.kind=abrupt", "faults.gain.value=0.6"]),
    "pitch_delay_0.4": ("pitch_delay", ["faults.delay.kind=abrupt", "faults.delay.value=0.4"]),
    "rotor_gain_1.1": ("rotor_speed_sensor", [f"{S}.rotor_speed.kind=gain",
                                              f"{S}.rotor_speed.value=1.1"]),
    "rotor_stuck": ("rotor_speed_sensor", [f"{S}.rotor_speed.kind=stuck"]),
    "generator_gain_1.1": ("generator_speed_sensor", [f"{S}.generator_speed.kind=gain",
                                                      f"{S}.generator_speed.value=1.1"]),
    "generator_stuck": ("generator_speed_sensor", [f"{S}.generator_speed.kind=stuck"]),
    "pitch_sensor_gain_1.2": ("pitch_sensor", [f"{S}.pitch_angle.kind=gain",
                                               f"{S}.pitch_angle.value=1.2"]),
    "pitch_sensor_stuck": ("pitch_sensor", [f"{S}.pitch_angle.kind=stuck"]),
    "accelerometer_stuck": ("accelerometer", [f"{S}.accelerometer.kind=stuck"]),
    "accelerometer_offset": ("accelerometer", [f"{S}.accelerometer.kind=offset",
                                               f"{S}.accelerometer.value=0.05"]),
}
DYNAMICS = {"pressure_drop": ("pitch_dynamics", ["faults.dynamics.kind=abrupt",
                                                 "faults.dynamics.mode=pressure_drop"])}


def diagnose(cfg: dict, run: Any) -> list:
    """The diagnosis of every sample of ``run``."""
    from hawt_fdi_diag.diagnoser import Diagnoser

    d = Diagnoser(cfg)
    cols = [run[k] for k in ("rotor_speed", "generator_speed", "acc_nodding", "pitch_command",
                             "pitch_angle")]  # fmt: skip
    return [d.diagnose(int(st), *map(float, row)) for st, row in zip(run.stamps_ns, zip(*cols))]


def main(argv: list[str] | None = None) -> int:
    """One JSON line per (case, seed)."""
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0")
    p.add_argument("--plant", default="pade")
    p.add_argument("--duration", type=float, default=400.0)
    p.add_argument("--cases", default=None)
    a = p.parse_args(argv)
    cases = dict(CASES)
    if a.plant == "second_order":
        cases.update(DYNAMICS)
    names = a.cases.split(",") if a.cases else list(cases)
    for name in names:
        truth, over = cases[name]
        for seed in (int(s) for s in a.seeds.split(",")):
            o = [f"duration={a.duration}", f"seed={seed}", "faults.gain.kind=none",
                 f"actuator.model={a.plant}", f"estimator_model.actuator={a.plant}"]
            o += [x for x in over] + [f"{x.split('.kind=')[0]}.start={T_FAULT}"
                                      for x in over if ".kind=" in x]  # fmt: skip
            cfg = load_scenario(None, o)
            run = simulate(cfg)
            t0 = time.perf_counter()
            diags = diagnose(cfg, run)
            wall = time.perf_counter() - t0
            t = run.stamps_ns * 1e-9
            first = next(((ti, d) for ti, d in zip(t, diags) if d.level == 2), None)
            warns = sorted({d.fault_type for d in diags if d.level == 1})
            row = {"case": name, "seed": seed, "plant": a.plant, "truth": truth,
                   "diagnosed": first[1].fault_type if first else "none",
                   "at": round(float(first[0]), 1) if first else None,
                   "delay": (round(float(first[0]) - T_FAULT, 2) if first and truth != "none"
                             else None),
                   "estimate": (None if not first or not math.isfinite(first[1].estimate)
                                else round(first[1].estimate, 3)),
                   "evidence": list(first[1].evidence) if first else [],
                   "warns": warns, "samples_per_s": round(len(t) / wall)}  # fmt: skip
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
