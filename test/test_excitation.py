"""Controller excitation (issue 11, beyond the thesis): the random binary signal, the
control/excitation topic, and hawt identify with it (plant found, sigma estimated)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hawt_analysis.identify import identify_bag
from hawt_analysis.sim_bag import write_run_bag
from hawt_common.config import ConfigError, load_scenario, sample_time_ns
from hawt_controller.closed_loop import make_controller, simulate
from hawt_controller.excitation import excitation_from_config

from hawt_common import topics as T

AMP = math.radians(1.0)


def _excited(*sets: str, seed: int = 3) -> dict:
    return load_scenario(
        None,
        ["controller.excitation.kind=prbs", f"controller.excitation.amplitude={AMP}", *sets],
        seed,
    )


def _runs(x: np.ndarray) -> np.ndarray:
    """Lengths of the runs of equal consecutive values (the last, cut-off run dropped)."""
    edges = np.flatnonzero(np.diff(x) != 0)
    return np.diff(np.concatenate([[-1], edges]))


def test_prbs_has_the_amplitude_and_the_minimum_hold():
    cfg = _excited("controller.excitation.min_hold=0.35", "duration=2000")  # 4 samples of 0.1 s
    exc = excitation_from_config(cfg)
    dt = sample_time_ns(cfg)
    r = np.array([exc.at(k * dt) for k in range(20000)])
    assert set(np.unique(r)) == {-AMP, AMP}
    runs = _runs(r)
    assert runs.min() == 4  # held at least min_hold, rounded up to whole samples
    assert np.all(runs % 4 == 0)  # levels change only on the hold clock
    assert abs(r.mean()) < 0.03 * AMP  # equiprobable bits
    assert np.mean(runs == 4) == pytest.approx(0.5, abs=0.03)  # independent bits: P(switch) 1/2
    # a pure function of the stamp: the same bits however the samples are visited
    ks = np.random.default_rng(0).permutation(20000)[:500]
    assert [exc.at(int(k) * dt) for k in ks] == r[ks].tolist()
    other = excitation_from_config(_excited("controller.excitation.seed=7"))
    assert not np.array_equal([other.at(k * dt) for k in range(400)], r[:400])


def test_excitation_is_off_by_default_and_the_command_is_unchanged_bit_for_bit():
    cfg = load_scenario(None, ["duration=300"], 4)
    assert cfg["controller"]["excitation"]["kind"] == "none"
    assert not excitation_from_config(cfg).enabled
    run = simulate(cfg)
    assert not run["excitation"].any()
    ctrl = make_controller(cfg)  # the PI without any excitation argument
    ref = np.array([ctrl.step(w) for w in run["rotor_speed"].tolist()])
    assert np.array_equal(ref, run["pitch_command"])


def test_the_command_contains_the_excitation_before_the_limits():
    cfg = _excited("duration=300", "controller.pitch_rate_max=10", seed=4)  # 1 deg PRBS steps
    run = simulate(cfg)
    assert run.counters["rate_limited"] == run.counters["saturated"] == 0
    exc = excitation_from_config(cfg)
    dt = sample_time_ns(cfg)
    r = np.array([exc.at(k * dt) for k in range(len(run["time"]))])
    assert np.array_equal(run["excitation"], r)
    pi = make_controller(cfg)
    bare = []
    for w, rk in zip(run["rotor_speed"].tolist(), r.tolist()):
        bare.append(pi.theta_bar - (pi.m.C * pi.x + pi.m.D * (w - pi.omega_ref)))
        pi.step(w, rk)
    assert np.array_equal(run["pitch_command"], np.array(bare) + r)  # limits inactive here
    # the excited loop moves the pitch more than the plain one on the same wind
    plain = simulate(load_scenario(None, ["duration=300", "controller.pitch_rate_max=10"], 4))
    assert np.std(np.diff(run["pitch_command"])) > 1.2 * np.std(np.diff(plain["pitch_command"]))


def test_bad_excitation_fields_are_refused_with_their_name():
    with pytest.raises(ConfigError, match="controller.excitation.kind"):
        load_scenario(None, ["controller.excitation.kind=sine"])
    with pytest.raises(ConfigError, match="controller.excitation.amplitude"):
        load_scenario(None, ["controller.excitation.amplitude=0"])
    with pytest.raises(ConfigError, match="controller.excitation.min_hold"):
        load_scenario(None, ["controller.excitation.min_hold=-1"])


def test_excitation_topic_is_recorded_only_when_on():
    from hawt_bringup.graph_topics import output_topics

    assert T.EXCITATION not in output_topics(load_scenario(None))
    assert T.EXCITATION in output_topics(_excited())
    assert T.EXCITATION.qos == "stream" and T.EXCITATION.type == "sensor_msgs/msg/JointState"


@pytest.mark.parametrize("sigma", [1.0, 2.0 / 3.0])
def test_identify_with_excitation_finds_the_plant_and_sigma(tmp_path, sigma):
    sets = ["duration=900", "faults.gain.kind=none"]  # sigma = 1 throughout, or from t = 0:
    if sigma != 1.0:
        sets += ["faults.gain.kind=abrupt", "faults.gain.start=0", f"faults.gain.value={sigma}"]
    cfg = _excited(*sets, seed=5)
    bag = write_run_bag(simulate(cfg), tmp_path / "bag")
    res = identify_bag(bag, cfg)
    json.dumps(res)
    assert set(res) >= {"method", "sigma_estimate", "distance_plant",
                        "distance_inverse_controller", "verdict"}  # fmt: skip
    assert res["excitation"] is True
    assert res["verdict"] == "plant"
    assert res["distance_plant_scaled"] < res["distance_inverse_controller"] / 2
    assert res["sigma_estimate"] == pytest.approx(sigma, abs=0.05)
    if sigma == 1.0:
        from hawt_bringup.cli import main

        assert main(["identify", str(bag), "--json", "--set", "faults.gain.kind=none"]) == 0
    # the same data without the excitation topic: the thesis's result, the inverse controller
    no_exc = load_scenario(None, sets, 5)
    res0 = identify_bag(write_run_bag(simulate(no_exc), tmp_path / "bag0"), no_exc)
    assert res0["excitation"] is False and res0["verdict"] == "inverse_controller"


def test_identify_with_an_all_zero_excitation_falls_back_to_the_direct_method(tmp_path):
    from hawt_analysis.identify import identify_arrays

    cfg = load_scenario(None, ["duration=400"], 3)
    run = simulate(cfg)
    res = identify_arrays(run["pitch_command"], run["rotor_speed"], cfg, 5, run["excitation"])
    assert res["excitation"] is False and res["verdict"] == "inverse_controller"


def test_controller_node_publishes_the_excitation_with_the_sample_stamp(ros_graph):
    pytest.importorskip("rclpy")
    from hawt_common.messages import joint_state, joint_value, stamp_ns
    from hawt_common.qos import profile
    from hawt_controller.controller_node import ControllerNode
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    ns = "/wt01exc"
    cfg = _excited("controller.excitation.min_hold=0.2")
    ros_graph.add(ControllerNode(cfg, context=ros_graph.context, namespace=ns))
    probe = ros_graph.add(Node("probe", context=ros_graph.context, namespace=ns))
    pub = probe.create_publisher(JointState, T.ROTOR_SPEED.name, profile(T.ROTOR_SPEED.qos))
    got: dict[str, dict[int, float]] = {"exc": {}, "cmd": {}}

    def sink(key: str):
        return lambda m: got[key].__setitem__(
            stamp_ns(m.header.stamp), joint_value(m, T.PITCH_JOINT, "position")
        )

    probe.create_subscription(JointState, T.EXCITATION.name, sink("exc"), profile(T.EXCITATION.qos))
    probe.create_subscription(
        JointState, T.PITCH_COMMAND.name, sink("cmd"), profile(T.PITCH_COMMAND.qos)
    )
    assert ros_graph.spin_until(lambda: pub.get_subscription_count() > 0, 20.0)
    dt = sample_time_ns(cfg)
    speeds = [1.17 + 0.01 * math.sin(0.3 * k) for k in range(40)]
    for k, w in enumerate(speeds):
        pub.publish(joint_state(k * dt, T.ROTOR_JOINT, velocity=w))
    assert ros_graph.spin_until(lambda: len(got["exc"]) == len(got["cmd"]) == len(speeds), 20.0)
    exc = excitation_from_config(cfg)
    core = make_controller(cfg)
    for k, w in enumerate(speeds):
        assert got["exc"][k * dt] == exc.at(k * dt)  # the deviation in rad, same stamp
        assert got["cmd"][k * dt] == core.step(w, exc.at(k * dt))  # the offline core's numbers
    assert {abs(v) for v in got["exc"].values()} == {AMP}


def test_graph_records_the_excitation_and_reproduces_the_offline_loop(tmp_path):
    pytest.importorskip("rclpy")
    from hawt_bag.summary import topic_series

    from hawt_bringup.launch import launch

    cfg = _excited("duration=20", seed=5)
    launch(cfg, record=tmp_path / "bag", in_process=True)
    ref = simulate(cfg)
    t, r = topic_series(tmp_path / "bag", T.EXCITATION.name)
    np.testing.assert_array_equal(t, ref.stamps_ns)
    np.testing.assert_array_equal(r, ref["excitation"])
    _, cmd = topic_series(tmp_path / "bag", T.PITCH_COMMAND.name)
    assert np.max(np.abs(cmd - ref["pitch_command"])) <= 1e-9


def test_non_finite_excitation_samples_use_the_longest_finite_stretch():
    from hawt_analysis.identify import identify_arrays

    cfg = _excited("duration=900", "faults.gain.kind=none", seed=5)
    run = simulate(cfg)
    r = run["excitation"].copy()
    r[200] = np.nan  # e.g. a lost control/excitation message
    res = identify_arrays(run["pitch_command"], run["rotor_speed"], cfg, 5, r)
    assert res["excitation"] is True
    assert res["samples_identification"] + res["samples_validation"] == 9000 - 201
    assert np.isfinite(res["sigma_estimate"]) and abs(res["sigma_estimate"] - 1.0) < 0.1
