"""The synthetic FDI side of ``hawt bench scada``: one process publishing a slice of turbines.

``python bench/bench_scada_publisher.py --first 1 --count 50 --rate 10 --change-period 2
--duration 60`` publishes, for turbines ``wt001``..``wt050``, at ``rate`` Hz: the rotor speed,
the KF's wind, sigma and its standard deviation, and the KF alarm (latched ``state`` QoS). The
alarm's level flips OK <-> ERROR once per ``change_period`` s, the turbines staggered over the
period. The messages are built once (two alarm messages per turbine, one OK and one ERROR) and
only their stamps change, so that one process drives 50 turbines at 10 Hz with CPU to spare.

Every message of a tick carries ``CLOCK_MONOTONIC`` at its publication (ns, the same clock in
every process of the host) as its stamp; the bridge serves the stamp as the OPC UA source
timestamp, so the benchmark's client measures the latency of each level change from the source
timestamp of its data-change notification alone, without talking to the publishers.
"""

from __future__ import annotations

import argparse
import time

from diagnostic_msgs.msg import DiagnosticArray
from hawt_common.messages import diagnostic_array, joint_state
from hawt_common.qos import profile
from hawt_common.runtime import init_context, shutdown
from hawt_common.stop_signals import StopFlag, install_signal_handlers
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hawt_common import messages as M


def turbine_names(first: int, count: int) -> list[str]:
    """``wt001``-style names of turbines ``first`` .. ``first + count - 1``."""
    return [f"wt{i:03d}" for i in range(first, first + count)]


def alarm_pair(name: str) -> tuple[DiagnosticArray, DiagnosticArray]:
    """The turbine's OK and ERROR KF alarm messages (stamps set at publication)."""
    ok = {"fault_type": "none", "estimate": "1.0", "onset_time": "", "level": "OK"}
    err = {"fault_type": "pitch_gain", "estimate": "0.6", "onset_time": "1.000", "level": "ERROR"}
    return (
        diagnostic_array(0, f"{name}/kf", 0, "bench", ok),
        diagnostic_array(0, f"{name}/kf", 2, "bench", err),
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bench_scada_publisher", description=__doc__)
    p.add_argument("--first", type=int, default=1)
    p.add_argument("--count", type=int, default=10)
    p.add_argument("--total", type=int, default=None, help="turbines over all publishers")
    p.add_argument("--rate", type=float, default=10.0)
    p.add_argument("--change-period", type=float, default=2.0)
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--changes", default=None, help="file: 'turbine stamp_ns level' a change")
    return p


def _turbines(node: Node, first: int, count: int, period: int, total: int) -> list[tuple]:
    """Per turbine: (stagger offset, rotor speed publisher and message, the KF float publishers
    and messages, the alarm publisher and its OK/ERROR messages)."""
    turbines = []
    for i, n in enumerate(turbine_names(first, count)):
        rot = joint_state(0, "rotor", velocity=1.2)
        floats = [Float64(data=v) for v in (14.0, 0.99, 0.01)]
        turbines.append((
            (first - 1 + i) * period // total,  # stagger over the period
            node.create_publisher(JointState, f"/{n}/measurements/rotor_speed", 10), rot,
            [node.create_publisher(Float64, f"/{n}/fdi/kf/{t}", 10)
             for t in ("wind_speed", "pitch_gain", "pitch_gain_std")], floats,
            node.create_publisher(DiagnosticArray, f"/{n}/fdi/kf/alarm", profile("state")),
            alarm_pair(n),
        ))  # fmt: skip
    return turbines


def main(argv: list[str] | None = None) -> int:
    """Publish until ``duration`` s have passed or a stop signal."""
    args = _parser().parse_args(argv)
    total = args.total or args.count
    period = max(1, round(args.rate * args.change_period))  # ticks per level change
    flag = StopFlag()
    install_signal_handlers(flag)
    ctx = init_context()
    ex = SingleThreadedExecutor(context=ctx)
    node = Node("bench_fdi", context=ctx)
    ex.add_node(node)
    turbines = _turbines(node, args.first, args.count, period, total)
    k = 0
    names = turbine_names(args.first, args.count)
    shown = [-1] * len(turbines)
    changes: list[str] = []  # 'turbine stamp_ns level' of every level change published

    def tick() -> None:
        nonlocal k
        k += 1
        for i, (offset, rot_pub, rot, float_pubs, floats, alarm_pub, alarms) in enumerate(turbines):
            stamp = M.to_time(time.monotonic_ns())
            rot.header.stamp = stamp
            rot_pub.publish(rot)
            for pub, msg in zip(float_pubs, floats, strict=True):
                pub.publish(msg)
            level = ((k + offset) // period) % 2
            msg = alarms[level]
            now = time.monotonic_ns()
            msg.header.stamp = M.to_time(now)
            alarm_pub.publish(msg)
            if level != shown[i]:
                if shown[i] >= 0:
                    changes.append(f"{names[i]} {now} {2 * level}\n")  # Level 0 or 2
                shown[i] = level

    node.create_timer(1.0 / args.rate, tick)
    t_end = time.monotonic() + args.duration
    try:
        while not flag and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
    finally:
        shutdown(ex, [node], ctx)
        if args.changes:
            with open(args.changes, "w", encoding="utf-8") as f:
                f.writelines(changes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
