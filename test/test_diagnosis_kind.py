"""The diagnosis as a registered kind: ``hawt replay --estimator diagnosis`` gives the offline
core's numbers on a bag with the five inputs and on an older bag with three, and an estimator
that cannot see (implausible readings, its KF reset) says so on its alarm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_analysis.replay import replay
from hawt_analysis.sim_bag import write_run_bag
from hawt_bag.cdr import (
    decode_diagnostic_status,
    decode_float64_multi_array,
    encode_imu,
    encode_joint_state,
)
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR, OK, WARN
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_fdi_diag.topics import FAULT_TYPES

from hawt_bag import BagReader, BagWriter
from hawt_common import topics as T

T_FAULT = 100.0
GAIN_FAULT = ["duration=200", f"faults.gain.start={T_FAULT}", "faults.gain.value=0.6"]


@pytest.fixture(scope="module")
def gain_run():
    cfg = load_scenario(None, GAIN_FAULT)
    return cfg, simulate(cfg)


def _states(bag):
    with BagReader(bag) as r:
        rows = [decode_float64_multi_array(d)[0]
                for _, _, _, d in r.messages(["/wt01/fdi/diagnosis/state"])]  # fmt: skip
        alarms = [decode_diagnostic_status(d)[1]
                  for _, _, _, d in r.messages(["/wt01/fdi/diagnosis"])]  # fmt: skip
    return np.array(rows), alarms


def _three_topic_bag(run, path):
    """The bag of a turbine before the generator joint and the pitch sensor: rotor joint only,
    no measurements/pitch_angle."""
    with BagWriter(path) as w:
        for t in (T.ROTOR_SPEED, T.TOWER_ACCELERATION, T.PITCH_COMMAND):
            w.add_topic(T.resolve("/wt01", t), t.type, t.qos)
        for k, st in enumerate(run.stamps_ns.tolist()):
            w.write("/wt01/measurements/rotor_speed", st, encode_joint_state(
                st, "", [T.ROTOR_JOINT], velocity=[float(run["rotor_speed"][k])]))  # fmt: skip
            w.write("/wt01/control/pitch_command", st, encode_joint_state(
                st, "", [T.PITCH_JOINT], position=[float(run["pitch_command"][k])]))  # fmt: skip
            w.write("/wt01/measurements/tower_acceleration", st, encode_imu(
                st, T.TOWER_FRAME, [float(run["acc_nodding"][k]), 0.0, 0.0]))  # fmt: skip
    return path


def test_replay_of_a_bag_gives_the_offline_diagnosis_to_the_bit(gain_run, tmp_path):
    cfg, run = gain_run
    bag = write_run_bag(run, tmp_path / "bag")
    replay(bag, "diagnosis", cfg, tmp_path / "out")
    states, alarms = _states(tmp_path / "out")
    offline = run_estimator(make_estimator("diagnosis", cfg), run)
    assert states.shape == (len(run.stamps_ns), 3)
    np.testing.assert_array_equal(states, offline.values)
    assert alarms[-1]["fault_type"] == "pitch_gain" and alarms[-1]["level"] == "ERROR"
    assert float(alarms[-1]["onset_time"]) >= T_FAULT - 1.0
    assert {"confidence", "evidence", "estimate"} <= set(alarms[-1])


def test_an_older_bag_without_the_new_sensors_replays_on_the_kf(gain_run, tmp_path):
    """No generator joint, no pitch_angle topic: those inputs are NaN throughout, absent and not
    failed; the gain fault is still diagnosed (the KF's evidence), no sensor is blamed."""
    cfg, run = gain_run
    st = replay(_three_topic_bag(run, tmp_path / "old"), "diagnosis", cfg, tmp_path / "out")
    assert st.samples == len(run.stamps_ns) and st.counters["missing_inputs"] == 0
    states, alarms = _states(tmp_path / "out")
    run.signals = {**run.signals, "pitch_angle": np.full(len(run.stamps_ns), np.nan),
                   "generator_speed": np.full(len(run.stamps_ns), np.nan)}  # fmt: skip
    np.testing.assert_array_equal(states, run_estimator(make_estimator("diagnosis", cfg),
                                                        run).values)  # fmt: skip
    seen = {FAULT_TYPES[int(code)] for code in states[:, 1]}
    assert "pitch_gain" in seen and not seen & {"pitch_sensor", "generator_speed_sensor"}
    assert alarms[-1]["fault_type"] == "pitch_gain"


@pytest.mark.parametrize("reading", [1, 2, 4])  # generator, acceleration, measured pitch
def test_an_implausible_reading_is_refused_and_shown(reading):
    cfg = load_scenario(None, ["duration=60", "faults.gain.kind=none"])
    run = simulate(cfg)
    est = make_estimator("diagnosis", cfg)
    rows = np.column_stack([run[c] for c in ("rotor_speed", "generator_speed", "acc_nodding",
                                             "pitch_command", "pitch_angle")])  # fmt: skip
    out = []
    for k, (stamp, row) in enumerate(zip(run.stamps_ns.tolist(), rows.tolist())):
        if k == 400:
            row[reading] = 1e308
        out.append(est.advance(stamp, *row))
    assert est.counters["rejected_inputs"] == 1
    values, alarm, _ = out[400]
    assert alarm.level == WARN and alarm.fault_type == "input_invalid"
    assert all(math.isfinite(v) for v in values)
    assert out[-1][1].level == OK  # one sample, not a failed sensor


def test_a_kf_reset_is_not_seeing_never_no_fault(gain_run):
    cfg, run = gain_run
    est = make_estimator("diagnosis", cfg)
    rows = np.column_stack([run[c] for c in ("rotor_speed", "generator_speed", "acc_nodding",
                                             "pitch_command", "pitch_angle")])  # fmt: skip
    levels = []
    for k, (stamp, row) in enumerate(zip(run.stamps_ns.tolist(), rows.tolist())):
        if k == 300:
            est.kf.kf.x[:] = 1e6  # the KF inside blown up
        levels.append(est.advance(stamp, *row)[1])
    assert est.counters["resets"] >= 1
    after = levels[301]
    assert after.level == WARN and after.fault_type == "not_observable", after
    assert levels[-1].level == ERROR  # and the gain fault is still diagnosed
