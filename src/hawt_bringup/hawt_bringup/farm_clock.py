"""The clock master of a farm: one /clock for every turbine, the plants step in lockstep on it.

In a farm (``hawt launch --turbines N``) no plant publishes /clock; each plant publishes its step
k when this node publishes /clock = t_k (``clock.start`` + k·Ts) and completes it with the tower
accelerations stamped t_k. Fast pacing: /clock moves to t_{k+1} once every turbine's tower
acceleration of step k arrived and every estimator's last output of step k (the ``sync_topics``,
as the single plant waits for them) was published, so each headerless output is recorded at its
own turbine's sample time; an estimator output missing for ``pitch_timeout`` s is given up
(``late_estimator_steps``). Real-time pacing: /clock moves at 10 Hz wall clock; a plant whose
pitch is late holds the last one (each plant counts its missed steps).

Parameters: ``turbines`` (namespaces), ``sync_topics`` (absolute names), ``stats_file``.
"""

from __future__ import annotations

import json
import time
from typing import Any

from hawt_common.clock import clock_start_ns
from hawt_common.config import n_steps, sample_time_ns
from hawt_common.messages import diagnostic_array, stamp_ns, to_time
from hawt_common.node_base import ScenarioNode
from hawt_common.qos import no_event_handlers, profile
from hawt_common.runtime import ACTIVITY, run_until_done
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64MultiArray

from hawt_common import topics as T

SETTLE_S = 0.3  # wall time between "every plant follows /clock" and t_0 (discovery settles)


class FarmClockNode(ScenarioNode):
    """Publishes the farm's /clock and advances it when every turbine completed the step."""

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__("farm_clock", cfg, **kwargs)
        self.plants = [ns for ns in self.declare_parameter("turbines", [""]).value if ns]
        sync = [n for n in self.declare_parameter("sync_topics", [""]).value if n]
        self.stats_file = self.declare_parameter("stats_file", "").value
        self.dt_ns = sample_time_ns(self.cfg)
        self.t0_ns = clock_start_ns(self.cfg)
        self.n = n_steps(self.cfg)
        self.realtime = self.cfg["pacing"] == "realtime"
        self.timeout = self.cfg["pitch_timeout"]
        self.pub_clock = self.publisher(T.CLOCK, ClockMsg)
        self.completed = {ns: -1 for ns in self.plants}  # last step each turbine completed
        self.tower_subs = [
            self.create_subscription(
                Imu,
                T.resolve(ns, T.TOWER_ACCELERATION),
                lambda m, ns=ns: self.on_tower(ns, m),
                profile(T.TOWER_ACCELERATION.qos),
                **no_event_handlers("subscription"),  # 4 per turbine: see no_event_handlers
            )
            for ns in self.plants
        ]
        self.sync_counts = {name: 0 for name in sync}
        for name in sync:
            self.create_subscription(
                Float64MultiArray,
                name,
                lambda _m, n=name: self.on_sync(n),
                profile("stream"),
                **no_event_handlers("subscription"),
            )
        self.k = -1  # the step /clock shows (-1: not started)
        self.done = False
        self.late_estimators = 0
        self.behind = 0  # real time: ticks at which some turbine had not completed the step
        self.since = 0.0
        self.t_start = 0.0
        self.t_first = 0.0
        self.t_done = 0.0
        period = self.cfg["sample_time"] if self.realtime else 0.01
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = self.create_timer(period, self.on_tick, clock=steady)

    @property
    def hardware_id(self) -> str:
        """The clock master's diagnostics are the farm's."""
        return "farm"

    def plants_following(self) -> bool:
        """Whether /clock matched its subscribers (every plant subscribes once its graph is
        ready) and every turbine publishes its tower accelerations."""
        return self.ready and all(s.get_publisher_count() >= 1 for s in self.tower_subs)

    def on_tick(self) -> None:
        """Start once every plant follows; real time: advance; fast: give up late outputs."""
        now = time.monotonic()
        if self.done:
            self.timer.cancel()
            return
        if self.k < 0:
            if not self.plants_following():
                return
            if self.t_start == 0.0:
                self.t_start = now + SETTLE_S
            if now >= self.t_start:
                self.t_first = now
                self.publish_clock(0)
            return
        if self.realtime:
            if not self.step_complete():
                self.behind += 1
            if self.k + 1 >= self.n:
                self.finish()
            else:
                self.publish_clock(self.k + 1)
        elif self.plants_complete() and now - self.since > self.timeout:
            self.late_estimators += 1
            self.get_logger().warning(
                f"estimator outputs of step {self.k} missing: advancing without them"
            )
            for name, count in self.sync_counts.items():
                self.sync_counts[name] = max(count, self.k + 1)
            self.advance()

    def publish_clock(self, k: int) -> None:
        """/clock = t_k."""
        self.k = k
        self.since = time.monotonic()
        self.pub_clock.publish(ClockMsg(clock=to_time(self.t0_ns + k * self.dt_ns)))
        if k % 10 == 0:
            self.publish_diagnostics()

    def plants_complete(self) -> bool:
        """Whether every turbine completed step k."""
        return all(c >= self.k for c in self.completed.values())

    def step_complete(self) -> bool:
        """Whether every turbine and every synced estimator output completed step k."""
        return self.plants_complete() and all(c > self.k for c in self.sync_counts.values())

    def on_tower(self, ns: str, msg: Imu) -> None:
        """A turbine's tower accelerations: it completed that step."""
        ACTIVITY.tick()
        k = (stamp_ns(msg.header.stamp) - self.t0_ns) // self.dt_ns
        self.completed[ns] = max(self.completed[ns], k)
        self.advance_if_complete()

    def on_sync(self, name: str) -> None:
        """An estimator's last output of a sample."""
        ACTIVITY.tick()
        self.sync_counts[name] += 1
        self.advance_if_complete()

    def advance_if_complete(self) -> None:
        """Fast pacing: the next /clock once step k is complete everywhere."""
        if not self.realtime and self.k >= 0 and not self.done and self.step_complete():
            self.advance()

    def advance(self) -> None:
        """/clock to the next step, or the end of the run."""
        if self.k + 1 >= self.n:
            self.finish()
        else:
            self.publish_clock(self.k + 1)

    def finish(self) -> None:
        """The last step is done: statistics and a final diagnostic."""
        self.done = True
        self.t_done = time.monotonic()
        self.publish_diagnostics()
        if self.stats_file:
            with open(self.stats_file, "w") as fh:
                json.dump(self.loop_stats(), fh)

    def loop_stats(self) -> dict:
        """Steps, late estimator steps and the wall time of the loop (start-up excluded)."""
        return {
            "steps": self.k + 1,
            "late_estimator_steps": self.late_estimators,
            "behind_ticks": self.behind,
            "loop_wall_s": self.t_done - self.t_first,
        }

    def publish_diagnostics(self) -> None:
        """The farm clock's progress on /diagnostics."""
        values = {
            "steps": str(self.k + 1),
            "turbines": str(len(self.plants)),
            "late_estimator_steps": str(self.late_estimators),
            "behind_ticks": str(self.behind),
            "done": str(self.done).lower(),
        }
        level = 1 if self.late_estimators or self.behind else 0
        text = f"step {self.k} of {self.n}, {len(self.plants)} turbines"
        stamp = self.t0_ns + max(self.k, 0) * self.dt_ns
        self._diag.publish(
            diagnostic_array(stamp, "farm/farm_clock", level, text, values, self.hardware_id)
        )


def main(args: list[str] | None = None) -> int:
    """Console script: run the farm clock until the scenario is simulated."""
    return run_until_done(lambda ctx: [FarmClockNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())
