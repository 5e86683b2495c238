"""Replay gives exactly the live node's estimates; bad bags give a clear error, no traceback."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from hawt_analysis.replay import ReplayError, encode_alarm, estimator_kind, replay
from hawt_bag.cdr import encode_float64, encode_imu, encode_joint_state
from hawt_bag.summary import topic_series
from hawt_common.config import load_scenario
from hawt_fdi_common.alarm import ERROR, OK, WARN, AlarmState
from hawt_fdi_common.registry import kind_names

from hawt_bag import BagReader, BagWriter


def alarm_cdr(stamp: int, name: str, alarm, counters: dict[str, int]) -> bytes:
    """The live node's alarm DiagnosticArray, serialized by rclpy (encode_alarm's reference)."""
    from hawt_fdi_common.estimator_node import alarm_message
    from rclpy.serialization import serialize_message

    return bytes(serialize_message(alarm_message(stamp, name, alarm, counters)))


# live_bag: test/conftest.py, one launch with every estimator for the replay tests


@pytest.mark.slow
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
        np.testing.assert_array_equal(
            t_live, np.arange(400) * 100_000_000
        )  # recorded at the sample's time
    assert np.all(np.isfinite(v_live))
    # every output message payload byte for byte (the alarms are
    # checked against rclpy's serialization in test_alarm_encoder_equals_rclpy: the live recording
    # can miss the last latched one and carries input counters that depend on the arrival order)
    with BagReader(bag) as live, BagReader(tmp_path / "out") as rep:
        for topic in (
            "/wt01/fdi/kf/innovation",
            "/wt01/fdi/kf/wind_speed_std",
            "/wt01/fdi/kf/pitch_gain",
            "/wt01/fdi/kf/wind_speed",
        ):
            a = [d for _, _, _, d in live.messages([topic])]
            b = [d for _, _, _, d in rep.messages([topic])]
            assert len(a) == 400 and a == b, topic


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["gain", "delay"])
def test_imm_replay_equals_live_to_the_last_bit(live_bag, tmp_path, kind):
    """hawt replay --estimator imm_gain|imm_delay: every estimate and probability payload equals
    the live node's, byte for byte, at the same log times."""
    cfg, bag = live_bag
    assert cfg["estimators"][f"imm_{kind}"]["enabled"]
    st = replay(bag, f"imm_{kind}", cfg, tmp_path / "out")
    assert st.samples == 400
    with BagReader(bag) as live, BagReader(tmp_path / "out") as rep:
        for topic in (
            f"/wt01/fdi/imm/pitch_{kind}",
            f"/wt01/fdi/imm/{kind}/wind_speed",
            f"/wt01/fdi/imm/{kind}/mode_probabilities",
        ):
            a = [(t, d) for _, _, t, d in live.messages([topic])]
            b = [(t, d) for _, _, t, d in rep.messages([topic])]
            assert len(a) == 400 and a == b, topic


def _same_diagnostics(a: bytes, b: bytes) -> bool:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    return len(a) == len(b) and deserialize_message(a, DiagnosticArray) == deserialize_message(
        b, DiagnosticArray
    )


def test_alarm_encoder_equals_rclpy():
    """Same length and fields as rclpy's serialization (whose padding bytes are uninitialized;
    ours are 0)."""
    states = [
        AlarmState(),
        AlarmState(WARN, "pitch_gain", 0.7123456, 12.3, "CUSUM 3.21 > 2.00", "cusum"),
        AlarmState(ERROR, "pitch_gain", 0.5, 155.2, "sigma_hat 0.500 < 0.8", "threshold"),
        AlarmState(OK, "none", float("nan"), None, "no fault \u00e9", "derivative"),
    ]
    counters = [{}, {"released": 3000, "samples": 12, "resets": 0}, {"a": 1, "bb": 22, "ccc": 333}]
    for k, st in enumerate(states):
        for name in ("wt01/kf_estimator", "x", "ab", "abc"):
            for c in counters:
                stamp = 1_234_567_890_123 + 7 * k
                ours = encode_alarm(stamp, name, st, c)
                assert _same_diagnostics(ours, alarm_cdr(stamp, name, st, c))
                assert ours == encode_alarm(stamp, name, st, c)  # deterministic


def test_missing_topic_and_wrong_type(tmp_path):
    cfg = load_scenario(None)
    with BagWriter(tmp_path / "b1") as w:
        w.add_topic("/wt01/measurements/rotor_speed", "sensor_msgs/msg/JointState", "stream")
        w.add_topic("/wt01/truth/wind_speed", "std_msgs/msg/Float64", "stream")
        w.write("/wt01/truth/wind_speed", 0, encode_float64(1.0))
    with pytest.raises(ReplayError, match="no topic"):
        replay(tmp_path / "b1", "kf", cfg, tmp_path / "o1")
    with BagWriter(tmp_path / "b2") as w:
        for name, typ in [
            ("measurements/rotor_speed", "std_msgs/msg/Float64"),
            ("measurements/tower_acceleration", "sensor_msgs/msg/Imu"),
            ("control/pitch_command", "sensor_msgs/msg/JointState"),
        ]:
            w.add_topic(f"/wt01/{name}", typ, "stream")
    with pytest.raises(ReplayError, match="expected type sensor_msgs/msg/JointState"):
        replay(tmp_path / "b2", "kf", cfg, tmp_path / "o2")


def test_cli_on_corrupt_bag_exits_2_without_traceback(tmp_path):
    d = tmp_path / "bad"
    d.mkdir()
    (d / "bad_0.mcap").write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 10)
    r = subprocess.run(
        [sys.executable, "-m", "hawt_bringup.cli", "replay", str(d), "--estimator", "kf"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "hawt replay:" in r.stderr


def test_bad_message_is_reported_by_number(tmp_path):
    cfg = load_scenario(None)
    with BagWriter(tmp_path / "b") as w:
        for name, typ in [
            ("measurements/rotor_speed", "sensor_msgs/msg/JointState"),
            ("measurements/tower_acceleration", "sensor_msgs/msg/Imu"),
            ("control/pitch_command", "sensor_msgs/msg/JointState"),
        ]:
            w.add_topic(f"/wt01/{name}", typ, "stream")
        for k in range(5):
            t = k * 100_000_000
            w.write(
                "/wt01/measurements/rotor_speed",
                t,
                encode_joint_state(t, "", ["rotor"], velocity=[1.0])
                if k != 3
                else b"\x00\x01\x00\x00xx",
            )
            w.write(
                "/wt01/measurements/tower_acceleration", t, encode_imu(t, "tower", [0.1, 0.0, 0.0])
            )
            w.write(
                "/wt01/control/pitch_command",
                t,
                encode_joint_state(t, "", ["pitch"], position=[0.1]),
            )
    with pytest.raises(
        ReplayError,
        match=r"topic '/wt01/measurements/rotor_speed': message 10 is not a valid "
        r"sensor_msgs/msg/JointState",
    ):
        replay(tmp_path / "b", "kf", cfg, tmp_path / "o")


def test_estimator_kinds_one_spelling():
    assert estimator_kind("imm_gain").kind == "imm_gain"
    for other in ("imm-delay", "imm", "gain"):
        with pytest.raises(ReplayError, match=re.escape(f"expected one of {list(kind_names())}")):
            estimator_kind(other)
