"""The controller node on a live graph: a burst of absurd rotor speeds cannot drive it to inf."""

from __future__ import annotations

import math

import pytest

rclpy = pytest.importorskip("rclpy")

from hawt_common.config import load_scenario  # noqa: E402
from hawt_common.messages import joint_state, joint_value  # noqa: E402
from hawt_common.qos import profile  # noqa: E402
from hawt_controller.controller_node import ControllerNode  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from hawt_common import topics as T  # noqa: E402

NS = "/wt01ctl"
DT = 100_000_000


def test_burst_of_1e308_rotor_speeds_keeps_the_command_finite(ros_graph):
    cfg = load_scenario(None)
    ctrl = ros_graph.add(ControllerNode(cfg, context=ros_graph.context, namespace=NS))
    probe = ros_graph.add(Node("probe", context=ros_graph.context, namespace=NS))
    pub = probe.create_publisher(JointState, T.ROTOR_SPEED.name, profile(T.ROTOR_SPEED.qos))
    got: list[float] = []
    probe.create_subscription(
        JointState,
        T.PITCH_COMMAND.name,
        lambda m: got.append(joint_value(m, T.PITCH_JOINT, "position")),
        profile(T.PITCH_COMMAND.qos),
    )
    assert ros_graph.spin_until(lambda: pub.get_subscription_count() > 0, 20.0)
    speeds = [1.17, 1.18, 1.16] + [1e308] * 20 + [1.17, 1.16]
    for k, w in enumerate(speeds):
        pub.publish(joint_state(k * DT, T.ROTOR_JOINT, velocity=w))
    assert ros_graph.spin_until(lambda: len(got) == len(speeds), 20.0)
    assert all(math.isfinite(v) for v in got)
    assert got[3:23] == [got[2]] * 20  # held during the burst
    assert ctrl.loops[0].core.rejected == 20
    c = cfg["controller"]
    assert all(c["pitch_min"] <= v <= c["pitch_max"] for v in got)
