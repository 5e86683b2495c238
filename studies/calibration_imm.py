"""Calibration of the IMM likelihood-ratio CUSUM threshold ``cusum.h`` (:mod:`hawt_fdi_imm.cusum`).

The per-sample statistic l(k) = log L_fault(k) - log L_nominal(k) of the IMM's gain bank is not
an exact log-likelihood ratio (the interacting filters share mixed states), so Siegmund's
approximation does not give its false-alarm rate. This runs seeded fault-free closed-loop
simulations under standard noise, feeds the IMM exactly as the estimator does, and counts the
alarms of g = max(0, g + l) (reset after an alarm) for a list of thresholds; the fault runs give
the detection delay for the same thresholds and the mean of l after the fault, the Kullback-Leibler
information per sample that bounds any detector on these filters (delay >= h / K).

``python studies/calibration_imm.py [--hours H] [--fault-runs N]``: prints the table that
``docs/evaluation/gain_detection_limit.md`` quotes (scenario ``ros2_ws/config/default.yaml``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from hawt_common.config import load_scenario
from hawt_fdi_common.alarm import OK, WARN, AlarmState
from hawt_fdi_common.cusum import Cusum
from hawt_fdi_common.run import make_estimator, run_estimator

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "ros2_ws" / "config" / "default.yaml"
THRESHOLDS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


def llr_series(cfg: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """l(k) of the gain IMM over the closed-loop run of ``cfg`` (0 where no update ran), and the
    alarm level of the configured detector per sample."""
    from hawt_controller.closed_loop import simulate

    est = make_estimator("imm_gain", cfg)
    nominal, faulty = est.nominal, 1 - est.nominal
    llr: list[float] = []

    def record(_k: int, _stamp: int, _values: tuple, _alarm: AlarmState, updated: bool) -> None:
        log_likelihood = est.imm.log_likelihood
        llr.append(log_likelihood[faulty] - log_likelihood[nominal] if updated else 0.0)

    out = run_estimator(est, simulate(cfg), on_sample=record)
    return np.array(llr), out.level


def cusum_alarms(l: np.ndarray, h: float, start: int = 0) -> list[int]:
    """Sample indices of the alarms of g = max(0, g + l) from ``start``, g reset after each."""
    cusum, alarms = Cusum(), []
    for k, v in enumerate(l[start:].tolist(), start):
        if cusum.add(k, v) > h:
            alarms.append(k)
            cusum.reset()
    return alarms


def _fault_runs(scenario: Path | None, base: list[str], n: int) -> list[np.ndarray]:
    """l(k) of ``n`` seeded runs with the gain fault sigma 1 -> 2/3 at 150 s."""
    fault = ["duration=200", "faults.gain.kind=abrupt", "faults.gain.start=150"]
    fault.append("faults.gain.value=0.6666666666666666")
    return [llr_series(load_scenario(scenario, base + fault, seed=1 + i))[0] for i in range(n)]


def calibrate(
    hours: float = 20.0,
    fault_runs: int = 20,
    warmup_s: float = 30.0,
    scenario: Path | None = DEFAULT_SCENARIO,
) -> dict[str, Any]:
    """False alarms per hour and fault delays (sigma 1 -> 2/3 at 150 s) per threshold."""
    scenario = (
        scenario if scenario is not None and Path(scenario).exists() else None
    )  # installed: the built-in defaults
    base = ["faults.delay.kind=none"]
    free_runs = max(1, int(np.ceil(hours)))
    runs = [
        llr_series(
            load_scenario(
                scenario,
                base + [f"duration={3600.0 + warmup_s}", "faults.gain.kind=none"],
                seed=1000 + i,
            )
        )
        for i in range(free_runs)
    ]
    free = [x for x, _ in runs]
    warn_entries = sum(
        int(np.count_nonzero((lv[1:] == WARN) & (lv[:-1] == OK))) for _, lv in runs
    )  # the configured detector's
    w = int(round(warmup_s / 0.1))
    free_h = sum(len(x) - w for x in free) * 0.1 / 3600.0
    faults = _fault_runs(scenario, base, fault_runs)
    k0 = 1500
    rows = []
    for h in THRESHOLDS:
        n_fa = sum(len(cusum_alarms(x, h, w)) for x in free)
        delays = []
        for x in faults:
            post = [a for a in cusum_alarms(x, h, w) if a >= k0]
            delays.append((post[0] - k0) * 0.1 if post else float("inf"))
        rows.append(
            {
                "h": h,
                "false_alarms": n_fa,
                "per_hour": n_fa / free_h,
                "median_delay_s": float(np.median(delays)),
                "p90_delay_s": float(np.percentile(delays, 90)),
            }
        )
    post = np.concatenate([x[k0:] for x in faults])
    pre = np.concatenate([x[w:] for x in free])
    return {
        "fault_free_hours": free_h,
        "fault_runs": fault_runs,
        "mean_l_fault_free": float(pre.mean()),
        "std_l_fault_free": float(pre.std()),
        "mean_l_after_fault": float(post.mean()),
        "warn_entries": warn_entries,
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - manual entry point
    """Print the calibration table (see the module docstring)."""
    p = argparse.ArgumentParser(
        prog="python studies/calibration_imm.py", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--hours", type=float, default=20.0, help="fault-free hours (one-hour runs)")
    p.add_argument("--fault-runs", type=int, default=20)
    a = p.parse_args(argv)
    res = calibrate(a.hours, a.fault_runs)
    print(
        f"fault-free {res['fault_free_hours']:.1f} h: mean l {res['mean_l_fault_free']:.3f}, "
        f"std {res['std_l_fault_free']:.3f}; after the fault ({res['fault_runs']} runs): "
        f"mean l {res['mean_l_after_fault']:.3f} per sample; "
        f"the configured detector entered WARN {res['warn_entries']} times fault-free"
    )
    print("| h | false alarms | per hour | median delay s | p90 delay s |\n|---|---|---|---|---|")
    for r in res["rows"]:
        print(
            f"| {r['h']:g} | {r['false_alarms']} | {r['per_hour']:.3f} "
            f"| {r['median_delay_s']:.2f} | {r['p90_delay_s']:.2f} |"
        )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
