"""Shared ROS shell of the estimator nodes (KF and IMM): inputs, pairing, alarm publishing.

Subscribes to the measurements and the controller's command, pairs them by exact stamp
(:class:`~hawt_fdi_common.pairing.Pairer`), steps the estimator core once per sample in stamp order
and hands the :class:`~hawt_fdi_kf.estimator.Output` to the subclass to publish. The alarm is
published latched (RELIABLE + TRANSIENT_LOCAL, depth 1) on every change and once per second of
sample time otherwise, and the same status goes to /diagnostics with the input counters.

Boundary checks: an Imu not in the contract's frame ``tower_top`` or a JointState without the
contract's joint (``rotor`` / ``blade_pitch``) gives an implausible value (inf) that the
estimator's guard refuses (:mod:`hawt_fdi_common.guard`); stamps too far ahead of the last
released sample are dropped by the pairer (``dropped_future``) and never move its "now".
"""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from hawt_common.messages import diagnostic_array, joint_value, stamp_ns
from hawt_common.node_base import ScenarioNode
from hawt_common.runtime import ACTIVITY
from rclpy.publisher import Publisher
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from hawt_common import topics as T
from hawt_fdi_common.alarm import AlarmState, AlarmThrottle
from hawt_fdi_common.estimator import Output, Sample, warm_up
from hawt_fdi_common.pairing import Pairer

ALARM_PERIOD_NS = 1_000_000_000


def alarm_message(
    stamp: int, name: str, alarm: AlarmState, counters: dict[str, int] | None = None
) -> DiagnosticArray:
    """The alarm as a ``DiagnosticArray`` (its key values followed by the input counters);
    ``hardware_id``: the turbine, the namespace part of the name ('wt01' of 'wt01/kf_estimator')."""
    return diagnostic_array(
        stamp,
        name,
        alarm.level,
        alarm.message,
        alarm.key_values(counters),
        name.rpartition("/")[0],
    )


def contract_joint(msg: JointState, joint: str, field: str) -> float:
    """``field`` of ``joint`` (the contract's name); inf if the message has no such joint.

    A message in the wrong frame or with the wrong joint names becomes inf, which the
    estimator's guard refuses as implausible (alarm ``input_invalid``, ``rejected_inputs``): bag
    replay does the same (:mod:`hawt_analysis.replay`), so both give the same numbers. A joint
    that is present with a missing value stays NaN (missing)."""
    if joint not in msg.name:
        return math.inf
    return joint_value(msg, joint, field)


def labelled_array(values: list[float], labels: list[str]) -> Float64MultiArray:
    """A ``Float64MultiArray`` of ``values`` whose single dimension is labelled 'a,b,...'."""
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=",".join(labels), size=len(values), stride=len(values))
    ]
    msg.data = [float(v) for v in values]
    return msg


class EstimatorNode(ScenarioNode):
    """Subclasses set ``self.estimator`` and implement :meth:`publish_output`."""

    alarm_topic: T.Topic

    def __init__(self, name: str, cfg: dict[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(name, cfg, **kwargs)
        self.pairer = Pairer.from_config(self.cfg)
        self.estimator: Any = None
        self._alarm_pub = self.publisher(self.alarm_topic, DiagnosticArray)
        self._throttle = AlarmThrottle(ALARM_PERIOD_NS)
        self.when_ready(self._subscribe_inputs)

    def _subscribe_inputs(self) -> None:
        warm_up(self.estimator)  # compiled code loaded before the first sample arrives
        self.subscribe(T.ROTOR_SPEED, JointState, self.on_rotor_speed)
        self.subscribe(T.TOWER_ACCELERATION, Imu, self.on_tower)
        self.subscribe(T.PITCH_COMMAND, JointState, self.on_command)

    def float_publishers(self, topics: dict[str, T.Topic]) -> dict[str, Publisher]:
        """A ``Float64`` publisher for each topic, under the same keys."""
        return {key: self.publisher(topic, Float64) for key, topic in topics.items()}

    def on_rotor_speed(self, msg: JointState) -> None:
        """Measured rotor speed [rad/s] into the pairer; step the samples it releases."""
        ACTIVITY.tick()
        self.process(
            self.pairer.add_rotor_speed(
                stamp_ns(msg.header.stamp), contract_joint(msg, T.ROTOR_JOINT, "velocity")
            )
        )

    def on_tower(self, msg: Imu) -> None:
        """Measured nodding acceleration [m/s^2] into the pairer; step the released samples."""
        ACTIVITY.tick()
        x = msg.linear_acceleration.x if msg.header.frame_id == T.TOWER_FRAME else math.inf
        self.process(self.pairer.add_tower_acceleration(stamp_ns(msg.header.stamp), x))

    def on_command(self, msg: JointState) -> None:
        """Pitch command [rad] into the pairer; step the samples it releases."""
        ACTIVITY.tick()
        self.process(
            self.pairer.add_pitch_command(
                stamp_ns(msg.header.stamp), contract_joint(msg, T.PITCH_JOINT, "position")
            )
        )

    def process(self, samples: list[Sample]) -> None:
        """Step the estimator on each sample in order; publish its output and the alarm."""
        for sample in samples:
            out = self.estimator.step(sample)
            self.publish_output(out)
            self.publish_alarm(out)

    def publish_output(self, out: Output) -> None:
        """Publish the estimator's output of one sample (implemented by the subclass)."""
        raise NotImplementedError

    def counters(self) -> dict[str, int]:
        """The pairer's and the estimator's input counters."""
        return {**self.pairer.counters, **self.estimator.counters}

    def publish_alarm(self, out: Output) -> None:
        """Publish the alarm (latched topic and /diagnostics) when the throttle says it is due."""
        if self._throttle.due(out.stamp_ns, out.alarm):
            msg = alarm_message(out.stamp_ns, self.status_name, out.alarm, self.counters())
            self._alarm_pub.publish(msg)
            self._diag.publish(msg)
