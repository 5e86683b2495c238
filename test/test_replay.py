"""Replay gives exactly the live node's estimates; bad bags give a clear error, no traceback."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hawt_bringup.bag import BagWriter
from hawt_bringup.bag_summary import topic_series
from hawt_bringup.cdr import encode_float64
from hawt_bringup.launch import launch
from hawt_bringup.replay import ReplayError, replay
from hawt_plant_sim.config import load_scenario


@pytest.fixture(scope="module")
def live_bag(tmp_path_factory):
    cfg = load_scenario(None, ["duration=40", "faults.gain.start=20", "estimators.kf.enabled=true", "seed=4"])
    bag = tmp_path_factory.mktemp("live") / "bag"
    launch(cfg, record=bag, in_process=False)
    return cfg, bag


def test_replay_equals_live_to_the_last_bit(live_bag, tmp_path):
    cfg, bag = live_bag
    st = replay(bag, "kf", cfg, tmp_path / "out")
    assert st.samples == 400
    for topic in ("fdi/kf/pitch_gain", "fdi/kf/wind_speed", "fdi/kf/pitch_gain_std"):
        t_live, v_live = topic_series(bag, topic)
        t_rep, v_rep = topic_series(tmp_path / "out", topic)
        assert len(v_live) == 400
        np.testing.assert_array_equal(v_live, v_rep)
        np.testing.assert_array_equal(t_rep, np.arange(400) * 100_000_000)
    assert np.all(np.isfinite(v_live))


def test_missing_topic_and_wrong_type(tmp_path):
    cfg = load_scenario(None)
    with BagWriter(tmp_path / "b1") as w:
        w.add_topic("/wt01/measurements/rotor_speed", "sensor_msgs/msg/JointState", "stream")
        w.add_topic("/wt01/truth/wind_speed", "std_msgs/msg/Float64", "stream")
        w.write("/wt01/truth/wind_speed", 0, encode_float64(1.0))
    with pytest.raises(ReplayError, match="no topic"):
        replay(tmp_path / "b1", "kf", cfg, tmp_path / "o1")
    with BagWriter(tmp_path / "b2") as w:
        for name, typ in [("measurements/rotor_speed", "std_msgs/msg/Float64"), ("measurements/tower_acceleration", "sensor_msgs/msg/Imu"),
                          ("control/pitch_command", "sensor_msgs/msg/JointState")]:
            w.add_topic(f"/wt01/{name}", typ, "stream")
    with pytest.raises(ReplayError, match="expected type sensor_msgs/msg/JointState"):
        replay(tmp_path / "b2", "kf", cfg, tmp_path / "o2")


def test_cli_on_corrupt_bag_exits_2_without_traceback(tmp_path):
    d = tmp_path / "bad"
    d.mkdir()
    (d / "bad_0.mcap").write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 10)
    r = subprocess.run([sys.executable, "-m", "hawt_bringup.cli", "replay", str(d), "--estimator", "kf"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "hawt replay:" in r.stderr
