"""Controller node: measured rotor speed in, PI pitch command out, same stamp (lockstep).

With ``controller.excitation`` on, the command contains the excitation r(stamp)
(:mod:`hawt_controller.excitation`), which is also published on ``control/excitation``.
"""

from __future__ import annotations

from typing import Any

from hawt_common.messages import joint_state, joint_value, stamp_ns
from hawt_common.node_base import ScenarioNode, Turbine
from hawt_common.runtime import ACTIVITY, run_nodes
from sensor_msgs.msg import JointState

from hawt_common import topics as T
from hawt_controller.closed_loop import make_controller
from hawt_controller.excitation import excitation_from_config


class ControllerNode(ScenarioNode):
    """The PI pitch controller as a node: measured rotor speed in, pitch command out (for each
    turbine it serves: :attr:`~hawt_common.node_base.ScenarioNode.turbines`)."""

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__("controller", cfg, **kwargs)
        self.loops = [TurbineController(self, t) for t in self.turbines]
        self.when_ready(self._subscribe)

    def _subscribe(self) -> None:
        for loop in self.loops:
            self.subscribe(T.ROTOR_SPEED, JointState, loop.on_rotor_speed, loop.turbine)


class TurbineController:
    """One turbine's controller in a :class:`ControllerNode`: its core and publishers."""

    def __init__(self, node: ControllerNode, turbine: Turbine) -> None:
        self.node, self.turbine = node, turbine
        self.core = make_controller(turbine.cfg)
        self.excitation = excitation_from_config(turbine.cfg)
        on = self.excitation.enabled
        self.exc_pub = node.publisher(T.EXCITATION, JointState, turbine) if on else None
        self.pub = node.publisher(T.PITCH_COMMAND, JointState, turbine)

    def on_rotor_speed(self, msg: JointState) -> None:
        """Measured rotor speed [rad/s]: publish the pitch command [rad] with the same stamp
        (and, when on, the excitation it contains [rad] first)."""
        ACTIVITY.tick()
        stamp = stamp_ns(msg.header.stamp)
        before = self.core.rejected
        theta = self.core.step(
            joint_value(msg, T.ROTOR_JOINT, "velocity"), self.excitation.at(stamp)
        )
        if self.core.rejected != before:
            self.node.report_bad_input(
                stamp,
                "non-finite, missing or implausible rotor speed: holding the last pitch command",
                self.core.rejected,
                self.turbine,
            )
        if self.exc_pub is not None:
            self.exc_pub.publish(joint_state(stamp, T.PITCH_JOINT, position=self.core.excitation))
        self.pub.publish(joint_state(stamp, T.PITCH_JOINT, position=theta))


def main(args: list[str] | None = None) -> int:
    """Console script: run the controller node until interrupted."""
    return run_nodes(lambda ctx: [ControllerNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())
