"""Live-graph benchmarks: end-to-end latency in real-time pacing, throughput as fast as possible.

Latency of sample k = reception time (in a probe node) of an estimator's output for sample k
minus the source (publication) timestamp of the measurement ``measurements/rotor_speed`` of
sample k. Outputs are matched to samples by order, aligned at the last sample (the probe may join
after the first samples), which is exact in real-time pacing where each sample is processed
before the next is published. Both times come from the same machine clock (DDS source timestamps
and ``time.time_ns``).
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from rclpy.context import Context
    from sensor_msgs.msg import Imu, JointState

    from hawt_bringup.launch import LaunchResult


def _probe(
    ctx: Context, ns: str, topics: dict[str, type], stop: threading.Event, got: dict[str, list[int]]
) -> None:
    """Spin a node in namespace ``ns`` until ``stop`` that appends to ``got`` the source times [ns]
    of the measurements and the reception times [ns] of ``topics`` (name -> message class)."""
    import rclpy
    from hawt_common.qos import profile
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu, JointState

    node = rclpy.create_node("latency_probe", context=ctx, namespace=ns)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def on_measure(_msg: JointState, info: dict[str, Any]) -> None:
        got["measurement"].append(int(info["source_timestamp"]))

    def on_tower(_msg: Imu, info: dict[str, Any]) -> None:
        got["tower"].append(int(info["source_timestamp"]))

    node.create_subscription(JointState, "measurements/rotor_speed", on_measure, profile("stream"))
    node.create_subscription(Imu, "measurements/tower_acceleration", on_tower, profile("stream"))
    for name, typ in topics.items():
        got[name] = []
        node.create_subscription(
            typ, name, lambda _m, name=name: got[name].append(time.time_ns()), profile("stream")
        )
    spin_until_set(ex, node, stop)


def spin_until_set(ex: Any, node: Any, stop: Any) -> None:
    """Spin ``node`` on ``ex`` until the event ``stop`` is set; then remove and destroy the node
    and shut the executor down (a probe's loop)."""
    try:
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()


def _latency_stats(start: np.ndarray, recv: np.ndarray) -> dict[str, Any]:
    """Samples and p50/p99/max latency [ms] of reception times ``recv`` after ``start`` [ns]."""
    n = min(len(start), len(recv))
    lat_ms = (recv[len(recv) - n :] - start[len(start) - n :]) / 1e6  # aligned at the last sample
    return {
        "samples": int(n),
        "p50_ms": float(np.percentile(lat_ms, 50)) if n else None,
        "p99_ms": float(np.percentile(lat_ms, 99)) if n else None,
        "max_ms": float(lat_ms.max()) if n else None,
    }


def _launch_probed(
    cfg: dict[str, Any], topics: dict[str, type], in_process: bool
) -> tuple[LaunchResult, dict[str, list[int]]]:
    """Launch the graph with the probe running in a thread (own context); return the launch
    result and the probe's times [ns] per topic ('measurement', 'tower' and ``topics``)."""
    import rclpy
    from hawt_common.runtime import init_context

    from hawt_bringup.launch import launch

    ctx = init_context()
    stop = threading.Event()
    got: dict[str, list[int]] = {"measurement": [], "tower": []}
    th = threading.Thread(
        target=_probe, args=(ctx, cfg["namespace"], topics, stop, got), daemon=True
    )
    th.start()
    time.sleep(1.0)
    try:
        res = launch(cfg, in_process=in_process)
        time.sleep(0.5)
    finally:
        stop.set()
        th.join(timeout=10)
        rclpy.shutdown(context=ctx)
    return res, got


def bench_latency(
    duration: float = 60.0, in_process: bool = False, executor: str = "single"
) -> dict[str, Any]:
    """p50/p99 latency from measurement publication to each estimator's output, real-time pacing;
    ``executor``: the node processes' (``HAWT_EXECUTOR``, see hawt_common.runtime.make_executor)."""
    import os

    os.environ["HAWT_EXECUTOR"] = executor
    from hawt_common.config import load_scenario
    from std_msgs.msg import Float64, Float64MultiArray

    cfg = load_scenario(
        None,
        [
            f"duration={duration}",
            "pacing=realtime",
            "estimators.kf.enabled=true",
            "estimators.imm_gain.enabled=true",
            "estimators.imm_delay.enabled=true",
        ],
    )
    topics = {
        "fdi/kf/pitch_gain": Float64,
        "fdi/imm/gain/mode_probabilities": Float64MultiArray,
        "fdi/imm/delay/mode_probabilities": Float64MultiArray,
    }
    res, got = _launch_probed(cfg, topics, in_process)
    os.environ.pop("HAWT_EXECUTOR", None)
    out: dict[str, Any] = {
        "duration_s": duration,
        "steps": res.steps,
        "missed_steps": res.missed,
        "pacing": "realtime",
        "nodes": "one process" if in_process else "one process per node",
        "executor": executor,
    }
    meas = np.array(got["measurement"], dtype=np.int64)
    tower = np.array(got["tower"], dtype=np.int64)
    for name in topics:
        recv = np.array(got[name], dtype=np.int64)
        # from the rotor speed: includes the control loop (controller, injector) that must run
        # before the plant can publish the sample's tower acceleration (direct feed-through of
        # the pitch)
        out[name] = _latency_stats(meas, recv)
        # from the tower acceleration, the measurement that completes the sample: the estimator
        # alone
        out[name + " (from tower_acceleration)"] = _latency_stats(tower, recv)
    out["target_p99_ms"] = 10.0
    return out


def bench_graph(duration: float = 300.0) -> dict[str, Any]:
    """Steps per second with every node and the recorder running as fast as possible (processes)."""
    import tempfile
    from pathlib import Path

    from hawt_common.config import load_scenario

    from hawt_bringup.launch import launch

    cfg = load_scenario(
        None,
        [
            f"duration={duration}",
            "estimators.kf.enabled=true",
            "estimators.imm_gain.enabled=true",
            "estimators.imm_delay.enabled=true",
        ],
    )
    with tempfile.TemporaryDirectory() as tmp:
        res = launch(cfg, in_process=False, record=Path(tmp) / "bag")
    return {
        "steps": res.steps,
        "missed_steps": res.missed,
        "loop_steps_per_s": res.loop_steps_per_s,
        "launch_overhead_s": res.wall_s - res.loop_wall_s,
        "nodes": "plant, controller, fault_injector, kf, imm_gain, imm_delay, recorder",
    }
