"""IMM estimator node: pitch-actuator gain or delay and wind speed from the measurement topics (7).

One node runs one IMM bank, chosen by the ROS parameter ``kind`` ("gain" | "delay", default
"gain"); a gain and a delay node can run side by side in one namespace (:mod:`.topics`). Inputs,
pairing and the latched alarm come from :class:`~hawt_fdi_common.estimator_node.EstimatorNode`.

The node is named ``imm_<kind>``. The name has to be chosen before the node exists, so it is
taken from ``parameter_overrides`` (in-process) or, in :func:`main`, from the command line
(``-p kind:=...``); the launcher also remaps ``__node`` explicitly. The ``kind`` actually used is
always the declared parameter, read once the node exists (:attr:`IMMNode.kind`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

from hawt_common.node_base import Turbine
from hawt_common.runtime import run_nodes
from hawt_fdi_common.estimator import Output
from hawt_fdi_common.estimator_node import EstimatorNode, labelled_array
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from std_msgs.msg import Float64, Float64MultiArray

from hawt_common import topics as T
from hawt_fdi_imm.estimator import IMMEstimator
from hawt_fdi_imm.imm import IMMError
from hawt_fdi_imm.topics import imm_topics

DEFAULT_KIND = "gain"
KINDS = ("gain", "delay")


def kind_override(parameter_overrides: list[Parameter] | None) -> str | None:
    """The ``kind`` among explicit parameter overrides, if any."""
    for p in parameter_overrides or ():
        if p.name == "kind":
            return str(p.value)
    return None


def kind_from_args(args: list[str] | None) -> str | None:
    """The ``kind`` given on a command line as ``--ros-args ... -p [node:]kind:=X``, if any.

    The last one wins."""
    argv = list(sys.argv if args is None else args)
    kind = None
    in_ros = False
    for i, a in enumerate(argv):
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a in ("-p", "--param") and i + 1 < len(argv):
            name, sep, value = argv[i + 1].partition(":=")
            if sep and name.rpartition(":")[2] == "kind":
                kind = value.strip().strip("'\"")
    return kind


@dataclass(frozen=True)
class ImmOutputs:
    """One turbine's IMM output publishers, with its bank's estimate key and mode names."""

    estimate: Publisher
    wind: Publisher
    probabilities: Publisher
    estimate_key: str
    mode_names: list[str]


class IMMNode(EstimatorNode):
    """One IMM bank ('gain' or 'delay') as a node: estimate, wind speed, probabilities, alarm."""

    def __init__(self, cfg: dict[str, Any] | None = None, **kwargs: Any) -> None:
        hint = kind_override(kwargs.get("parameter_overrides")) or DEFAULT_KIND
        super().__init__(f"imm_{hint}", cfg, **kwargs)  # reads self.alarm_topic -> self.kind

    def make_estimator(self, cfg: dict[str, Any]) -> IMMEstimator:
        """The IMM bank of this node's kind for a scenario."""
        return IMMEstimator.from_config(cfg, self.kind)

    def make_outputs(self, turbine: Turbine, estimator: IMMEstimator) -> ImmOutputs:
        """A turbine's estimate, wind speed and mode probability publishers, and its bank's
        estimate key and mode names (a farm's turbines may run different banks)."""
        topics = imm_topics(self.kind)
        return ImmOutputs(
            self.publisher(topics["estimate"], Float64, turbine),
            self.publisher(topics["wind"], Float64, turbine),
            self.publisher(topics["probabilities"], Float64MultiArray, turbine),
            estimator.estimate_key,
            list(estimator.mode_names),
        )

    @property
    def kind(self) -> str:
        """The declared ``kind`` parameter (declared on first use: while the base class builds)."""
        if not self.has_parameter("kind"):
            kind = self.declare_parameter("kind", DEFAULT_KIND).value
            if kind not in KINDS:
                raise IMMError(f"parameter kind: expected 'gain' or 'delay', found {kind!r}")
        return self.get_parameter("kind").value

    @property
    def alarm_topic(self) -> T.Topic:  # type: ignore[override]
        """The alarm topic of this kind."""
        return imm_topics(self.kind)["alarm"]

    def publish_output(self, outputs: ImmOutputs, out: Output) -> None:
        """Publish the estimate, the wind speed and the labelled mode probabilities."""
        v = out.values
        outputs.estimate.publish(Float64(data=v[outputs.estimate_key]))
        outputs.wind.publish(Float64(data=v["wind_speed"]))
        p = [v[f"p_{j}"] for j in range(len(outputs.mode_names))]
        outputs.probabilities.publish(labelled_array(p, outputs.mode_names))


def main(args: list[str] | None = None) -> int:
    """Run one IMM node; ``-p kind:=gain|delay`` on the command line picks the bank."""
    kind = kind_from_args(args)
    overrides = [Parameter("kind", value=kind)] if kind is not None else []
    return run_nodes(lambda ctx: [IMMNode(context=ctx, parameter_overrides=overrides)], args)


if __name__ == "__main__":
    raise SystemExit(main())
