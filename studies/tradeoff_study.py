"""False alarms per hour against detection delay of the adaptive detectors, per envelope point.

``python studies/tradeoff_study.py CAMPAIGN.yaml OUT.json [--seeds N] [--mtbfa H,...]
[--estimators K,...]``: for each point
(variant) of the campaign, each estimator runs once per seed on a fault-free run and on a fault
run (sigma 1 -> 2/3, or delay 0.2 -> 0.4 s, at 600 s); its detection statistic (the KF's
sigma_hat, the IMM's mode log-likelihoods) is recorded and replayed through the adaptive detector
at every design MTBFA of :data:`MTBFA_HOURS`. The filter does not depend on its detector (no
re-initialisation happens in these runs), so each replay is the estimator's alarm at that
setting.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from hawt_analysis.campaign import load_campaign
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR
from hawt_fdi_common.detectors import AdaptiveGainDetector
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_fdi_imm.cusum import AdaptiveModeCusum

MTBFA_HOURS = (1.0, 10.0, 100.0, 1000.0, 10000.0)
FAULT_AT = 600.0
FAULTS = {
    "kf": ["faults.gain.kind=abrupt", f"faults.gain.start={FAULT_AT}", "faults.delay.kind=none"],
    "imm_gain": [
        "faults.gain.kind=abrupt",
        f"faults.gain.start={FAULT_AT}",
        "faults.delay.kind=none",
    ],
    "imm_delay": [
        "faults.gain.kind=none",
        "faults.delay.kind=abrupt",
        "faults.delay.value=0.4",
        f"faults.delay.start={FAULT_AT}",
    ],
}
NO_FAULT = ["faults.gain.kind=none", "faults.delay.kind=none"]


def _trace(kind: str, cfg: dict[str, Any]) -> tuple[np.ndarray, list[Any]]:
    """Sample times and the detector input per sample: (sigma_hat, z) or the log-likelihoods."""
    est = make_estimator(kind, cfg)
    inputs: list[Any] = []
    if kind == "kf":

        def hook(_i: int, _s: int, values: tuple, _a: Any, _ok: bool) -> None:
            inputs.append((values[2], est.last_z))
    else:

        def hook(_i: int, _s: int, values: tuple, _a: Any, ok: bool) -> None:
            inputs.append((est.imm.log_likelihood.tolist() if ok else None, values[0]))

    out = run_estimator(est, simulate(cfg), hook)
    return out.time, inputs


def _levels(kind: str, cfg: dict[str, Any], mtbfa: float, t: np.ndarray, inputs: list) -> list:
    e = cfg["estimators"][kind]
    adaptive = dict(e["adaptive"], mtbfa_hours=mtbfa)
    Ts = cfg["sample_time"]
    if kind == "kf":
        det = AdaptiveGainDetector(
            shift=e["cusum"]["shift"],
            Ts=Ts,
            threshold_clear=e["threshold"]["clear"],
            hold=e["threshold"]["hold"],
            warmup_s=e["cusum"]["warmup"],
            adaptive=adaptive,
        )
        return [det.update(tk, s, z).level for tk, (s, z) in zip(t.tolist(), inputs)]
    p = e["probability"]
    clear_hold = p["hold"] if p["clear_hold"] is None else p["clear_hold"]
    cus = AdaptiveModeCusum(
        2,
        0,
        Ts=Ts,
        warmup_s=e["cusum"]["warmup"],
        threshold_clear=p["clear"],
        clear_hold_s=clear_hold,
        adaptive=adaptive,
    )
    levels = []
    for tk, (ll, p_nominal) in zip(t.tolist(), inputs):
        ok = ll is not None and math.isfinite(ll[0])
        levels.append(cus.update(tk, ll if ok else None, 1.0 - p_nominal))
    return levels


def _alarms(t: np.ndarray, levels: list, until: float) -> int:
    lv = np.asarray(levels) >= ERROR
    rise = lv & ~np.concatenate(([False], lv[:-1]))
    return int(np.count_nonzero(rise & (t >= 60.0) & (t < until)))


def study(
    campaign_path: str,
    seeds: int,
    mtbfa_hours: tuple[float, ...] = MTBFA_HOURS,
    estimators: tuple[str, ...] = ("kf", "imm_gain", "imm_delay"),
) -> dict[str, Any]:
    """FA/h and median delay per point, estimator and design MTBFA."""
    camp = load_campaign(campaign_path)
    base = camp["base_path"]
    res: dict[str, Any] = {"mtbfa_hours": list(mtbfa_hours), "seeds": seeds, "points": {}}
    for vname, var in camp["variants"].items():
        over = list((var or {}).get("overrides", []))
        point: dict[str, Any] = {}
        for kind in estimators:
            fa = np.zeros(len(mtbfa_hours))
            hours = 0.0
            delays: list[list[float]] = [[] for _ in mtbfa_hours]
            for seed in range(1, seeds + 1):
                free = load_scenario(base, [*over, *NO_FAULT, "duration=1800"], seed=seed)
                t, inputs = _trace(kind, free)
                hours += (t[-1] - 60.0) / 3600.0
                faulty = load_scenario(base, [*over, *FAULTS[kind], "duration=700"], seed=seed)
                tf, inputs_f = _trace(kind, faulty)
                hours += (FAULT_AT - 60.0) / 3600.0
                for i, m in enumerate(mtbfa_hours):
                    fa[i] += _alarms(t, _levels(kind, free, m, t, inputs), math.inf)
                    lv = np.asarray(_levels(kind, faulty, m, tf, inputs_f))
                    fa[i] += _alarms(tf, lv, FAULT_AT)
                    hit = np.flatnonzero((tf >= FAULT_AT - 1e-9) & (lv >= ERROR))
                    delays[i].append(float(tf[hit[0]] - FAULT_AT) if hit.size else math.inf)
            point[kind] = {
                "fault_free_hours": hours,
                "false_alarms": fa.tolist(),
                "fa_per_hour": (fa / hours).tolist(),
                "median_delay": [float(np.median(d)) for d in delays],
                "missed": [int(np.sum(np.isinf(d))) for d in delays],
            }
            print(vname, kind, point[kind], flush=True)
        res["points"][vname] = point
    return res


def main(argv: list[str] | None = None) -> int:
    """``python studies/tradeoff_study.py CAMPAIGN.yaml OUT.json [--seeds N]
    [--mtbfa H,H,...] [--estimators kf,imm_gain,...]``."""
    args = sys.argv[1:] if argv is None else argv

    def option(name: str, default: str) -> str:
        return args[args.index(name) + 1] if name in args else default

    seeds = int(option("--seeds", "4"))
    mtbfa = tuple(float(h) for h in option("--mtbfa", ",".join(map(str, MTBFA_HOURS))).split(","))
    kinds = tuple(option("--estimators", "kf,imm_gain,imm_delay").split(","))
    Path(args[1]).write_text(json.dumps(study(args[0], seeds, mtbfa, kinds), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
