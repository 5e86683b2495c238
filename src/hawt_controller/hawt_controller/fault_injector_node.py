"""Fault-injector node: pitch command in, applied pitch (gain and Pade delay faults) out."""

from __future__ import annotations

from typing import Any

from hawt_common.clock import clock_start_ns
from hawt_common.config import sample_time_ns
from hawt_common.messages import joint_state, joint_value, stamp_ns
from hawt_common.node_base import ScenarioNode, Turbine
from hawt_common.runtime import ACTIVITY, run_nodes
from sensor_msgs.msg import JointState

from hawt_common import topics as T
from hawt_controller.injector import FaultInjector


class FaultInjectorNode(ScenarioNode):
    """The pitch actuator with its faults as a node: pitch command in, applied pitch out (for
    each turbine it serves: :attr:`~hawt_common.node_base.ScenarioNode.turbines`)."""

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__("fault_injector", cfg, **kwargs)
        self.actuators = [TurbineActuator(self, t) for t in self.turbines]
        self.when_ready(self._subscribe)

    def _subscribe(self) -> None:
        for act in self.actuators:
            self.subscribe(T.PITCH_COMMAND, JointState, act.on_command, act.turbine)


class TurbineActuator:
    """One turbine's faulty pitch actuator in a :class:`FaultInjectorNode`."""

    def __init__(self, node: FaultInjectorNode, turbine: Turbine) -> None:
        self.node, self.turbine = node, turbine
        self.core = FaultInjector.from_config(turbine.cfg)
        self.dt_ns = sample_time_ns(turbine.cfg)
        self.t0_ns = clock_start_ns(turbine.cfg)  # stamps are clock.start + k Ts
        self.pub = node.publisher(T.PITCH_APPLIED, JointState, turbine)

    def on_command(self, msg: JointState) -> None:
        """Pitch command [rad]: publish the applied pitch (implausible: hold the last command)."""
        ACTIVITY.tick()
        stamp = stamp_ns(msg.header.stamp)
        before = self.core.rejected
        k = (stamp - self.t0_ns) // self.dt_ns
        applied = self.core.step(k, joint_value(msg, T.PITCH_JOINT, "position"))
        if self.core.rejected != before:
            self.node.report_bad_input(
                stamp,
                "non-finite, missing or out-of-range pitch command: holding the last command",
                self.core.rejected,
                self.turbine,
            )
        self.pub.publish(joint_state(stamp, T.PITCH_JOINT, position=applied))


def main(args: list[str] | None = None) -> int:
    """Console script: run the fault injector node until interrupted."""
    return run_nodes(lambda ctx: [FaultInjectorNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())
