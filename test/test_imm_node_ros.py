"""The gain and delay IMM nodes run side by side in the graph, reproducing the offline estimator."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_fdi_common.pairing import Pairer
from hawt_fdi_imm.estimator import IMMEstimator
from hawt_fdi_imm.imm_node import kind_from_args

from hawt_bag import BagReader, cdr
from hawt_bringup.launch import launch
from hawt_common import topics as T

NS = "/wt01"
STEPS = 200


def _offline(cfg, bag, kind: str) -> list[float]:
    """The estimate of the IMM core fed with the recorded measurements, paired as the node does."""
    est = IMMEstimator.from_config(cfg, kind)
    pairer = Pairer()
    rotor, tower, command = (
        T.resolve(NS, t) for t in (T.ROTOR_SPEED, T.TOWER_ACCELERATION, T.PITCH_COMMAND)
    )
    out: list[float] = []
    with BagReader(bag) as r:
        for topic, _type, _t, data in r.messages([rotor, tower, command]):
            if topic == tower:
                stamp, acc = cdr.decode_imu_linear_acceleration(data)
                samples = pairer.add_tower_acceleration(stamp, acc[0])
            else:
                stamp, names, pos, vel, _eff = cdr.decode_joint_state(data)
                if topic == rotor:
                    samples = pairer.add_rotor_speed(stamp, vel[names.index(T.ROTOR_JOINT)])
                else:
                    samples = pairer.add_pitch_command(stamp, pos[names.index(T.PITCH_JOINT)])
            out += [est.step(s).values[est.estimate_key] for s in samples]
    return out


@pytest.mark.slow
def test_gain_and_delay_imm_nodes_side_by_side(tmp_path):
    cfg = load_scenario(
        None,
        [
            "duration=20",
            "faults.gain.start=10",
            "estimators.imm_gain.enabled=true",
            "estimators.imm_delay.enabled=true",
        ],
    )
    bag = tmp_path / "bag"
    res = launch(cfg, record=bag, in_process=True)
    assert res.steps == STEPS
    series: dict[str, list] = {}
    with BagReader(bag) as r:
        assert r.complete
        topics = r.topics()
        for kind in ("gain", "delay"):
            assert f"{NS}/fdi/imm/{kind}/alarm" in topics
            assert f"{NS}/fdi/imm/{kind}/wind_speed" in topics
        for topic, _type, _t, data in r.messages():
            series.setdefault(topic, []).append(data)
    for kind in ("gain", "delay"):
        names = IMMEstimator.from_config(cfg, kind).mode_names
        probs = series[f"{NS}/fdi/imm/{kind}/mode_probabilities"]
        assert len(probs) == STEPS, kind
        for data in probs:
            values, dims, _ = cdr.decode_float64_multi_array(data)
            assert dims[0][0] == ",".join(names) and dims[0][1] == len(values) == len(names)
            assert abs(sum(values) - 1.0) <= 1e-9
        assert len(series[f"{NS}/fdi/imm/pitch_{kind}"]) == STEPS
        assert len(series[f"{NS}/fdi/imm/{kind}/wind_speed"]) == STEPS
        assert len(series[f"{NS}/fdi/imm/{kind}/alarm"]) >= 1
    live = np.array([cdr.decode_float64(d) for d in series[f"{NS}/fdi/imm/pitch_gain"]])
    offline = np.array(_offline(cfg, bag, "gain"))
    assert np.array_equal(live, offline)


def test_kind_from_command_line():
    assert (
        kind_from_args(
            [
                "x",
                "--ros-args",
                "-r",
                "__node:=imm_delay",
                "-p",
                "scenario:=a.yaml",
                "-p",
                "kind:=delay",
            ]
        )
        == "delay"
    )
    assert kind_from_args(["x", "--ros-args", "--param", "imm:kind:=gain"]) == "gain"
    assert kind_from_args(["x", "-p", "kind:=delay"]) is None  # not a ROS argument
    assert kind_from_args(["x", "--ros-args", "-p", "expected_subscribers:=[a=1]"]) is None
