"""The ROS graph reproduces the offline closed loop, records a complete bag, survives a lost
pitch."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_bag.summary import topic_series
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate

from hawt_bag import BagReader
from hawt_bringup.launch import launch

SIGNALS = {
    "measurements/rotor_speed": "rotor_speed",
    "measurements/tower_acceleration": "acc_nodding",
    "control/pitch_command": "pitch_command",
    "actuator/pitch": "pitch_applied",
    "truth/wind_speed": "wind_speed",
    "truth/pitch_gain": "pitch_gain",
}


def _scenario(duration: float = 20.0):
    return load_scenario(None, [f"duration={duration}", "faults.gain.start=10", "seed=5"])


@pytest.mark.parametrize(
    "in_process, executor",
    [
        (True, "single"),
        pytest.param(False, "single", marks=pytest.mark.slow),
        pytest.param(False, "events", marks=pytest.mark.slow),
    ],
    ids=["in-process", "processes", "processes-events-executor"],
)
def test_graph_reproduces_offline_simulation(tmp_path, monkeypatch, in_process, executor):
    monkeypatch.setenv(
        "HAWT_EXECUTOR", executor
    )  # the node processes inherit it; the recorder ignores it
    cfg = _scenario()
    res = launch(cfg, record=tmp_path / "bag", in_process=in_process)
    assert res.steps == 200
    ref = simulate(cfg)
    for topic, key in SIGNALS.items():
        t, v = topic_series(tmp_path / "bag", topic)
        assert len(v) == 200, topic  # one message per step, no gaps
        np.testing.assert_array_equal(t, ref.stamps_ns)  # log time = sample time
        assert np.max(np.abs(v - ref[key])) <= 1e-9, topic
    with BagReader(tmp_path / "bag") as r:
        assert r.complete
        assert "/clock" in r.topics()


def test_lost_pitch_is_held_counted_and_reported(ros_graph):
    from hawt_controller.controller_node import ControllerNode
    from hawt_controller.fault_injector_node import FaultInjectorNode
    from hawt_plant_sim.plant_node import PlantNode
    from sensor_msgs.msg import JointState

    class LossyInjector(FaultInjectorNode):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            actuator = self.actuators[0]  # subscribed once the node is ready
            inner = actuator.on_command

            def lossy(msg: JointState) -> None:
                if msg.header.stamp.sec == 1 and msg.header.stamp.nanosec == 0:
                    return  # drop the command of step 10
                inner(msg)

            actuator.on_command = lossy

    cfg = load_scenario(None, ["duration=3", "pitch_timeout=0.2"])
    ctx = ros_graph.context
    ros_graph.add(ControllerNode(cfg, context=ctx, namespace="/wt01"))
    ros_graph.add(LossyInjector(cfg, context=ctx, namespace="/wt01"))
    plant = ros_graph.add(PlantNode(cfg, context=ctx, namespace="/wt01"))
    assert ros_graph.spin_until(lambda: plant.done), "plant deadlocked on a lost pitch"
    assert plant.k == 30 and plant.missed == 1
