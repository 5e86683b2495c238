"""The live view (``hawt view``, ``hawt launch --foxglove``): a real Foxglove WebSocket client
(``websockets``, subprotocol foxglove.sdk.v1) against the view in its own process, on ROS topics
the test publishes (an isolated domain, localhost) and on a launched graph; the layout file names
only topics of the contract. No process or thread outlives a test."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Awaitable, Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hawt_common.qos import profile
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from hawt_bag import message_definition
from hawt_bringup import foxglove_view as fv

REPO = Path(__file__).resolve().parents[1]
LAYOUT = REPO / "ros2_ws" / "config" / "foxglove_layout.json"
HAWT = [sys.executable, "-m", "hawt_bringup.cli"]
NS = 1_000_000_000
T0 = 1000 * NS  # sim time of round 0 of the test's publisher
TS = NS // 10


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // NS, nanosec=t_ns % NS)


# -- the pure parts ------------------------------------------------------------------------------
def test_each_topic_of_the_contract_gets_its_class_and_a_bounded_history():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy

    assert fv.qos_class_of("/wt01/fdi/kf/alarm") == "state"
    assert fv.qos_class_of("/wt07/measurements/rotor_speed") == "stream"
    assert fv.qos_class_of("/wt01/fdi/diagnosis") == "state"
    assert fv.qos_class_of("/wt01/fdi/diagnosis/state") == "stream"  # the longest name wins
    assert fv.qos_class_of("/farm/wt_02/fdi/imm/gain/mode_probabilities") == "stream"
    assert fv.qos_class_of("/clock") == "clock"
    assert fv.qos_class_of("/diagnostics") == "diagnostics"
    assert fv.qos_class_of("/wt01/fdi/kf/acknowledge") is None  # (the QoS offered is taken)
    stream = fv.view_qos("stream")
    assert stream.history == HistoryPolicy.KEEP_LAST and stream.depth == fv.VIEW_DEPTH
    assert stream.reliability == profile("stream").reliability
    assert fv.view_qos("state") == profile("state")
    assert fv.view_qos("state").durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_namespaces_select_topics_and_keep_the_global_ones():
    spaces = fv.normalize_namespaces(["wt01/", "", "/wt03"])
    assert spaces == ["/wt01", "/wt03"]
    assert fv.accepted("/wt01/truth/wind_speed", spaces)
    assert not fv.accepted("/wt010/truth/wind_speed", spaces)
    assert not fv.accepted("/wt02/truth/wind_speed", spaces)
    assert fv.accepted("/clock", spaces) and fv.accepted("/diagnostics", spaces)
    assert fv.accepted("/wt02/truth/wind_speed", [])
    assert not fv.accepted("/rosout", []) and not fv.accepted("/parameter_events", [])


def test_a_headerless_message_takes_the_clock_published_before_it():
    line = fv.TimeLine()
    before = time.time_ns()
    assert before <= line.time_of(5) <= time.time_ns()  # no /clock: the wall clock
    assert not line.on_clock(100, 0) and not line.on_clock(200, TS)
    assert line.time_of(150) == 0 and line.time_of(200) == TS and line.time_of(999) == TS
    assert line.time_of(50) == 0  # before the first /clock: the first sim time
    assert line.now() == TS
    assert line.on_clock(300, 0)  # the time went back: a new run, a new table
    assert line.time_of(250) == 0 and line.now() == 0


def test_launch_refuses_foxglove_flags_it_would_ignore(capsys):
    from hawt_bringup import cli

    assert cli.main(["launch", "--foxglove-port", "9000"]) == 2
    assert "hawt launch: --foxglove-port: expected --foxglove" in capsys.readouterr().err
    assert cli.main(["launch", "--foxglove", "--turbines", "2"]) == 2
    assert "hawt launch: --foxglove: expected one turbine" in capsys.readouterr().err


def test_the_launch_checks_the_port_before_anything_starts():
    from hawt_bringup.launch import LaunchError, foxglove_specs

    assert foxglove_specs(None) == []
    (spec,) = foxglove_specs(0)
    assert spec.module == "hawt_bringup.foxglove_view" and spec.subscribes == ()
    assert spec.stage == 2 and spec.factory.endswith(":FoxgloveViewNode")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(LaunchError, match="--foxglove-port .*expected a free port"):
            foxglove_specs(s.getsockname()[1])


# -- the layout --------------------------------------------------------------------------------
def _contract() -> dict[str, str]:
    """Relative (or absolute) topic name -> type: hawt_common.topics and every registered kind."""
    from hawt_common.topics import Topic
    from hawt_fdi_common.registry import kinds

    from hawt_common import topics as T

    out = {t.name: t.type for t in vars(T).values() if isinstance(t, Topic)}
    for kind in kinds():
        out.update({t.name: t.type for t in kind.topics})
    return out


def _leaf_type(msgtype: str, path: str) -> str:
    """The rosidl type of the field at ``path`` ('status[0].level') of ``msgtype``."""
    from hawt_bringup.recorder_node import import_message

    cls = import_message(msgtype)
    kind = msgtype
    for part in path.split("."):
        m = re.fullmatch(r"([a-z_][a-z0-9_]*)((?:\[\d+\])?)", part)
        assert m, f"{msgtype}: bad field path {path!r}"
        fields = cls.get_fields_and_field_types()
        assert m[1] in fields, f"{msgtype}: no field {m[1]!r} in {sorted(fields)}"
        kind = fields[m[1]]
        if m[2]:
            assert kind.startswith("sequence<") or "[" in kind, f"{path}: {m[1]} is no array"
            kind = kind.removeprefix("sequence<").removesuffix(">").split("[")[0]
        if "/" in kind:  # a nested message: 'diagnostic_msgs/DiagnosticStatus'
            pkg, name = kind.split("/")
            cls = import_message(f"{pkg}/msg/{name}")
    return kind


def test_the_layout_names_only_topics_and_fields_of_the_contract():
    layout = json.loads(LAYOUT.read_text())
    contract = _contract()
    panels = layout["configById"]

    def leaves(node: Any) -> list[str]:
        if isinstance(node, str):
            return [node]
        return leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)  # every panel shown, none missing
    refs: list[tuple[str, str]] = []  # (topic, field path)
    for pid, config in panels.items():
        kind = pid.partition("!")[0]
        if kind == "Plot":
            refs += [tuple(p["value"].split(".", 1)) for p in config["paths"]]  # type: ignore[misc]
        elif kind == "DiagnosticSummary":
            refs.append((config["topicToRender"], ""))
        elif kind == "RawMessages":
            refs.append((config["topicPath"], ""))
        else:
            raise AssertionError(f"unexpected panel {pid}")
    seen = set()
    for topic, field in refs:
        rel = topic if topic in contract else topic.removeprefix("/wt01/")
        assert rel in contract, f"{LAYOUT.name}: {topic} is not a topic of the contract"
        seen.add(rel)
        if field:
            leaf = _leaf_type(contract[rel], field)
            assert leaf in ("double", "octet", "uint8"), f"{topic}.{field}: {leaf} is no number"
    wanted = {
        "fdi/kf/wind_speed",
        "truth/wind_speed",
        "fdi/kf/pitch_gain",
        "truth/pitch_gain",
        "fdi/imm/gain/mode_probabilities",
        "fdi/imm/delay/mode_probabilities",
        "fdi/kf/alarm",
        "fdi/imm/gain/alarm",
        "fdi/imm/delay/alarm",
        "fdi/diagnosis",
    }
    assert wanted <= seen, wanted - seen
    assert contract["fdi/diagnosis"] == "diagnostic_msgs/msg/DiagnosticArray"


# -- a Foxglove WebSocket client --------------------------------------------------------------
def in_thread(body: Callable[[], Awaitable[Any]], timeout: float) -> tuple[Future, Any]:
    """Run an asyncio client on its own thread (the test thread spins ROS)."""
    fut: Future = Future()

    def target() -> None:
        try:
            fut.set_result(asyncio.run(asyncio.wait_for(body(), timeout)))
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            fut.set_exception(exc)

    thread = threading.Thread(target=target, daemon=True, name="foxglove-client")
    thread.start()
    return fut, thread


async def connect(url: str, limit_s: float = 60.0) -> Any:
    """A connection to the view (retried while its server is not up yet)."""
    import websockets

    t_end = time.monotonic() + limit_s
    while True:
        try:
            return await websockets.connect(
                url, subprotocols=[fv.SUBPROTOCOL], max_size=None, close_timeout=2
            )
        except OSError:
            assert time.monotonic() < t_end, f"{url}: nobody serves"
            await asyncio.sleep(0.2)


class Collector:
    """Reads the view's ops: ``advertise`` (channels), binary message data (opcode 1)."""

    def __init__(self) -> None:
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> advertised channel
        self.by_sub: dict[int, str] = {}  # subscription id -> topic
        self.got: dict[str, list[tuple[int, bytes]]] = {}  # topic -> [(log time, CDR bytes)]
        self.server_info: dict[str, Any] = {}
        self.times: list[int] = []  # time op (opcode 2)
        self.refused = 0  # subscriptions refused as 'Unknown channel ID' (then sent again)

    async def subscribe(self, ws: Any, channels: list[dict[str, Any]]) -> None:
        subs = []
        for ch in channels:
            sid = len(self.by_sub) + 1
            self.by_sub[sid] = ch["topic"]
            subs.append({"id": sid, "channelId": ch["id"]})
        if subs:
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    async def run(
        self, ws: Any, wanted: set[str], enough: Callable[[Collector], bool] | None = None
    ) -> None:
        """Subscribe to each ``wanted`` topic once advertised; return when ``enough``."""
        enough = enough or (lambda c: all(c.got.get(t) for t in wanted))
        while not enough(self):
            frame = await ws.recv()
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    self.server_info = op
                elif op["op"] == "advertise":
                    for ch in op["channels"]:
                        self.channels[ch["topic"]] = ch
                    await self.subscribe(ws, [c for c in op["channels"] if c["topic"] in wanted])
                elif op["op"] == "status" and op["message"].startswith("Unknown channel ID"):
                    # foxglove-sdk 0.30.3 sends a channel's advertise before it registers the
                    # channel for the client (connected_client.rs, advertise_channels): an
                    # instant subscribe to a channel added while connected may be refused
                    cid = int(op["message"].rpartition(" ")[2])
                    self.refused += 1
                    await asyncio.sleep(0.1)
                    await self.subscribe(ws, [c for c in self.channels.values() if c["id"] == cid])
            elif frame[0] == 1:  # message data: subscription id, log time, payload
                sid, log_time = struct.unpack_from("<IQ", frame, 1)
                self.got.setdefault(self.by_sub[sid], []).append((log_time, bytes(frame[13:])))
            elif frame[0] == 2:  # time
                self.times.append(struct.unpack_from("<Q", frame, 1)[0])


class ViewProcess:
    """``hawt view --port 0`` in its own process; its port from its first line."""

    def __init__(self, tmp_path: Path, *args: str) -> None:
        self.log_path = tmp_path / "view.log"
        self.log = self.log_path.open("wb")
        command = [*HAWT, "view", "--port", "0", "--discovery-period", "0.2", *args]
        self.proc = subprocess.Popen(command, stdout=self.log, stderr=subprocess.STDOUT)
        t_end = time.monotonic() + 60
        while True:
            m = re.search(r"on (ws://127\.0\.0\.1:(\d+))", self.log_path.read_text())
            if m:
                self.url, self.port = m[1], int(m[2])
                return
            assert self.proc.poll() is None, self.log_path.read_text()
            assert time.monotonic() < t_end, "the view did not start"
            time.sleep(0.1)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self.log.close()
        return code


# -- the view on ROS topics the test publishes -----------------------------------------------------
class Publisher:
    """Round k: /clock, then each kind of message of the contract in /wt01, values of k."""

    def __init__(self, graph: Any) -> None:
        from rclpy.node import Node

        self.node = graph.add(Node("contract_publisher", context=graph.context))
        stream = profile("stream")
        self.pubs = {
            "/clock": self.node.create_publisher(Clock, "/clock", profile("clock")),
            "/wt01/truth/wind_speed": self.node.create_publisher(
                Float64, "/wt01/truth/wind_speed", stream
            ),
            "/wt01/fdi/imm/gain/mode_probabilities": self.node.create_publisher(
                Float64MultiArray, "/wt01/fdi/imm/gain/mode_probabilities", stream
            ),
            "/wt01/measurements/rotor_speed": self.node.create_publisher(
                JointState, "/wt01/measurements/rotor_speed", stream
            ),
            "/wt01/measurements/tower_acceleration": self.node.create_publisher(
                Imu, "/wt01/measurements/tower_acceleration", stream
            ),
            "/wt01/fdi/kf/alarm": self.node.create_publisher(
                DiagnosticArray, "/wt01/fdi/kf/alarm", profile("state")
            ),
        }
        self.k = 0
        self.later: Any = None  # /wt02/truth/wind_speed, a turbine that appears later

    def alarm(self) -> None:
        """The latched alarm, once (before any client connects)."""
        st = DiagnosticStatus(
            level=bytes([2]),
            name="wt01/kf_estimator",
            message="pitch gain fault",
            hardware_id="wt01",
            values=[KeyValue(key="fault_type", value="pitch_gain")],
        )
        self.pubs["/wt01/fdi/kf/alarm"].publish(
            DiagnosticArray(header=_header(T0 - TS), status=[st])
        )

    def round(self) -> None:
        k, t = self.k, T0 + self.k * TS
        self.pubs["/clock"].publish(Clock(clock=stamp(t)))
        self.pubs["/wt01/truth/wind_speed"].publish(Float64(data=12.0 + k))
        modes = Float64MultiArray(data=[1.0 - k / 1000, k / 1000])
        modes.layout.dim = [MultiArrayDimension(label="sigma=1,sigma=0.667", size=2, stride=2)]
        self.pubs["/wt01/fdi/imm/gain/mode_probabilities"].publish(modes)
        self.pubs["/wt01/measurements/rotor_speed"].publish(
            JointState(
                header=_header(t), name=["rotor", "generator"], velocity=[1.5 + k * 1e-3, 1.6]
            )
        )
        imu = Imu(header=_header(t))
        imu.linear_acceleration.x, imu.linear_acceleration.y = 0.01 * k, -0.02
        self.pubs["/wt01/measurements/tower_acceleration"].publish(imu)
        if self.later is not None:
            self.later.publish(Float64(data=100.0 + k))
        self.k += 1


def _header(t_ns: int) -> Any:
    from std_msgs.msg import Header

    return Header(stamp=stamp(t_ns), frame_id="tower_top")


KINDS = {
    "/clock": Clock,
    "/wt01/truth/wind_speed": Float64,
    "/wt01/fdi/imm/gain/mode_probabilities": Float64MultiArray,
    "/wt01/measurements/rotor_speed": JointState,
    "/wt01/measurements/tower_acceleration": Imu,
    "/wt01/fdi/kf/alarm": DiagnosticArray,
}


@pytest.mark.slow
def test_the_view_serves_each_kind_of_message_with_its_values_and_times(ros_graph, tmp_path):
    """Float64, Float64MultiArray, JointState, Imu, DiagnosticArray (latched, published before
    the client came) and /clock reach a Foxglove client as advertised ros2msg/cdr channels; the
    decoded values are those published, stamped messages are logged at their stamp, headerless
    ones at the /clock published before them; a turbine that appears later is advertised."""
    pub = Publisher(ros_graph)
    pub.alarm()
    view = ViewProcess(tmp_path)
    later = "/wt02/truth/wind_speed"
    col = Collector()

    async def body() -> None:
        ws = await connect(view.url)
        try:
            await col.run(ws, set(KINDS))
            await col.run(ws, {*KINDS, later}, lambda c: len(c.got.get(later, ())) >= 3)
        finally:
            await ws.close()

    fut, thread = in_thread(body, timeout=90)
    try:
        ros_graph.spin_until(lambda: pub.node.count_subscribers("/clock") > 0, 60)
        next_round = time.monotonic()
        while not fut.done():
            ros_graph.executor.spin_once(timeout_sec=0.01)
            if time.monotonic() >= next_round:
                pub.round()
                next_round += 0.05
                if pub.later is None and all(col.got.get(t) for t in KINDS):
                    pub.later = pub.node.create_publisher(Float64, later, profile("stream"))
        fut.result(timeout=1)
    finally:
        thread.join(10)
        code = view.stop()
    assert not thread.is_alive()
    assert code == 0, view.log_path.read_text()
    assert col.server_info["capabilities"] == ["time"] and col.times

    for topic, cls in {**KINDS, later: Float64}.items():
        ch = col.channels[topic]
        msgtype = ch["schemaName"]
        assert (ch["encoding"], ch["schemaEncoding"]) == ("cdr", "ros2msg"), ch
        assert ch["schema"] == message_definition(msgtype)[0], topic  # rosbag2's MCAP schema
        assert msgtype.split("/")[-1] == cls.__name__
    clocks = {}
    for log_time, data in col.got["/clock"]:
        clock = deserialize_message(data, Clock).clock
        assert log_time == clock.sec * NS + clock.nanosec
        clocks[round((log_time - T0) / TS)] = log_time
    for log_time, data in col.got["/wt01/truth/wind_speed"]:
        k = round(deserialize_message(data, Float64).data - 12.0)
        # the /clock published before it; one sample earlier if the view took the message
        # before that /clock (the view does not wait for a later /clock as the recorder does)
        assert log_time in (T0 + k * TS, T0 + (k - 1) * TS), (k, log_time)
    for log_time, data in col.got[later]:
        k = round(deserialize_message(data, Float64).data - 100.0)
        assert log_time in (T0 + k * TS, T0 + (k - 1) * TS), (k, log_time)
    for log_time, data in col.got["/wt01/fdi/imm/gain/mode_probabilities"]:
        msg = deserialize_message(data, Float64MultiArray)
        k = round(msg.data[1] * 1000)
        assert list(msg.data) == pytest.approx([1.0 - k / 1000, k / 1000], abs=1e-15)
        assert msg.layout.dim[0].label == "sigma=1,sigma=0.667"
        assert log_time in (T0 + k * TS, T0 + (k - 1) * TS)
    for log_time, data in col.got["/wt01/measurements/rotor_speed"]:
        msg = deserialize_message(data, JointState)
        k = (msg.header.stamp.sec * NS + msg.header.stamp.nanosec - T0) // TS
        assert log_time == T0 + k * TS
        assert list(msg.name) == ["rotor", "generator"]
        assert list(msg.velocity) == [1.5 + k * 1e-3, 1.6]
    for log_time, data in col.got["/wt01/measurements/tower_acceleration"]:
        msg = deserialize_message(data, Imu)
        k = (log_time - T0) // TS
        assert msg.header.stamp == stamp(log_time) and msg.header.frame_id == "tower_top"
        assert (msg.linear_acceleration.x, msg.linear_acceleration.y) == (0.01 * k, -0.02)
    (alarm,) = {data: t for t, data in col.got["/wt01/fdi/kf/alarm"]}.items()  # resent once
    msg = deserialize_message(alarm[0], DiagnosticArray)
    assert alarm[1] == T0 - TS and len(msg.status) == 1
    st = msg.status[0]
    assert (st.level, st.name, st.message, st.hardware_id) == (
        bytes([2]),
        "wt01/kf_estimator",
        "pitch gain fault",
        "wt01",
    )
    assert [(kv.key, kv.value) for kv in st.values] == [("fault_type", "pitch_gain")]
    assert "/rosout" not in col.channels and "/parameter_events" not in col.channels
    assert re.search(r"forwarded \d+ messages on 7 topics", view.log_path.read_text())


def test_a_client_of_the_old_subprotocol_is_refused_and_namespaces_filter(ros_graph, tmp_path):
    """foxglove-sdk speaks foxglove.sdk.v1 only: a client offering foxglove.websocket.v1 alone
    (Foxglove Studio 1.x, old Lichtblick) is refused with HTTP 400. ``--namespaces /wt02``
    serves /wt02 and the global topics, not /wt01."""
    import websockets
    from websockets.exceptions import InvalidStatus

    pub = Publisher(ros_graph)
    wt02 = pub.node.create_publisher(Float64, "/wt02/truth/wind_speed", profile("stream"))
    view = ViewProcess(tmp_path, "--namespaces", "/wt02")
    col = Collector()

    async def body() -> int:
        try:
            await websockets.connect(view.url, subprotocols=["foxglove.websocket.v1"])
        except InvalidStatus as exc:
            status = exc.response.status_code
        ws = await connect(view.url)
        try:
            wanted = {"/wt02/truth/wind_speed", "/clock"}
            await col.run(ws, wanted)
            t_end = time.monotonic() + 1.0  # a few discovery periods more: /wt01 stays out
            await col.run(ws, wanted, lambda c: time.monotonic() > t_end)
        finally:
            await ws.close()
        return status

    fut, thread = in_thread(body, timeout=90)
    try:
        while not fut.done():
            ros_graph.executor.spin_once(timeout_sec=0.05)
            pub.round()
            wt02.publish(Float64(data=7.0))
        status = fut.result(timeout=1)
    finally:
        thread.join(10)
        code = view.stop()
    assert code == 0 and not thread.is_alive()
    assert status == 400
    assert set(col.channels) == {"/clock", "/wt02/truth/wind_speed"}
    assert deserialize_message(col.got["/wt02/truth/wind_speed"][0][1], Float64).data == 7.0


# -- hawt launch --foxglove ------------------------------------------------------------------
@pytest.mark.slow
def test_hawt_launch_foxglove_serves_the_graph_while_it_runs(tmp_path):
    """``hawt launch --foxglove --foxglove-port N``, 8 s in real time (KF and diagnosis): a
    client reads the KF's wind and sigma-hat, the truth, the rotor speed and the KF alarm, all
    logged on the simulation's time line; the view ends with the run (the port is closed)."""
    port = free_port()
    log = (tmp_path / "launch.log").open("wb")
    command = [
        *HAWT,
        "launch",
        "--foxglove",
        "--foxglove-port",
        str(port),
        "--realtime",
        "--duration",
        "8",
        "--set",
        "estimators.imm_gain.enabled=false",
        "--set",
        "estimators.imm_delay.enabled=false",
    ]
    launcher = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
    wanted = {
        "/wt01/fdi/kf/wind_speed",
        "/wt01/fdi/kf/pitch_gain",
        "/wt01/truth/wind_speed",
        "/wt01/measurements/rotor_speed",
        "/wt01/fdi/kf/alarm",
    }
    col = Collector()

    async def body() -> None:
        ws = await connect(f"ws://127.0.0.1:{port}", limit_s=90)
        try:
            await col.run(ws, wanted, lambda c: all(len(c.got.get(t, ())) >= 5 for t in wanted))
        finally:
            await ws.close()

    fut, thread = in_thread(body, timeout=120)
    try:
        fut.result(timeout=130)
        code = launcher.wait(120)
    finally:
        thread.join(10)
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGINT)
            try:
                launcher.wait(60)
            except subprocess.TimeoutExpired:
                launcher.kill()
                launcher.wait()
        log.close()
    text = (tmp_path / "launch.log").read_text()
    assert code == 0, text[-3000:]
    assert not thread.is_alive()
    with socket.socket() as s:  # the view ended with the graph
        assert s.connect_ex(("127.0.0.1", port)) != 0
    for topic in wanted:
        for log_time, _ in col.got[topic]:
            assert 0 <= log_time <= 9 * NS, (topic, log_time)  # sim time (clock.start 0)
    winds = [deserialize_message(d, Float64).data for _, d in col.got["/wt01/truth/wind_speed"]]
    assert all(5.0 < w < 30.0 for w in winds), winds
    rotor = deserialize_message(col.got["/wt01/measurements/rotor_speed"][0][1], JointState)
    assert rotor.name[0] == "rotor" and rotor.velocity[0] > 0
    alarm = deserialize_message(col.got["/wt01/fdi/kf/alarm"][-1][1], DiagnosticArray)
    assert alarm.status and alarm.status[0].hardware_id == "wt01"
