"""The Recorder node in a real rclpy graph (own domain, localhost only, own context)."""

from __future__ import annotations

import os
import time

import pytest

# (the domain is conftest.py's, one per test process: set here at import, under xdist it also
# changed the other tests' domain, the same 1 + pid % 100 on both workers when the pids agreed)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

rclpy = pytest.importorskip("rclpy")

from hawt_bringup.recorder_node import Recorder, import_message  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from hawt_bag import BagReader, cdr  # noqa: E402

NS = "/wt01test"
JS_TOPIC = f"{NS}/measurements/rotor_speed"
F64_TOPIC = f"{NS}/truth/wind_speed"
LATCHED = f"{NS}/fdi/alarm"
TOPICS = [
    ("/clock", "rosgraph_msgs/msg/Clock", "clock"),
    (JS_TOPIC, "sensor_msgs/msg/JointState", "stream"),
    (F64_TOPIC, "std_msgs/msg/Float64", "stream"),
    (LATCHED, "std_msgs/msg/Float64", "state"),
]
N = 300
T0 = 5_000_000_000
DT = 10_000_000


@pytest.fixture
def ros_context():
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=ctx)
    nodes = []
    try:
        yield ctx, executor, nodes
    finally:
        for node in nodes:
            try:
                executor.remove_node(node)
            except Exception:  # noqa: BLE001
                pass
            node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        if ctx.ok():
            rclpy.shutdown(context=ctx)


def _spin_until(executor, cond, timeout_s: float) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if cond():
            return True
        executor.spin_once(timeout_sec=0.01)
    return cond()


def test_recorder_records_all_with_sim_log_times(ros_context, tmp_path):
    from hawt_common.qos import profile

    ctx, executor, nodes = ros_context
    bag = tmp_path / "rec"
    pub_node = rclpy.create_node("test_publisher", context=ctx)
    nodes.append(pub_node)
    pubs = {
        name: pub_node.create_publisher(import_message(msgtype), name, profile(qos))
        for name, msgtype, qos in TOPICS
    }
    # a latched value published before the recorder exists must still be recorded
    pubs[LATCHED].publish(cdr.encode_float64(1.0))
    recorder = Recorder(TOPICS, str(bag), context=ctx, flush_period_s=0.2)
    nodes.append(recorder)
    executor.add_node(pub_node)
    executor.add_node(recorder)
    assert _spin_until(
        executor, lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 10.0
    ), "recorder did not match"

    for k in range(N):
        t = T0 + k * DT
        pubs["/clock"].publish(cdr.encode_clock(t))  # raw (serialized) publishing
        pubs[JS_TOPIC].publish(cdr.encode_joint_state(t, "", ["rotor"], (), (float(k),), ()))
        pubs[F64_TOPIC].publish(cdr.encode_float64(float(k)))
        time.sleep(0.0005)  # distinct source timestamps per step, as a paced simulation has
        if k % 10 == 0:
            executor.spin_once(timeout_sec=0)
    pubs["/clock"].publish(cdr.encode_clock(T0 + N * DT))  # final /clock resolves the last step

    def all_in() -> bool:
        return (
            recorder.counts[JS_TOPIC] == N
            and recorder.counts[F64_TOPIC] == N
            and recorder.counts[LATCHED] == 1
        )

    assert _spin_until(executor, all_in, 20.0), recorder.counts
    counts = recorder.close()
    assert counts == {"/clock": N + 1, JS_TOPIC: N, F64_TOPIC: N, LATCHED: 1}

    with BagReader(bag) as r:
        assert r.complete and not r.warnings
        assert r.qos(LATCHED)[0]["durability"] == "transient_local"
        got: dict[str, list] = {}
        for topic, _, t, data in r.messages():
            got.setdefault(topic, []).append((t, data))
    assert [t for t, _ in got["/clock"]] == [T0 + k * DT for k in range(N + 1)]
    assert [t for t, _ in got[JS_TOPIC]] == [T0 + k * DT for k in range(N)]
    assert [cdr.decode_joint_state(d)[3] for _, d in got[JS_TOPIC]] == [
        (float(k),) for k in range(N)
    ]
    # headerless Float64: log time from the /clock published just before it
    assert [(t, cdr.decode_float64(d)) for t, d in got[F64_TOPIC]] == [
        (T0 + k * DT, float(k)) for k in range(N)
    ]
    assert [t for t, _ in got[LATCHED]] == [T0]  # published before the first /clock: its sim time

    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        assert sum(c.msgcount for c in reader.connections) == 3 * N + 2


def test_recorder_close_is_idempotent_and_cli_errors(ros_context, tmp_path):
    from hawt_bringup.recorder_node import main

    ctx, executor, nodes = ros_context
    rec = Recorder(TOPICS[:2], str(tmp_path / "empty"), context=ctx)
    nodes.append(rec)
    assert rec.close() == {"/clock": 0, JS_TOPIC: 0}
    assert rec.close() == {"/clock": 0, JS_TOPIC: 0}
    with BagReader(tmp_path / "empty") as r:
        assert r.complete and list(r.messages()) == []
    assert main(["--bag", str(tmp_path / "x"), "--topic", "broken"]) == 2


def test_player_into_recorder(ros_context, tmp_path):
    """play() (rate 0, namespace remap, latched QoS kept) into a Recorder: every message arrives."""
    import threading

    from hawt_bringup.player import play

    from hawt_bag import BagWriter

    ctx, executor, nodes = ros_context
    src = tmp_path / "src"
    n = 200
    with BagWriter(src) as w:
        for name, msgtype, qos in TOPICS:
            w.add_topic(name, msgtype, qos)
        w.write(LATCHED, T0, cdr.encode_float64(1.0))
        for k in range(n):
            t = T0 + k * DT
            w.write("/clock", t, cdr.encode_clock(t))
            w.write(JS_TOPIC, t, cdr.encode_joint_state(t, "", ["rotor"], (), (float(k),), ()))
    out_ns = "/wt01play"
    rec_topics = [(n_.replace(NS, out_ns), t, q) for n_, t, q in TOPICS if n_ != F64_TOPIC]
    recorder = Recorder(rec_topics, str(tmp_path / "dst"), context=ctx)
    nodes.append(recorder)
    executor.add_node(recorder)
    result = {}

    def run():
        result["stats"] = play(
            str(src),
            rate=0,
            namespace_remap=f"{NS}:{out_ns}",
            topics=["/clock", JS_TOPIC, LATCHED],
            context=ctx,
            start_delay_s=0.1,
            wait_for_subscribers_s=10.0,
        )

    th = threading.Thread(target=run, daemon=True)
    th.start()
    js_out = JS_TOPIC.replace(NS, out_ns)
    ok = _spin_until(
        executor,
        lambda: (
            recorder.counts[js_out] == n
            and recorder.counts[LATCHED.replace(NS, out_ns)] == 1
            and not th.is_alive()
        ),
        20.0,
    )
    th.join(timeout=5.0)
    assert ok, recorder.counts
    stats = result["stats"]
    assert stats.messages == 2 * n + 1 and stats.clock_messages == 0 and not stats.interrupted
    recorder.close()
    with BagReader(tmp_path / "dst") as r:
        assert r.qos(LATCHED.replace(NS, out_ns))[0]["durability"] == "transient_local"
        times = [t for topic, _, t, _ in r.messages(topics=[js_out])]
    assert times == [T0 + k * DT for k in range(n)]


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_recorder_process_signals(ros_context, tmp_path, sig):
    """SIGTERM: complete, indexed bag; SIGKILL: the flushed chunks are readable (with a warning)."""
    import signal
    import subprocess
    import sys
    import warnings

    from hawt_common.qos import profile

    ctx, executor, nodes = ros_context
    bag = tmp_path / "proc"
    args = ["--bag", str(bag), "--topic", *(f"{n_}:{t}:{q}" for n_, t, q in TOPICS[:2])]
    proc = subprocess.Popen(
        [sys.executable, "-m", "hawt_bringup.recorder_node", *args], stderr=subprocess.PIPE
    )
    try:
        node = rclpy.create_node("sig_publisher", context=ctx)
        nodes.append(node)
        pubs = {
            name: node.create_publisher(import_message(msgtype), name, profile(qos))
            for name, msgtype, qos in TOPICS[:2]
        }
        t_end = time.monotonic() + 15.0
        while time.monotonic() < t_end and not all(
            p.get_subscription_count() for p in pubs.values()
        ):
            time.sleep(0.05)
        assert all(p.get_subscription_count() for p in pubs.values()), (
            "recorder process did not subscribe"
        )
        n = 100
        for k in range(n):
            t = T0 + k * DT
            pubs["/clock"].publish(cdr.encode_clock(t))
            pubs[JS_TOPIC].publish(cdr.encode_joint_state(t, "", ["rotor"], (), (float(k),), ()))
        from rclpy.duration import Duration

        for p in pubs.values():
            p.wait_for_all_acked(Duration(seconds=5.0))
        time.sleep(2.5)  # the recorder flushes its chunk every second
        proc.send_signal(getattr(signal, sig))
        proc.wait(timeout=15.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with BagReader(bag) as r:
            assert r.complete == (sig == "SIGTERM")
            times = [t for topic, _, t, _ in r.messages(topics=[JS_TOPIC])]
    assert times == [T0 + k * DT for k in range(n)]
    assert (bag / "metadata.yaml").exists()  # written at the start and on every flush
    from hawt_bag.recover import recover_bag
    from rosbags.highlevel import AnyReader

    assert recover_bag(bag) == ([] if sig == "SIGTERM" else ["proc_0.mcap"])
    with AnyReader([bag]) as r:  # after a kill -9 too, once recovered
        conn = [c for c in r.connections if c.topic == JS_TOPIC]
        assert [t for _, t, _ in r.messages(connections=conn)] == times
    with BagReader(bag) as r:
        assert r.complete and r.counts()[JS_TOPIC] == n
