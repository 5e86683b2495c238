"""hawt bench farm's bookkeeping (no ROS): process kinds, the loop's CPU rate, the report."""

from __future__ import annotations

import lab_paths  # noqa: F401  (bench/ on sys.path)
import pytest
from bench_farm import ProcessSampler, _kind
from bench_report import farm_section


def test_the_kind_of_a_supervised_node_process():
    child = ["python", "-m", "hawt_bringup.child", "hawt_fdi_imm.imm_node", "--ros-args"]
    assert _kind([*child, "-p", "kind:=delay"]) == "imm_node:delay"
    assert _kind(["python", "-m", "hawt_bringup.child", "hawt_plant_sim.plant_node"]) == (
        "plant_node"
    )
    assert _kind(["/usr/bin/python3", "x.py"]) == "python3"


def test_the_loop_cpu_rate_is_the_slope_inside_the_window():
    s = ProcessSampler()
    # start-up burns 5 s of CPU, then the loop 0.25 s per wall second
    s.timeline = [(0.0, {"kf": 0.0}), (1.0, {"kf": 5.0})]
    s.timeline += [(1.0 + t, {"kf": 5.0 + 0.25 * t}) for t in range(1, 21)]
    assert s.rates(3.0, 20.0)["kf"] == pytest.approx(0.25)
    assert s.rates(0.0, 21.0)["kf"] > 0.25  # the start-up counted in
    assert s.rates(30.0, 40.0) == {}  # no samples in the window


def _trial(n: int, realtime: bool, p99: float | None) -> dict:
    return {
        "turbines": n,
        "realtime": realtime,
        "missed_steps": 0 if realtime else 3,
        "alarm_latency_p50_ms": None if p99 is None else p99 / 2,
        "alarm_latency_p99_ms": p99,
        "cpu_share_per_turbine": 0.15,
        "rss_mib_per_turbine": 300.0,
        "load_average": (1.0, 1.0, 1.0),
        "loop_cpu_percent_per_kind": {"kf_node": 8.0},
    }


def test_the_farm_report_lists_every_trial_and_the_profile():
    farm = {
        "target_turbines": 100,
        "target_p99_ms": 50.0,
        "max_realtime_turbines": 4,
        "layouts": {
            "per_node": {"max_realtime_turbines": 2, "trials": [_trial(2, True, 40.0)]},
            "shared": {
                "max_realtime_turbines": 4,
                "trials": [_trial(4, True, 45.0), _trial(8, False, 150.0)],
            },
        },
        "profile": {
            "trial": _trial(4, True, 45.0),
            "busy_s": 7.5,
            "estimator_core_share": 0.04,
            "rclpy_publish_share": 0.2,
            "rclpy_take_share": 0.05,
            "executor_and_other_share": 0.71,
        },
    }
    text = "\n".join(farm_section(farm))
    assert "**4** turbines (target 100)" in text
    assert "| shared | 8 | no | 3 | 75.0 / 150.0 | 15.0 | 300 | 1.0 |" in text
    assert "| per_node | 2 | yes | 0 | 20.0 / 40.0 |" in text
    assert "estimator core 4 %" in text and "kf_node 8" in text
    assert farm_section(None) == []
