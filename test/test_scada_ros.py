"""The SCADA bridge node on ROS with a real asyncua client: discovery, latched state, the
acknowledge round trip, restarts, a real graph (isolated domain, localhost; nodes shut down)."""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from collections.abc import Awaitable, Callable
from concurrent.futures import Future
from typing import Any

import pytest
from asyncua import Client, ua
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from hawt_common.config import defaults, validate
from hawt_common.messages import diagnostic_array
from hawt_common.qos import profile
from hawt_scada.node import ScadaBridgeNode
from hawt_scada.users import UserEntry, hash_password
from rclpy.node import Node

USERS = {
    "alice": UserEntry("alice", hash_password("alice-pw"), "operator"),
    "victor": UserEntry("victor", hash_password("victor-pw"), "viewer"),
}
ACK = ua.NodeId(ua.ObjectIds.AcknowledgeableConditionType_Acknowledge)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def scada_cfg(tmp_path: Any, port: int | None = None) -> dict[str, Any]:
    data = defaults()
    data["scada"].update(
        endpoint=f"opc.tcp://127.0.0.1:{port or free_port()}/hawt",
        security=["none"],
        certificate_dir=str(tmp_path / "pki"),
        state_file=str(tmp_path / "acknowledged.json"),
        discovery_period=0.2,
    )
    return validate(data)


def in_thread(body: Callable[[], Awaitable[Any]], timeout: float = 90.0) -> Future:
    """Run an asyncio client body on its own thread (the test thread spins ROS)."""
    fut: Future = Future()

    def target() -> None:
        try:
            fut.set_result(asyncio.run(asyncio.wait_for(body(), timeout)))
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            fut.set_exception(exc)

    threading.Thread(target=target, daemon=True).start()
    return fut


def wait(graph: Any, fut: Future, timeout: float = 90.0) -> Any:
    graph.spin_until(fut.done, timeout)
    return fut.result(timeout=1)


def client(cfg: dict[str, Any], user: str = "alice") -> Client:
    c = Client(cfg["scada"]["endpoint"], timeout=10)
    c.set_user(user)
    c.set_password(f"{user}-pw")
    return c


async def find(c: Client, *path: str) -> Any:
    idx = await c.get_namespace_index("urn:hawt:fdi")
    names = [f"{idx}:{p}" for p in ("WindPowerPlant", *path)]
    if path and path[-1] in ("EventId",):  # a standard property of the condition
        names[-1] = f"0:{path[-1]}"
    return await c.nodes.objects.get_child(names)


async def read(c: Client, *path: str) -> Any:
    n = await find(c, *path)
    return n, await n.read_value()


class FakeFdi(Node):
    """An estimator's latched alarm topic and a listener on the acknowledge topic."""

    def __init__(self, context: Any, namespace: str) -> None:
        super().__init__("fake_fdi", namespace=namespace, context=context)
        self.alarm = self.create_publisher(DiagnosticArray, "fdi/kf/alarm", profile("state"))
        self.acks: list[DiagnosticStatus] = []
        self.create_subscription(
            DiagnosticStatus, "fdi/kf/acknowledge", self.acks.append, profile("state")
        )

    def publish(self, t: float, level: int, onset: float | None = None) -> None:
        values = {
            "fault_type": "pitch_gain" if level else "none",
            "estimate": "0.66" if level else "1",
            "onset_time": "" if onset is None else f"{onset:.3f}",
            "level": ["OK", "WARN", "ERROR"][level],
        }
        msg = diagnostic_array(int(t * 1e9), "wt/kf", level, "fault" if level else "ok", values)
        self.alarm.publish(msg)


def test_a_late_bridge_shows_the_standing_alarm_and_acknowledges_on_ros(ros_graph, tmp_path):
    cfg = scada_cfg(tmp_path)
    fdi = ros_graph.add(FakeFdi(ros_graph.context, "/wt01"))
    fdi.publish(40.0, 2, onset=37.5)  # latched before any bridge exists
    bridge = ros_graph.add(ScadaBridgeNode(cfg, users=USERS, context=ros_graph.context))

    def level_of(name: str) -> int | None:
        t = bridge.server.turbines.get(name)
        return t.sources["kf"].alarm.level if t and "kf" in t.sources else None

    assert ros_graph.spin_until(lambda: level_of("wt01") == 2, 30), "discovered and latched"

    async def ack() -> tuple[int, bool]:
        async with client(cfg) as c:
            _, level = await read(c, "wt01", "WALM", "kf", "Level")
            cond = await find(c, "wt01", "WALM", "kf", "Alarm")
            _, event_id = await read(c, "wt01", "WALM", "kf", "Alarm", "EventId")
            eid = ua.Variant(event_id, ua.VariantType.ByteString)
            await cond.call_method(ACK, eid, ua.LocalizedText("crew on the way"))
            _, acked = await read(c, "wt01", "WALM", "kf", "Acknowledged")
            return level, acked

    assert wait(ros_graph, in_thread(ack)) == (2, True)
    assert ros_graph.spin_until(lambda: bool(fdi.acks), 10), "the acknowledgement on ROS"
    values = {kv.key: kv.value for kv in fdi.acks[-1].values}
    assert (values["user"], values["comment"], values["onset_time"]) == (
        "alice",
        "crew on the way",
        "37.500",
    )
    assert abs(float(values["time"]) - time.time()) < 60
    assert fdi.acks[-1].level == bytes([2])


@pytest.mark.slow
def test_later_turbines_are_bridged_and_a_restart_loses_nothing_standing(ros_graph, tmp_path):
    cfg = scada_cfg(tmp_path)
    fdi = ros_graph.add(FakeFdi(ros_graph.context, "/wt01"))
    fdi.publish(40.0, 2, onset=37.5)
    bridge = ros_graph.add(ScadaBridgeNode(cfg, users=USERS, context=ros_graph.context))

    def level_of(name: str) -> int | None:
        t = bridge.server.turbines.get(name)
        return t.sources["kf"].alarm.level if t and "kf" in t.sources else None

    assert ros_graph.spin_until(lambda: level_of("wt01") == 2, 30)

    async def ack() -> None:
        async with client(cfg) as c:
            cond = await find(c, "wt01", "WALM", "kf", "Alarm")
            _, event_id = await read(c, "wt01", "WALM", "kf", "Alarm", "EventId")
            eid = ua.Variant(event_id, ua.VariantType.ByteString)
            await cond.call_method(ACK, eid, ua.LocalizedText("seen"))

    wait(ros_graph, in_thread(ack))
    # a turbine that appears later is bridged too, and kept apart
    fdi2 = ros_graph.add(FakeFdi(ros_graph.context, "/wt02"))
    fdi2.publish(41.0, 0)
    assert ros_graph.spin_until(lambda: level_of("wt02") == 0, 30)
    assert level_of("wt01") == 2

    # a restarted bridge loses nothing that is still standing: level and acknowledgement
    ros_graph.executor.remove_node(bridge)
    bridge.destroy_node()  # (the fixture's second destroy_node is a no-op)
    bridge2 = ros_graph.add(ScadaBridgeNode(cfg, users=USERS, context=ros_graph.context))

    def restored() -> bool:
        t = bridge2.server.turbines.get("wt01")
        return bool(t and "kf" in t.sources and t.sources["kf"].alarm.level == 2
                    and t.sources["kf"].alarm.acked)  # fmt: skip

    assert ros_graph.spin_until(restored, 30)

    async def after_restart() -> tuple[int, bool]:
        async with client(cfg, "victor") as c:
            _, level = await read(c, "wt01", "WALM", "kf", "Level")
            _, acked = await read(c, "wt01", "WALM", "kf", "Acknowledged")
            return level, acked

    assert wait(ros_graph, in_thread(after_restart)) == (2, True)


def test_explicit_namespaces_bridge_only_those(ros_graph, tmp_path):
    cfg = scada_cfg(tmp_path)
    fdi1 = ros_graph.add(FakeFdi(ros_graph.context, "/wt01"))
    fdi2 = ros_graph.add(FakeFdi(ros_graph.context, "/wt02"))
    bridge = ros_graph.add(
        ScadaBridgeNode(cfg, namespaces=["wt02"], users=USERS, context=ros_graph.context)
    )
    fdi1.publish(5.0, 2, onset=4.0)
    fdi2.publish(5.0, 1, onset=4.5)
    turbines = bridge.server.turbines
    assert ros_graph.spin_until(lambda: "wt02" in turbines and turbines["wt02"].sources, 30)
    ros_graph.spin_until(lambda: False, 1.0)
    assert set(turbines) == {"wt02"}
    assert turbines["wt02"].sources["kf"].alarm.level == 1
    # no QoS event handlers (rclpy's executor checks them O(n^2) per wait: 100 turbines stalled)
    assert bridge.subscriptions and all(not s.event_handlers for s in bridge.subscriptions)
    assert bridge._ack_pubs and all(not p.event_handlers for p in bridge._ack_pubs.values())


def test_an_alarm_reaches_the_client_within_a_second_of_the_ros_alarm(ros_graph, tmp_path):
    """Real-time: the ROS publication of a level change to the client's notification."""
    cfg = scada_cfg(tmp_path)
    fdi = ros_graph.add(FakeFdi(ros_graph.context, "/wt01"))
    fdi.publish(1.0, 0)
    bridge = ros_graph.add(
        ScadaBridgeNode(cfg, namespaces=["/wt01"], users=USERS, context=ros_graph.context)
    )
    turbines = bridge.server.turbines
    assert ros_graph.spin_until(lambda: "wt01" in turbines and turbines["wt01"].sources, 30)
    got: list[float] = []
    subscribed = threading.Event()

    async def watch() -> None:
        async with client(cfg, "victor") as c:
            node = await find(c, "wt01", "WALM", "kf", "Level")

            class H:
                def datachange_notification(self, n: Any, val: int, data: Any) -> None:
                    if val == 2:
                        got.append(time.monotonic())

            sub = await c.create_subscription(10, H())
            await sub.subscribe_data_change(node)
            subscribed.set()
            t_end = time.monotonic() + 30
            while not got and time.monotonic() < t_end:
                await asyncio.sleep(0.01)

    fut = in_thread(watch)
    assert ros_graph.spin_until(subscribed.is_set, 30)
    sent = time.monotonic()
    fdi.publish(2.0, 2, onset=1.5)
    wait(ros_graph, fut)
    assert got and got[0] - sent <= 1.0, got and got[0] - sent


def test_an_endpoint_in_use_is_refused_with_a_message(ros_graph, tmp_path):
    from hawt_scada.node import ScadaError

    port = free_port()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
        s.listen()
        with pytest.raises(ScadaError, match="scada.endpoint"):
            ScadaBridgeNode(scada_cfg(tmp_path, port), users=USERS, context=ros_graph.context)


@pytest.mark.slow
def test_a_fault_in_a_fast_run_reaches_the_client_as_level_2_and_stays(tmp_path):
    """The real graph (plant, controller, injector, KF, diagnosis) with a gain fault, a stuck
    generator speed sensor and ``scada_bridge`` in its own process, as a site runs it: the KF's
    alarm and the diagnosis reach level 2, and stay there after the run has ended."""
    import os
    import subprocess
    import sys

    import yaml
    from hawt_common.config import load_scenario

    from hawt_bringup.launch import launch

    cfg = load_scenario(
        None,
        [
            "duration=60",
            "faults.gain.kind=abrupt",
            "faults.gain.value=0.5",
            "faults.gain.start=20",
            "estimators.kf.enabled=true",  # (the schema's default enables none)
            "estimators.diagnosis.enabled=true",
            # the diagnosis names it at once (its pitch path learns for 90 s; the KF does not
            # read the generator speed, so its alarm is the gain fault's)
            "faults.sensors.generator_speed.kind=stuck",
            "faults.sensors.generator_speed.start=20",
            "estimators.imm_gain.enabled=false",
            "estimators.imm_delay.enabled=false",
        ],
        seed=3,
    )
    scfg = scada_cfg(tmp_path)
    users = tmp_path / "users.yaml"
    entry = {"name": "victor", "password": USERS["victor"].password_hash, "role": "viewer"}
    users.write_text(yaml.safe_dump({"users": [entry]}))
    scenario = tmp_path / "scada.yaml"
    scenario.write_text(yaml.safe_dump({"scada": {**scfg["scada"], "users": str(users)}}))
    log = (tmp_path / "bridge.log").open("wb")
    command = [sys.executable, "-m", "hawt_scada.node", "--scenario", str(scenario)]
    bridge = subprocess.Popen(command, env=dict(os.environ), stdout=log, stderr=subprocess.STDOUT)
    levels: dict[str, list[int]] = {"kf": [], "diagnosis": []}
    done = threading.Event()

    async def watch() -> list[int]:
        c = client(scfg, "victor")
        t_end = time.monotonic() + 120
        while True:
            try:
                await c.connect()
                break
            except (OSError, TimeoutError, ConnectionError):
                assert time.monotonic() < t_end and bridge.poll() is None
                await asyncio.sleep(0.5)
        try:
            nodes = {}
            for source in levels:
                while source not in nodes:
                    try:
                        nodes[source] = await find(c, "wt01", "WALM", source, "Level")
                    except ua.UaError:
                        assert not done.is_set() or time.monotonic() < t_end
                        await asyncio.sleep(0.2)

            class H:
                def __init__(self, source: str) -> None:
                    self.source = source

                def datachange_notification(self, n: Any, val: int, data: Any) -> None:
                    levels[self.source].append(val)

            for source, node in nodes.items():
                sub = await c.create_subscription(20, H(source))
                await sub.subscribe_data_change(node)
            while not done.is_set():
                await asyncio.sleep(0.1)
            await asyncio.sleep(1.0)
            return [await node.read_value() for node in nodes.values()]
        finally:
            await c.disconnect()

    try:
        fut = in_thread(watch, timeout=900)
        launch(cfg)
        done.set()
        final = fut.result(timeout=180)
    finally:
        bridge.terminate()
        try:
            bridge.wait(30)
        except subprocess.TimeoutExpired:
            bridge.kill()
        log.close()
    for source, seen in levels.items():
        assert 2 in seen, (source, levels, (tmp_path / "bridge.log").read_text()[-2000:])
    assert final == [2, 2]


@pytest.mark.slow
def test_the_farm_launch_with_scada_keeps_two_turbines_alarms_apart(tmp_path):
    """``hawt launch --turbines 2 --scada``: one bridge for the farm (one endpoint), a gain fault
    on wt02 only; during the run a client sees wt02's KF alarm reach level 2 and wt01's stay 0
    (the bridge ends with the launch)."""
    import yaml
    from hawt_common.config import load_scenario

    from hawt_bringup.launch import launch

    scfg = scada_cfg(tmp_path)
    users = tmp_path / "users.yaml"
    entry = {"name": "victor", "password": USERS["victor"].password_hash, "role": "viewer"}
    users.write_text(yaml.safe_dump({"users": [entry]}))
    sc = {**scfg["scada"], "enabled": True, "users": str(users)}
    fault = ["faults.gain.kind=abrupt", "faults.gain.value=0.5", "faults.gain.start=20"]
    cfg = load_scenario(
        None,
        [
            "duration=120",  # the fault at 20 s; 100 s more for the client to see it
            "farm.turbines=2",
            "estimators.kf.enabled=true",
            "estimators.imm_gain.enabled=false",
            "estimators.imm_delay.enabled=false",
            *[f"scada.{k}={json_value(v)}" for k, v in sc.items()],
            f"farm.overrides={json_value({'wt02': fault})}",
        ],
        seed=4,
    )
    levels: dict[str, list[int]] = {"wt01": [], "wt02": []}
    done = threading.Event()

    async def watch() -> dict[str, int]:
        c = client(scfg, "victor")
        t_end = time.monotonic() + 180
        while True:
            try:
                await c.connect()
                break
            except (OSError, TimeoutError, ConnectionError):
                assert time.monotonic() < t_end, "the farm's bridge never served"
                await asyncio.sleep(0.5)
        try:
            nodes = {}
            while len(nodes) < 2:
                for name in levels:
                    try:
                        nodes[name] = await find(c, name, "WALM", "kf", "Level")
                    except ua.UaError:
                        assert time.monotonic() < t_end, f"{name} was never bridged"
                await asyncio.sleep(0.2)
            by_id = {n.nodeid: name for name, n in nodes.items()}

            class H:
                def datachange_notification(self, n: Any, val: int, data: Any) -> None:
                    levels[by_id[n.nodeid]].append(val)

            sub = await c.create_subscription(20, H())
            await sub.subscribe_data_change(list(nodes.values()))
            while 2 not in levels["wt02"]:
                assert not done.is_set(), f"the run ended before wt02's alarm: {levels}"
                await asyncio.sleep(0.1)
            return {name: await n.read_value() for name, n in nodes.items()}
        finally:
            await c.disconnect()

    fut = in_thread(watch, timeout=900)
    result = launch(cfg)
    done.set()
    final = fut.result(timeout=180)
    assert result.steps > 0
    assert 2 in levels["wt02"] and final["wt02"] == 2, levels
    assert levels["wt01"] and set(levels["wt01"]) == {0} and final["wt01"] == 0, levels


def json_value(v: Any) -> str:
    """A ``--set`` value (YAML flow syntax accepts JSON)."""
    import json

    return json.dumps(v)
