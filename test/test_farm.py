"""A farm of turbines (hawt launch --turbines N): the farm and clock schema, the refusal of a
duplicate namespace or a second graph on the domain, and the issue's check: one /clock, every
stream of every turbine complete and stamped with its own turbine's sample time."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from hawt_bag.cdr import decode_clock, decode_float64, decode_joint_state
from hawt_bringup.farm_config import farm_namespaces, resolve_clock_start, turbine_scenarios
from hawt_common.clock import clock_start_ns
from hawt_common.config import ConfigError, load_scenario, sample_time_ns
from hawt_controller.closed_loop import simulate

from hawt_bag import BagReader

HAWT = [sys.executable, "-m", "hawt_bringup.cli"]
JUNE = "2026-06-01T12:00:00Z"
JUNE_NS = 1_780_315_200 * 10**9


# -- schema ------------------------------------------------------------------------------------
def test_farm_turbines_get_their_namespace_seed_and_overrides():
    cfg = load_scenario(
        None,
        [
            "farm.turbines=3",
            "seed=7",
            "farm.overrides={wt02: [faults.gain.kind=none, wind.mean=12.0]}",
        ],
    )
    tur = turbine_scenarios(cfg)
    assert [t["namespace"] for t in tur] == ["/wt01", "/wt02", "/wt03"]
    assert [t["seed"] for t in tur] == [7, 8, 9]
    assert [t["faults"]["gain"]["kind"] for t in tur] == ["abrupt", "none", "abrupt"]
    assert [t["wind"]["mean"] for t in tur] == [14.53, 12.0, 14.53]
    assert all(t["farm"]["turbines"] == 1 for t in tur)
    cfg = load_scenario(None, ["farm.turbines=2", "farm.seeds=[40, 3]"])
    assert [t["seed"] for t in turbine_scenarios(cfg)] == [40, 3]
    assert farm_namespaces(load_scenario(None, ["farm.turbines=100"]))[-1] == "/wt100"


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["farm.turbines=0"], "farm.turbines: expected an integer in [1, 999]"),
        (["farm.turbines=2", "farm.seeds=[1]"], "farm.seeds: expected null or a list of 2"),
        (["farm.turbines=2", "farm.overrides={wt03: []}"], "farm.overrides.wt03: unknown turbine"),
        (["farm.turbines=2", "farm.overrides={wt02: 5}"], "farm.overrides.wt02: expected a list"),
        (
            ["farm.turbines=2", "farm.overrides={wt02: [faults.gain.kind=abrub]}"],
            "farm.overrides.wt02: faults.gain.kind: expected one of",
        ),
        (
            ["farm.turbines=2", "farm.overrides={wt02: [sample_time=0.05]}"],
            "farm.overrides.wt02: 'sample_time=0.05' changes a field the farm shares",
        ),
        (["clock.start=yesterday"], "clock.start: expected 0, 'now' or an ISO 8601 date"),
        (["clock.start=5"], "clock.start: expected 0, 'now' or an ISO 8601 date"),
    ],
)
def test_bad_farm_and_clock_fields_are_refused_naming_the_field(sets, message):
    with pytest.raises(ConfigError) as exc:
        load_scenario(None, sets)
    assert message in str(exc.value)


def test_clock_start_zero_a_date_or_now():
    assert clock_start_ns(load_scenario(None, [])) == 0
    cfg = load_scenario(None, [f"clock.start={JUNE}"])  # YAML reads it as a datetime
    assert cfg["clock"]["start"] == JUNE and clock_start_ns(cfg) == JUNE_NS
    assert clock_start_ns(load_scenario(None, ["clock.start=2026-06-01"])) == JUNE_NS - 12 * 3600e9
    now = resolve_clock_start(load_scenario(None, ["clock.start=now"]))
    assert isinstance(now["clock"]["start"], str)  # one date for every node
    assert abs(clock_start_ns(now) / 1e9 - time.time()) < 5.0


# -- duplicate namespace -------------------------------------------------------------------
def _quick(cfg_sets: list[str]) -> dict:
    return load_scenario(None, ["duration=5", "farm.discovery_wait=0.5", *cfg_sets])


def test_an_estimator_refuses_a_duplicate_namespace(ros_graph):
    from hawt_common.node_base import DuplicateNamespaceError
    from hawt_fdi_kf.kf_node import KFNode

    cfg = _quick(["estimators.kf.enabled=true"])
    first = ros_graph.add(KFNode(cfg, context=ros_graph.context, namespace="/wt07"))
    ros_graph.spin_until(lambda: first.ready, timeout=20)
    assert first.ready and first.foreign_publishers() == []
    ros_graph.add(KFNode(cfg, context=ros_graph.context, namespace="/wt07"))
    with pytest.raises(DuplicateNamespaceError) as exc:
        ros_graph.spin_until(lambda: False, timeout=20)
    text = str(exc.value)
    assert (
        "namespace /wt07" in text and "/wt07/kf_estimator already publishes /wt07/fdi/kf/" in text
    )


def test_a_plant_refuses_a_second_clock_on_the_domain(ros_graph):
    from hawt_common.node_base import DuplicateNamespaceError
    from hawt_plant_sim.plant_node import PlantNode

    cfg = _quick([])
    ros_graph.add(PlantNode(cfg, context=ros_graph.context, namespace="/wt08"))
    ros_graph.add(PlantNode(cfg, context=ros_graph.context, namespace="/wt09"))
    with pytest.raises(DuplicateNamespaceError) as exc:
        ros_graph.spin_until(lambda: False, timeout=20)
    text = str(exc.value)  # different namespaces, but one global /clock: two graphs would mix
    assert "already publishes /clock" in text and "/plant" in text


def test_hawt_launch_refuses_to_start_beside_a_foreign_publisher(ros_graph, tmp_path):
    import rclpy
    from hawt_common.qos import profile
    from sensor_msgs.msg import JointState

    rogue = ros_graph.add(rclpy.create_node("rogue", context=ros_graph.context, namespace="/wt01"))
    rogue.create_publisher(JointState, "measurements/rotor_speed", profile("stream"))
    off = [f"--set=estimators.{k}.enabled=false" for k in ("kf", "imm_gain", "imm_delay")]
    # (the default 1 s of discovery missed the rogue once, in a loaded CI run: the check only
    # sees what discovery found by then; this test is about the refusal, so it waits longer)
    off.append("--set=farm.discovery_wait=5")
    p = subprocess.Popen(
        [*HAWT, "launch", "--duration", "2", "--record", str(tmp_path / "bag"), *off],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    while p.poll() is None:  # the test's node must answer discovery meanwhile
        ros_graph.executor.spin_once(timeout_sec=0.05)
    err = p.stderr.read()
    assert p.returncode == 2, err[-2000:]
    assert "Traceback" not in err
    assert "plant" in err and "refused to start: namespace /wt01" in err
    assert "/wt01/rogue already publishes /wt01/measurements/rotor_speed" in err


# -- the check ---------------------------------------------------------------------
STREAMS = (
    "measurements/rotor_speed",
    "measurements/tower_acceleration",
    "control/pitch_command",
    "actuator/pitch",
    "truth/wind_speed",
    "truth/pitch_gain",
    "truth/pitch_delay",
    "fdi/kf/wind_speed",
    "fdi/kf/wind_speed_std",
    "fdi/kf/pitch_gain",
    "fdi/kf/pitch_gain_std",
    "fdi/kf/innovation",
    "fdi/imm/pitch_gain",
    "fdi/imm/gain/mode_probabilities",
    "fdi/imm/gain/wind_speed",
    "fdi/imm/pitch_delay",
    "fdi/imm/delay/mode_probabilities",
    "fdi/imm/delay/wind_speed",
)


def _times_and_values(bag, topic):
    times, values = [], []
    with BagReader(bag) as r:
        for _t, msgtype, t, data in r.messages([topic]):
            times.append(t)
            if msgtype == "sensor_msgs/msg/JointState":
                _, _, pos, vel, _ = decode_joint_state(data)
                values.append((vel or pos)[0])
            elif msgtype == "std_msgs/msg/Float64":
                values.append(decode_float64(data))
    return np.array(times, dtype=np.int64), np.array(values)


# 40 s of farm (400 samples a stream, the fault at 30 s on wt01 and wt03): the checks are per
# sample, so the length only adds samples (60 s before: ~20 s more of 20 processes in lockstep)
FARM_S = 40


@pytest.mark.slow
def test_three_turbines_one_clock_every_stream_complete_and_stamped(tmp_path):
    scenario = tmp_path / "farm.yaml"
    scenario.write_text(
        yaml.safe_dump(
            {
                "faults": {"gain": {"kind": "abrupt", "start": 30.0}},  # a fault within the run
                "clock": {"start": JUNE},
                "farm": {"overrides": {"wt02": ["faults.gain.kind=none"]}},
                "estimators": {k: {"enabled": True} for k in ("kf", "imm_gain", "imm_delay")},
            }
        )
    )
    bag = tmp_path / "farm"
    r = subprocess.run(
        [
            *HAWT,
            "launch",
            "--scenario",
            str(scenario),
            "--turbines",
            "3",
            "--duration",
            str(FARM_S),
            "--record",
            str(bag),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    cfg = load_scenario(scenario, [f"duration={FARM_S}", "farm.turbines=3"])
    n = round(FARM_S / cfg["sample_time"])
    expected = JUNE_NS + np.arange(n, dtype=np.int64) * sample_time_ns(cfg)
    with BagReader(bag) as reader:
        counts = reader.counts()
        clocks = [decode_clock(d) for _t, _m, _lt, d in reader.messages(["/clock"])]
    assert counts["/clock"] == n  # one clock master, not one /clock per plant
    np.testing.assert_array_equal(np.array(clocks, dtype=np.int64), expected)
    for tcfg in turbine_scenarios(cfg):
        ns = tcfg["namespace"]
        run = simulate(tcfg)
        for stream in STREAMS:
            t, _v = _times_and_values(bag, f"{ns}/{stream}")
            # n samples, each logged at its own sample time (headerless ones through /clock)
            np.testing.assert_array_equal(t, expected, err_msg=f"{ns}/{stream}")
        for stream, signal in (
            ("measurements/rotor_speed", "rotor_speed"),
            ("actuator/pitch", "pitch_applied"),
            ("truth/pitch_gain", "pitch_gain"),
        ):  # each turbine its own seed and faults, the same numbers as offline
            _t, v = _times_and_values(bag, f"{ns}/{stream}")
            np.testing.assert_allclose(v, run[signal], rtol=0, atol=1e-9, err_msg=f"{ns}/{stream}")
    gains = {
        ns: _times_and_values(bag, f"{ns}/truth/pitch_gain")[1][-1] for ns in ("/wt01", "/wt02")
    }
    assert gains["/wt01"] == pytest.approx(2 / 3) and gains["/wt02"] == 1.0
    _check_diagnostics(bag, {"wt01", "wt02", "wt03", "farm"})


def _check_diagnostics(bag, hardware_ids: set[str]) -> None:
    from hawt_bag.definitions import typestore

    seen = set()
    with BagReader(bag) as reader:
        for _t, _m, _lt, data in reader.messages(["/diagnostics"]):
            for st in (
                typestore().deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticArray").status
            ):
                assert st.name.startswith(st.hardware_id + "/"), (st.name, st.hardware_id)
                seen.add(st.hardware_id)
    assert seen == hardware_ids


@pytest.mark.slow
def test_a_bag_per_turbine_holds_that_turbine_only(tmp_path):
    bag = tmp_path / "bags"
    off = [f"--set=estimators.{k}.enabled=false" for k in ("imm_gain", "imm_delay")]
    r = subprocess.run(
        [*HAWT, "launch", "--turbines", "2", "--duration", "5", "--record", str(bag),
         "--bag-per-turbine", *off],
        capture_output=True,
        text=True,
        timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    for ns, other in (("wt01", "wt02"), ("wt02", "wt01")):
        with BagReader(bag / ns) as reader:
            counts = reader.counts()
        assert counts["/clock"] == 50 and counts[f"/{ns}/fdi/kf/wind_speed"] == 50
        assert not [t for t in counts if t.startswith(f"/{other}/")]
        _check_diagnostics(bag / ns, {ns, "farm"})


def test_the_supervisor_does_not_restart_a_node_that_refused(tmp_path):
    import os

    from hawt_bringup.supervisor import RestartPolicy, SupervisionError, Supervisor

    (tmp_path / "refuser.py").write_text(
        "import sys\nprint('x: refused to start: namespace /wt01: node /wt01/plant ...')\n"
        "sys.exit(78)\n"
    )
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}:{os.environ.get('PYTHONPATH', '')}")
    sup = Supervisor(env)
    child = sup.start("plant", "refuser", [], RestartPolicy("on-failure", max_restarts=5))
    try:
        child.proc.wait(timeout=30)
        time.sleep(0.2)  # the drain thread has read the line
        with pytest.raises(SupervisionError, match="refused to start: namespace /wt01"):
            sup.poll()
    finally:
        sup.stop_all(5)
    assert child.restarts == 0


def test_one_turbine_with_a_dated_clock_keeps_its_faults_and_numbers(tmp_path):
    from hawt_bringup.launch import launch

    sets = ["duration=4", f"clock.start={JUNE}", "faults.gain.start=2.0"]
    cfg = load_scenario(None, sets)  # (no estimators: they are off without a scenario file)
    res = launch(cfg, record=tmp_path / "bag", in_process=True)
    assert res.steps == 40 and res.missed == 0
    run = simulate(cfg)
    expected = JUNE_NS + run.stamps_ns
    with BagReader(tmp_path / "bag") as reader:
        clocks = [decode_clock(d) for _t, _m, _lt, d in reader.messages(["/clock"])]
    np.testing.assert_array_equal(np.array(clocks, dtype=np.int64), expected)
    for stream, signal in (("actuator/pitch", "pitch_applied"), ("truth/wind_speed", "wind_speed")):
        t, v = _times_and_values(tmp_path / "bag", f"/wt01/{stream}")
        np.testing.assert_array_equal(t, expected)  # the dated sample times
        # the fault starts 2 s after sample 0 as offline (the injector counts from clock.start)
        np.testing.assert_allclose(v, run[signal], rtol=0, atol=1e-9)
    assert run["pitch_gain"][19] == 1.0 and run["pitch_gain"][20] == pytest.approx(2 / 3)


def _farm_streams(bag) -> dict[str, list[tuple[int, bytes]]]:
    with BagReader(bag) as reader:
        out: dict[str, list[tuple[int, bytes]]] = {}
        for topic, _m, t, data in reader.messages():
            if "/fdi/" in topic or "/measurements/" in topic or "/actuator/" in topic:
                out.setdefault(topic, []).append((t, bytes(data)))
    return out


def _verdicts(msgs: list[tuple[int, bytes]]) -> dict[int, tuple]:
    """stamp -> (level, message, fault_type, estimate) of recorded alarm messages."""
    from hawt_bag.definitions import typestore

    out = {}
    for t, data in msgs:
        st = typestore().deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticArray").status[0]
        kv = {v.key: v.value for v in st.values}
        out[t] = (st.level, st.message, kv.get("fault_type"), kv.get("estimate"))
    return out


@pytest.mark.slow
def test_shared_processes_give_each_turbine_the_numbers_of_its_own_processes(tmp_path):
    """farm.layout shared_fdi and shared: one process per estimator (per node kind) serving
    every turbine, and every turbine's measurements, estimates and alarms identical to the bits,
    with the same log times, to a farm of a process per node (fast pacing is lockstep)."""
    from hawt_bringup.farm import launch_farm

    sets = ["duration=20", "farm.turbines=2", "faults.gain.kind=abrupt", "faults.gain.start=10"]
    sets.append("farm.overrides={wt02: [faults.gain.kind=none]}")
    sets += [f"estimators.{k}.enabled=true" for k in ("kf", "imm_gain", "imm_delay")]
    streams, names = {}, {}
    for layout in ("per_node", "shared_fdi", "shared"):
        cfg = load_scenario(None, [*sets, f"farm.layout={layout}"])
        res = launch_farm(cfg, record=tmp_path / layout)
        assert res.steps == 200 and res.missed == 0, res
        streams[layout] = _farm_streams(tmp_path / layout)
        names[layout] = set(res.returncodes)
    assert {"wt01/kf_estimator", "wt02/imm_gain", "wt01/plant"} <= names["per_node"]
    assert {"farm/kf_estimator", "farm/imm_gain", "farm/imm_delay"} <= names["shared_fdi"]
    assert (
        "wt01/controller" in names["shared_fdi"] and "wt01/kf_estimator" not in names["shared_fdi"]
    )
    assert {"farm/plant", "farm/controller", "farm/fault_injector"} <= names["shared"]
    assert not [n for n in names["shared"] if n.startswith("wt0")]
    ref = streams["per_node"]
    assert len(ref["/wt01/fdi/kf/pitch_gain"]) == 200 and "/wt02/fdi/imm/gain/alarm" in ref
    for layout in ("shared_fdi", "shared"):
        assert streams[layout].keys() == ref.keys()
        for topic, msgs in ref.items():
            if topic.endswith("/alarm"):  # latched, KEEP_LAST 1: a later publish may overwrite
                # one the recorder had not taken yet (a loaded machine), so not every message is
                # guaranteed in the bag: the verdicts recorded at the same stamps are the same
                got, want = _verdicts(streams[layout][topic]), _verdicts(msgs)
                common = got.keys() & want.keys()
                assert len(common) >= len(want) // 2, (layout, topic)
                assert all(got[t] == want[t] for t in common), (layout, topic)
                continue
            assert streams[layout][topic] == msgs, (layout, topic)


@pytest.mark.parametrize(
    "args, spaces",
    [
        ([], ["/"]),
        (["-p", "namespaces:=[]"], ["/"]),  # an untyped empty list: none given
        (["-p", "namespaces:=[/wt01,/wt02,wt03]"], ["/wt01", "/wt02", "/wt03"]),
    ],
)
def test_one_node_serves_the_namespaces_it_is_given(args, spaces):
    """``kf_estimator --ros-args -p namespaces:=[...]``: one node, one estimator per namespace,
    each with its own topics, alarm and diagnostics name."""
    from hawt_common.runtime import init_context, shutdown
    from hawt_fdi_kf.kf_node import KFNode

    ctx = init_context(["x", "--ros-args", *args])
    node = None
    try:
        node = KFNode(context=ctx)
        assert [ch.turbine.namespace for ch in node.channels] == spaces
        assert node.shared == (len(spaces) > 1)
        assert [ch.status_name for ch in node.channels] == [
            f"{ns.strip('/')}/kf_estimator" for ns in spaces
        ]
        assert {ch.alarm_pub.topic_name for ch in node.channels} == {
            f"{ns.rstrip('/')}/fdi/kf/alarm" for ns in spaces
        }
        assert len({id(ch.estimator) for ch in node.channels}) == len(spaces)
    finally:
        shutdown(None, [node] if node else [], ctx)


@pytest.mark.parametrize(
    "args, message",
    [
        (["-p", "namespaces:=[/a,/b]", "-p", "scenarios:=[s]"], "scenarios: expected one entry"),
        (["-p", "namespaces:=[/a,/b]"], "namespaces: expected one turbine for a plant that is"),
        (
            ["-p", "namespaces:=[/a,/b]", "-p", "follow_clock:=true", "-p", "stats_files:=[x]"],
            "stats_files: expected one entry per namespace",
        ),
    ],
)
def test_per_namespace_parameters_that_disagree_are_refused(args, message):
    from hawt_common.runtime import init_context, shutdown
    from hawt_plant_sim.plant_node import PlantNode

    ctx = init_context(["x", "--ros-args", *args])
    try:
        with pytest.raises(ValueError, match=message):
            PlantNode(context=ctx)
    finally:
        shutdown(None, [], ctx)
