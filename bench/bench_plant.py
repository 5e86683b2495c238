"""The nonlinear plant against the linear one: samples/s and real-time factor (``hawt bench
plant``, bench/results/plant.json).

Both plants run in the same process, interleaved over ``repeats`` rounds (median kept), so
that a change of machine load affects them alike:

* ``core_*``: the plant alone, :meth:`rotor_speed` then :meth:`complete` per sample, the PI
  controller between them untimed (turbulent 16 m/s, noise on);
* ``loop_*``: the offline closed loop :func:`hawt_controller.closed_loop.simulate` (plant, PI,
  actuator) on the same scenario;
* ``*_nonlinear_rated``: the nonlinear plant near rated (13 m/s, 8 % turbulence), where the
  pitch reaches its fine limit and the generator law switches regions.

The real-time factor is samples/s times the sample time. Target (issue 20): the nonlinear plant
alone at least 50 x real time per turbine, in both wind cases.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

TARGET_RTF = 50.0
SETS = ["controller.pitch_min=0", "wind.mean=16", "faults.gain.kind=none"]
RATED = ["wind.mean=13", "wind.turbulence_intensity=0.08"]  # later settings win


def _core_rate(cfg: dict[str, Any]) -> float:
    """Samples/s of the plant core alone over the scenario: only its calls are timed, the PI
    controller that keeps it at rated speed is not."""
    from hawt_controller.closed_loop import make_controller
    from hawt_plant_sim.plant import make_plant

    plant, ctrl = make_plant(cfg), make_controller(cfg)
    clock = time.perf_counter
    spent = 0.0
    for _ in range(plant.n_steps):
        t0 = clock()
        om = plant.rotor_speed()
        t1 = clock()
        theta = ctrl.step(om)
        t2 = clock()
        plant.complete(theta)
        spent += (t1 - t0) + (clock() - t2)
    return plant.n_steps / spent


def _loop_rate(cfg: dict[str, Any]) -> float:
    """Samples/s of the offline closed loop."""
    from hawt_controller.closed_loop import simulate

    t0 = time.perf_counter()
    n = len(simulate(cfg)["time"])
    return n / (time.perf_counter() - t0)


def bench_plant(duration: float = 600.0, repeats: int = 3) -> dict[str, Any]:
    """Median samples/s and real-time factors of both plants, core and closed loop."""
    from hawt_common.config import load_scenario
    from hawt_plant_sim.plant import make_plant

    cfgs = {
        m: load_scenario(None, [*SETS, f"duration={duration}", f"plant.model={m}"])
        for m in ("linear", "nonlinear")
    }
    cfgs["nonlinear_rated"] = load_scenario(
        None, [*SETS, *RATED, f"duration={duration}", "plant.model=nonlinear"]
    )
    make_plant(load_scenario(None, [*SETS, "duration=1", "plant.model=nonlinear"]))  # compile
    rates: dict[str, list[float]] = {}
    for _ in range(repeats):
        for m, cfg in cfgs.items():
            rates.setdefault(f"core_{m}", []).append(_core_rate(cfg))
            rates.setdefault(f"loop_{m}", []).append(_loop_rate(cfg))
    Ts = cfgs["linear"]["sample_time"]
    out: dict[str, Any] = {"duration_s": duration, "repeats": repeats}
    for key, vals in rates.items():
        med = statistics.median(vals)
        out[f"{key}_samples_per_s"] = med
        out[f"{key}_realtime_factor"] = med * Ts
    out["core_nonlinear_per_linear"] = (
        out["core_nonlinear_samples_per_s"] / out["core_linear_samples_per_s"]
    )
    out["substep_s"] = cfgs["nonlinear"]["plant"]["substep"]
    out["target_realtime_factor"] = TARGET_RTF
    out["target_met"] = (
        min(out["core_nonlinear_realtime_factor"], out["core_nonlinear_rated_realtime_factor"])
        >= TARGET_RTF
    )
    return out


def main() -> int:
    """Measure and write bench/results/plant.json; status 1 if the target is missed."""
    from bench_results import write_results

    data = bench_plant()
    write_results("plant", data)
    return 0 if data["target_met"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
