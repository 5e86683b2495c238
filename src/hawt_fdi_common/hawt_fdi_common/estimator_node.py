"""Shared ROS shell of the estimator nodes: inputs, pairing, outputs by the kind's layout, alarms.

Subscribes to the topics of the kind's inputs (:mod:`hawt_fdi_common.inputs`: the measurements
and the controller's command), pairs them by exact stamp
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

from collections.abc import Callable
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
from hawt_fdi_common.inputs import VELOCITY, Input, by_topic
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


def labelled_array(values: list[float], labels: list[str]) -> Float64MultiArray:
    """A ``Float64MultiArray`` of ``values`` whose single dimension is labelled 'a,b,...'."""
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=",".join(labels), size=len(values), stride=len(values))
    ]
    msg.data = [float(v) for v in values]
    return msg


MESSAGE_TYPES = {T.ROTOR_SPEED.type: JointState, T.TOWER_ACCELERATION.type: Imu}


def read_input(msg: Any, inp: Input) -> float:
    """``inp``'s value in its topic's message: a JointState's joint (``inp.absent`` if the
    message has no such joint), or an Imu's nodding acceleration (``inp.absent`` in another
    frame than the contract's ``tower_top``)."""
    if inp.joint is None:
        return msg.linear_acceleration.x if msg.header.frame_id == T.TOWER_FRAME else inp.absent
    if inp.joint not in msg.name:
        return inp.absent
    return joint_value(msg, inp.joint, "velocity" if inp.field == VELOCITY else "position")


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
            warm_up(ch.estimator, self.record.inputs)  # compiled code loaded before 1st sample
            fields = {inp.name: i for i, inp in enumerate(self.record.inputs)}
            for topic, inputs in by_topic(self.record.inputs):
                entries = [(fields[inp.name], inp) for inp in inputs]
                self.subscribe(topic, MESSAGE_TYPES[topic.type], ch.on_message(entries),
                               ch.turbine)  # fmt: skip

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
        self.pairer = Pairer.from_config(turbine.cfg, len(node.record.inputs))
        self.estimator = node.make_estimator(turbine.cfg)
        self.status_name = node.status_name_of(turbine)
        self.alarm_pub = node.publisher(node.alarm_topic, DiagnosticArray, turbine)
        self.outputs = node.make_outputs(turbine, self.estimator)
        self.throttle = AlarmThrottle(ALARM_PERIOD_NS)

    def on_message(self, entries: list[tuple[int, Input]]) -> Callable[[Any], None]:
        """The callback of one input topic: each of its inputs (pairer index, record) read from
        the message into the pairer; the samples it releases are stepped."""
        add, process = self.pairer.add, self.process

        def callback(msg: Any) -> None:
            ACTIVITY.tick()
            stamp = stamp_ns(msg.header.stamp)
            for index, inp in entries:
                process(add(stamp, index, read_input(msg, inp)))

        return callback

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
