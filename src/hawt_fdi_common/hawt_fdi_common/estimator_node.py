"""Shared ROS shell of the estimator nodes: inputs, pairing, outputs by the kind's layout, alarms.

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
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from hawt_common.messages import diagnostic_array, joint_value, stamp_ns
from hawt_common.node_base import ScenarioNode, Turbine
from hawt_common.runtime import ACTIVITY
from rclpy.publisher import Publisher
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from hawt_common import topics as T
from hawt_fdi_common.alarm import AlarmState, AlarmThrottle
from hawt_fdi_common.estimator import Output, Sample, warm_up
from hawt_fdi_common.pairing import Pairer
from hawt_fdi_common.registry import EstimatorKind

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
    """One estimator of a registered kind for each turbine the node serves
    (:class:`EstimatorChannel`); it publishes what the kind's layout says, in its order.

    Subclasses set :attr:`record` (:mod:`hawt_fdi_common.registry`); the estimator, the alarm
    topic and the output topics all come from it."""

    record: EstimatorKind

    def __init__(
        self, cfg: dict[str, Any] | None = None, node_name: str | None = None, **kwargs: Any
    ) -> None:
        super().__init__(node_name or self.record.node_name, cfg, **kwargs)
        self.channels = [EstimatorChannel(self, t) for t in self.turbines]
        self.when_ready(self._subscribe_inputs)

    @property
    def alarm_topic(self) -> T.Topic:
        """The kind's alarm topic."""
        return self.record.alarm

    @property
    def estimator(self) -> Any:
        """The estimator of the first (in a one-turbine node: the) turbine."""
        return self.channels[0].estimator

    def _subscribe_inputs(self) -> None:
        for ch in self.channels:
            warm_up(ch.estimator)  # compiled code loaded before the first sample arrives
            self.subscribe(T.ROTOR_SPEED, JointState, ch.on_rotor_speed, ch.turbine)
            self.subscribe(T.TOWER_ACCELERATION, Imu, ch.on_tower, ch.turbine)
            self.subscribe(T.PITCH_COMMAND, JointState, ch.on_command, ch.turbine)

    def make_estimator(self, cfg: dict[str, Any]) -> Any:
        """The estimator core of one turbine's scenario."""
        return self.record.make_estimator(cfg)

    def make_outputs(self, turbine: Turbine, estimator: Any) -> NodeOutputs:
        """A turbine's Float64 publishers and its array publisher, by the kind's layout for
        ``estimator`` (a farm's turbines may run different IMM model sets)."""
        lay = self.record.layout(estimator)
        return NodeOutputs(
            {k: self.publisher(t, Float64, turbine) for k, t in lay.scalars.items()},
            self.publisher(lay.array, Float64MultiArray, turbine),
            lay.array_keys,
            list(lay.array_labels),
        )

    def publish_output(self, outputs: NodeOutputs, out: Output) -> None:
        """Publish one estimator output: the Float64 values, then the labelled array (last: the
        plant waits for it in fast pacing)."""
        for key, pub in outputs.scalars.items():
            pub.publish(Float64(data=out.values[key]))
        values = [out.values[k] for k in outputs.array_keys]
        outputs.array.publish(labelled_array(values, outputs.array_labels))


@dataclass(frozen=True)
class NodeOutputs:
    """One turbine's output publishers: Float64 by value key, the array, its keys and labels."""

    scalars: dict[str, Publisher]
    array: Publisher
    array_keys: tuple[str, ...]
    array_labels: list[str]


class EstimatorChannel:
    """One turbine's estimator in an :class:`EstimatorNode`: its pairer, core, alarm throttle
    and publishers; the node's subscriptions to that turbine's inputs call it."""

    def __init__(self, node: EstimatorNode, turbine: Turbine) -> None:
        self.node, self.turbine = node, turbine
        self.pairer = Pairer.from_config(turbine.cfg)
        self.estimator = node.make_estimator(turbine.cfg)
        self.status_name = node.status_name_of(turbine)
        self.alarm_pub = node.publisher(node.alarm_topic, DiagnosticArray, turbine)
        self.outputs = node.make_outputs(turbine, self.estimator)
        self.throttle = AlarmThrottle(ALARM_PERIOD_NS)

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
            self.node.publish_output(self.outputs, out)
            self.publish_alarm(out)

    def counters(self) -> dict[str, int]:
        """The pairer's and the estimator's input counters."""
        return {**self.pairer.counters, **self.estimator.counters}

    def publish_alarm(self, out: Output) -> None:
        """Publish the alarm (latched topic and /diagnostics) when the throttle says it is due."""
        if self.throttle.due(out.stamp_ns, out.alarm):
            msg = alarm_message(out.stamp_ns, self.status_name, out.alarm, self.counters())
            self.alarm_pub.publish(msg)
            self.node._diag.publish(msg)
