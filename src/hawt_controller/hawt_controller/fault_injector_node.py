"""Fault-injector node: pitch command in, applied pitch (gain and Pade delay faults) out."""

from __future__ import annotations

from typing import Any

from hawt_common.config import clock_start_ns, sample_time_ns
from hawt_common.messages import joint_state, joint_value, stamp_ns
from hawt_common.node_base import ScenarioNode
from hawt_common.runtime import ACTIVITY, namespaced_nodes, run_nodes
from sensor_msgs.msg import JointState

from hawt_common import topics as T
from hawt_controller.injector import FaultInjector


class FaultInjectorNode(ScenarioNode):
    """The pitch actuator with its faults as a node: pitch command in, applied pitch out."""

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__("fault_injector", cfg, **kwargs)
        self.core = FaultInjector.from_config(self.cfg)
        self.dt_ns = sample_time_ns(self.cfg)
        self.t0_ns = clock_start_ns(self.cfg)  # stamps are clock.start + k Ts
        self.pub = self.publisher(T.PITCH_APPLIED, JointState)
        self.when_ready(lambda: self.subscribe(T.PITCH_COMMAND, JointState, self.on_command))

    def on_command(self, msg: JointState) -> None:
        """Pitch command [rad]: publish the applied pitch (implausible: hold the last command)."""
        ACTIVITY.tick()
        stamp = stamp_ns(msg.header.stamp)
        before = self.core.rejected
        k = (stamp - self.t0_ns) // self.dt_ns
        applied = self.core.step(k, joint_value(msg, T.PITCH_JOINT, "position"))
        if self.core.rejected != before:
            self.report_bad_input(
                stamp,
                "non-finite, missing or out-of-range pitch command: holding the last command",
                self.core.rejected,
            )
        self.pub.publish(joint_state(stamp, T.PITCH_JOINT, position=applied))


def main(args: list[str] | None = None) -> int:
    """Console script: run the fault injector node until interrupted."""
    return run_nodes(lambda ctx: namespaced_nodes(ctx, FaultInjectorNode), args)


if __name__ == "__main__":
    raise SystemExit(main())
