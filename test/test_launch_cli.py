"""hawt launch from the command line: Ctrl-C leaves a complete bag, real-time pacing, namespaces,
CSV wind, latched alarms for late subscribers, and hawt play."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hawt_bag.summary import topic_series
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_plant_sim.wind import WindError, csv_wind

from hawt_bag import BagReader
from hawt_bringup.launch import launch

HAWT = [sys.executable, "-m", "hawt_bringup.cli"]


@pytest.mark.slow
def test_sigint_leaves_a_complete_indexed_bag(tmp_path):
    bag = tmp_path / "bag"
    p = subprocess.Popen(
        [
            *HAWT,
            "launch",
            "--duration",
            "3000",
            "--record",
            str(bag),
            "--set",
            "estimators.kf.enabled=false",
            "--set",
            "estimators.imm_gain.enabled=false",
            "--set",
            "estimators.imm_delay.enabled=false",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    t0 = time.monotonic()
    mcap = bag / "bag_0.mcap"
    # wait until the recorder has flushed data of a running loop (chunks are flushed every second)
    while not (mcap.exists() and mcap.stat().st_size > 50_000) and time.monotonic() - t0 < 120:
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=90)
    assert p.returncode == 130, err[-2000:]
    with BagReader(bag) as r:
        assert r.complete, r.warnings
        counts = r.counts()
    n = counts["/wt01/measurements/rotor_speed"]
    assert n > 10
    # every step that started is in the bag for each loop topic
    # (the step in flight may lack its acceleration)
    for topic in (
        "/wt01/control/pitch_command",
        "/wt01/actuator/pitch",
        "/wt01/measurements/tower_acceleration",
    ):
        assert n - 1 <= counts[topic] <= n, topic


@pytest.mark.slow
def test_realtime_pacing_runs_at_the_sample_rate(tmp_path):
    cfg = load_scenario(None, ["duration=3", "pacing=realtime"])
    res = launch(cfg, in_process=True)
    assert res.steps == 30 and res.missed == 0
    assert 2.5 < res.loop_wall_s < 4.5  # 30 samples at 10 Hz


@pytest.mark.slow
def test_two_turbines_side_by_side(tmp_path):
    procs = {}
    # two graphs on one domain would share /clock and refuse to start (test_farm.py): one each
    domains = {"/wt01": 201 + os.getpid() % 15, "/wt002": 216 + os.getpid() % 15}
    for ns in ("/wt01", "/wt002"):
        procs[ns] = subprocess.Popen(
            [
                *HAWT,
                "launch",
                "--duration",
                "10",
                "--domain",
                str(domains[ns]),
                "--namespace",
                ns,
                "--seed",
                str(len(ns)),
                "--record",
                str(tmp_path / ns.strip("/")),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    for p in procs.values():
        _out, err = p.communicate(timeout=180)
        assert p.returncode == 0, err[-2000:]
    for ns in ("/wt01", "/wt002"):
        _t, v = topic_series(tmp_path / ns.strip("/"), "measurements/rotor_speed")
        cfg = load_scenario(None, ["duration=10", f"namespace={ns}", f"seed={len(ns)}"])
        assert len(v) == 100
        np.testing.assert_allclose(v, simulate(cfg)["rotor_speed"], rtol=0, atol=1e-9)
        with BagReader(tmp_path / ns.strip("/")) as r:
            assert all(
                t.startswith(ns + "/") or t in ("/clock", "/diagnostics") for t in r.topics()
            )


def test_csv_wind(tmp_path):
    p = tmp_path / "w.csv"
    t = np.arange(0, 20.01, 0.5)
    np.savetxt(p, np.c_[t, 14.53 + np.sin(t)], delimiter=",", header="time,wind_speed")
    cfg = load_scenario(None, ["duration=20", "wind.source=csv", f"wind.csv={p}"])
    run = simulate(cfg)
    np.testing.assert_allclose(
        run["wind_speed"], 14.53 + np.interp(np.arange(200) * 0.1, t, np.sin(t))
    )
    with pytest.raises(WindError, match="cover"):
        csv_wind(p, 400, 0.1)
    p.write_text("time,wind\n0,abc\n")
    with pytest.raises(WindError):
        csv_wind(p, 10, 0.1)


def test_late_subscriber_gets_the_latched_alarm(ros_graph):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from hawt_common.qos import profile
    from hawt_fdi_common.estimator import Sample
    from hawt_fdi_kf.kf_node import KFNode

    cfg = load_scenario(None, ["duration=20", "estimators.kf.enabled=true"])
    kf = ros_graph.add(KFNode(cfg, context=ros_graph.context, namespace="/wt01"))
    run = simulate(cfg)
    for k in range(50):  # through the node's own processing path
        kf.channels[0].process(
            [
                Sample(
                    int(run.stamps_ns[k]),
                    run["rotor_speed"][k],
                    run["acc_nodding"][k],
                    run["pitch_command"][k],
                )
            ]
        )
    got = []
    late = ros_graph.add(
        rclpy.create_node("scada_bridge", context=ros_graph.context, namespace="/wt01")
    )
    late.create_subscription(DiagnosticArray, "fdi/kf/alarm", got.append, profile("state"))
    ros_graph.spin_until(lambda: bool(got), timeout=10)
    assert len(got) == 1  # exactly the current state, at once
    assert got[0].status[0].name == "wt01/kf_estimator"


@pytest.mark.slow
def test_play_publishes_a_bag(tmp_path):
    cfg = load_scenario(None, ["duration=5"])
    launch(cfg, record=tmp_path / "src", in_process=True)
    env = dict(os.environ)
    r = subprocess.run(
        [*HAWT, "play", str(tmp_path / "src"), "--fast"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(
        [*HAWT, "play", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
