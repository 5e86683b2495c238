"""What the excitation costs and buys: pitch activity, and the record length for sigma-hat.

``python studies/excitation_study.py [--seeds N] [--out FILE.json]``: for amplitudes
AMPLITUDES_DEG and sigma in {1, 2/3} (a gain fault from t = 0), ``seeds`` closed-loop runs of
the default scenario with ``controller.excitation`` on (min_hold 0.5 s); sigma-hat
(:func:`hawt_analysis.identify_excited.fit_sigma`) on the first T s of each run for T in
LENGTHS_S. ``time_to_005_s``: the shortest T from which |sigma-hat - sigma| <= 0.05 in every
seed at that and every longer T of the grid (None: not within the grid). Pitch activity: std of
the pitch command and of its rate, with and without excitation, sigma = 1, same seeds.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

AMPLITUDES_DEG = (0.25, 0.5, 1.0)
SIGMAS = (1.0, 2.0 / 3.0)
LENGTHS_S = (60, 120, 300, 600, 1200, 1800, 3600)
MIN_HOLD_S = 0.5


def _cfg(amp_deg: float | None, sigma: float, seed: int, duration: float) -> dict[str, Any]:
    from hawt_common.config import load_scenario

    sets = [f"duration={duration}"]
    if amp_deg is not None:
        sets += [
            "controller.excitation.kind=prbs",
            f"controller.excitation.amplitude={math.radians(amp_deg)}",
            f"controller.excitation.min_hold={MIN_HOLD_S}",
            f"controller.excitation.seed={seed}",
        ]
    if sigma == 1.0:
        sets.append("faults.gain.kind=none")  # (the default scenario has a fault at 150 s)
    else:
        sets += ["faults.gain.kind=abrupt", "faults.gain.start=0", f"faults.gain.value={sigma}"]
    return load_scenario(None, sets, seed)


def activity(run: Any) -> dict[str, float]:
    """std of the pitch command [deg] and of its rate [deg/s]; rate-limited samples."""
    th = run["pitch_command"]
    rate = np.diff(th) / run.cfg["sample_time"]
    return {
        "pitch_std_deg": float(np.degrees(np.std(th))),
        "pitch_rate_std_deg_s": float(np.degrees(np.std(rate))),
        "pitch_rate_max_deg_s": float(np.degrees(np.max(np.abs(rate)))),
        "rate_limited": int(run.counters["rate_limited"]),
    }


def study(seeds: int = 5) -> dict[str, Any]:
    """The table of the module docstring as a JSON-able dict."""
    from hawt_analysis.identify import references
    from hawt_analysis.identify_excited import fit_sigma
    from hawt_controller.closed_loop import simulate
    from hawt_controller.pi import pi_matrices

    duration = float(max(LENGTHS_S))
    out: dict[str, Any] = {"lengths_s": list(LENGTHS_S), "seeds": seeds, "min_hold_s": MIN_HOLD_S}
    base = [activity(simulate(_cfg(None, 1.0, s, duration))) for s in range(seeds)]
    out["activity_without"] = {k: float(np.mean([b[k] for b in base])) for k in base[0]}
    rows = []
    for amp in AMPLITUDES_DEG:
        for sigma in SIGMAS:
            errs = np.empty((seeds, len(LENGTHS_S)))
            acts = []
            for s in range(seeds):
                cfg = _cfg(amp, sigma, s, duration)
                run = simulate(cfg)
                if sigma == 1.0:
                    acts.append(activity(run))
                refs = references(cfg)
                c = cfg["controller"]
                pi = pi_matrices(c["K_PD"], c["tau_PD"], cfg["sample_time"])
                for j, T in enumerate(LENGTHS_S):
                    n = int(round(T / cfg["sample_time"]))
                    r, y = run["excitation"][:n], run["rotor_speed"][:n]
                    est, _ = fit_sigma(r, y, refs.plant, pi)
                    errs[s, j] = est - sigma
            ok = np.all(np.abs(errs) <= 0.05, axis=0)
            t005 = None
            for j in range(len(LENGTHS_S)):
                if ok[j:].all():
                    t005 = LENGTHS_S[j]
                    break
            row = {
                "amplitude_deg": amp,
                "sigma": sigma,
                "time_to_005_s": t005,
                "rms_error": [float(v) for v in np.sqrt(np.mean(errs**2, axis=0))],
                "max_abs_error": [float(v) for v in np.max(np.abs(errs), axis=0)],
            }
            if acts:
                row["activity"] = {k: float(np.mean([a[k] for a in acts])) for k in acts[0]}
            rows.append(row)
            print(json.dumps(row), flush=True)
    out["rows"] = rows
    return out


def main(argv: list[str] | None = None) -> int:
    """Run :func:`study` and write its JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", default="bench/results/excitation_study.json")
    a = p.parse_args(argv)
    res = study(a.seeds)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
