"""The SCADA bridge's OPC UA server with a real asyncua client (no ROS): tree, alarms, security."""

from __future__ import annotations

import asyncio
import math
import socket
import stat
import threading
from collections.abc import Awaitable, Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client, ua
from asyncua.crypto.cert_gen import setup_self_signed_certificate
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
from cryptography.x509.oid import ExtendedKeyUsageOID
from hawt_scada.access import Settings, ensure_certificate
from hawt_scada.alarms import ERROR, OK, WARN, AlarmInput
from hawt_scada.server import ScadaServer
from hawt_scada.users import UserEntry, hash_password

USERS = {
    "alice": UserEntry("alice", hash_password("alice-pw"), "operator"),
    "victor": UserEntry("victor", hash_password("victor-pw"), "viewer"),
}
ACK = ua.NodeId(ua.ObjectIds.AcknowledgeableConditionType_Acknowledge)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def settings(tmp_path: Path, **kw: Any) -> Settings:
    kw.setdefault("security", ("none", "Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt"))
    return Settings(endpoint=f"opc.tcp://127.0.0.1:{free_port()}/hawt",
                    certificate_dir=str(tmp_path / "pki"),
                    state_file=str(tmp_path / "acknowledged.json"), **kw)  # fmt: skip


def client(s: Settings, user: str | None = "alice", password: str | None = None) -> Client:
    c = Client(s.endpoint, timeout=10)
    if user is not None:
        c.set_user(user)
        c.set_password(password if password is not None else f"{user}-pw")
    return c


class Background:
    """A server on its own thread and asyncio loop (a start costs seconds: shared by tests)."""

    def __init__(self, s: Settings) -> None:
        self.settings, self.acks = s, []
        self.loop = asyncio.new_event_loop()
        self.srv = ScadaServer(s, USERS, lambda *a: self.acks.append(a))
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        self.do(self.srv.start())

    def do(self, coro: Awaitable[Any]) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(60)

    def close(self) -> None:
        async def cancel_rest() -> None:  # sessions of clients that dropped, etc.
            rest = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for t in rest:
                t.cancel()
            await asyncio.gather(*rest, return_exceptions=True)

        try:
            self.do(self.srv.stop())
            self.do(cancel_rest())
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(10)
            self.loop.close()


@pytest.fixture(scope="module")
def bridge(tmp_path_factory):
    bg = Background(settings(tmp_path_factory.mktemp("scada")))
    yield bg
    bg.close()


def run(body: Callable[[], Awaitable[Any]]) -> Any:
    """Run the client side of a test on its own loop (bounded)."""
    return asyncio.run(asyncio.wait_for(body(), 120))


async def node(c: Client, *path: str) -> Any:
    idx = await c.get_namespace_index("urn:hawt:fdi")
    return await c.nodes.objects.get_child([f"{idx}:{p}" for p in ("WindPowerPlant", *path)])


class Handler:
    def __init__(self) -> None:
        self.events: list[Any] = []
        self.changes: list[Any] = []

    def event_notification(self, event: Any) -> None:
        self.events.append(event)

    def datachange_notification(self, node: Any, val: Any, data: Any) -> None:
        self.changes.append(val)


async def until(cond: Callable[[], bool], timeout: float = 5.0) -> bool:
    t_end = asyncio.get_running_loop().time() + timeout
    while not cond() and asyncio.get_running_loop().time() < t_end:
        await asyncio.sleep(0.02)
    return cond()


def test_the_client_browses_the_tree_with_units_and_source_timestamps(bridge):
    srv, s = bridge.srv, bridge.settings
    bridge.do(srv.set_value("/wt01", "measurements/rotor_speed", 1.27, 12.3))
    bridge.do(srv.set_value("/wt01", "fdi/kf/wind_speed", 14.9, 12.3))
    bridge.do(srv.set_modes("/wt01", "gain", ["sigma=1", "sigma=0.667"], [0.9, 0.1], 12.3))
    bridge.do(srv.set_alarm("/wt01", "kf", AlarmInput(12.3, OK)))

    async def body() -> None:
        async with client(s) as c:
            plant = await node(c)
            turbines = [(await n.read_browse_name()).Name for n in await plant.get_children()]
            assert "wt01" in turbines
            wt = await node(c, "wt01")
            folders = {(await n.read_browse_name()).Name for n in await wt.get_children()}
            assert folders == {"WROT", "FDI", "WALM"}
            rot = await node(c, "wt01", "WROT", "RotSpd")
            dv = await rot.read_data_value()
            assert dv.Value.Value == 1.27
            epoch = datetime(1970, 1, 1, tzinfo=UTC)
            assert dv.SourceTimestamp == epoch + timedelta(seconds=12.3)
            eu = await (await rot.get_child("0:EngineeringUnits")).read_value()
            assert eu.DisplayName.Text == "rad/s" and eu.UnitId == 12865
            wind = await node(c, "wt01", "FDI", "WindSpeed")
            eu = await (await wind.get_child("0:EngineeringUnits")).read_value()
            assert (await wind.read_value(), eu.DisplayName.Text) == (14.9, "m/s")
            modes = await node(c, "wt01", "FDI", "ModeProbabilities", "gain")
            names = {(await n.read_browse_name()).Name for n in await modes.get_children()}
            assert names == {"sigma=1", "sigma=0_667"}  # '.' is a delimiter of browse paths
            kf = await node(c, "wt01", "WALM", "kf")
            fields = {(await n.read_browse_name()).Name for n in await kf.get_children()}
            assert {"Level", "LevelName", "FaultType", "Estimate", "OnsetTime", "Acknowledged",
                    "Alarm"} <= fields  # fmt: skip
            cond = await node(c, "wt01", "WALM", "kf", "Alarm")
            assert (await cond.read_type_definition()) == ua.NodeId(ua.ObjectIds.AlarmConditionType)

    run(body)


def test_a_fault_reaches_the_subscription_as_level_2_with_an_event_of_severity_900(bridge):
    srv, s = bridge.srv, bridge.settings
    bridge.do(srv.set_alarm("/wt11", "kf", AlarmInput(1.0, OK)))

    async def body() -> None:
        async with client(s, "victor") as c:
            h = Handler()
            sub = await c.create_subscription(20, h)
            await sub.subscribe_events(c.nodes.server, ua.ObjectIds.AlarmConditionType)
            await sub.subscribe_data_change(await node(c, "wt11", "WALM", "kf", "Level"))
            assert await until(lambda: h.changes == [OK])
            bridge.do(srv.set_alarm("/wt11", "kf", AlarmInput(31.0, WARN, "pitch_gain", 0.7, 30.4)))
            bridge.do(
                srv.set_alarm("/wt11", "kf", AlarmInput(32.0, ERROR, "pitch_gain", 0.66, 30.4))
            )
            assert await until(lambda: h.changes[-1:] == [ERROR] and len(h.events) >= 2)
            ev = h.events[-1]
            assert ev.Severity == 900 and ev.SourceName == "wt11/kf"
            assert "pitch_gain" in ev.Message.Text and "0.66" in ev.Message.Text
            assert "30.4 s" in ev.Message.Text
            assert [e.Severity for e in h.events] == [500, 900]
            name = await node(c, "wt11", "WALM", "kf", "LevelName")
            acked = await node(c, "wt11", "WALM", "kf", "Acknowledged")
            assert (await name.read_value(), await acked.read_value()) == ("ERROR", False)

    run(body)


def test_anonymous_sessions_are_refused_unless_allowed(bridge, tmp_path):
    async def refused() -> None:
        with pytest.raises(ua.UaError):  # no anonymous token is offered
            async with client(bridge.settings, None):
                pass
        async with client(bridge.settings) as c:  # the bridge still serves
            assert await c.get_namespace_index("urn:hawt:fdi") > 0

    run(refused)
    bg = Background(settings(tmp_path, allow_anonymous=True))
    try:
        bg.do(bg.srv.set_alarm("/wt01", "kf", AlarmInput(1.0, ERROR, "pitch_gain", 0.6, 0.5)))

        async def allowed() -> None:
            async with client(bg.settings, None) as c:  # an anonymous viewer
                assert await (await node(c, "wt01", "WALM", "kf", "Level")).read_value() == ERROR
                h = Handler()
                sub = await c.create_subscription(20, h)
                await sub.subscribe_events(c.nodes.server, ua.ObjectIds.AlarmConditionType)
                bg.do(bg.srv.set_alarm("/wt01", "kf", AlarmInput(2.0, OK)))
                bg.do(
                    bg.srv.set_alarm("/wt01", "kf", AlarmInput(3.0, ERROR, "pitch_gain", 0.6, 2.5))
                )
                assert await until(lambda: h.events and h.events[-1].Severity == 900)
                eid = ua.Variant(h.events[-1].EventId, ua.VariantType.ByteString)
                cond = await node(c, "wt01", "WALM", "kf", "Alarm")
                with pytest.raises(ua.uaerrors.BadUserAccessDenied):
                    await cond.call_method(ACK, eid, ua.LocalizedText("anonymous"))

        run(allowed)
    finally:
        bg.close()


def test_wrong_passwords_and_unknown_users_are_refused_and_the_bridge_goes_on(bridge):
    before = bridge.srv.counters["sessions_refused"]

    async def body() -> None:
        for user, password in (("alice", "wrong"), ("mallory", "x"), ("alice", "")):
            with pytest.raises(ua.UaError):
                async with client(bridge.settings, user, password):
                    pass
        async with client(bridge.settings) as c:
            assert await c.get_namespace_index("urn:hawt:fdi") > 0

    run(body)
    assert bridge.srv.counters["sessions_refused"] - before == 3


def test_every_write_is_refused(bridge):
    srv = bridge.srv
    bridge.do(srv.set_alarm("/wt21", "kf", AlarmInput(1.0, ERROR, "pitch_gain", 0.6, 0.5)))
    bridge.do(srv.set_value("/wt21", "measurements/rotor_speed", 1.2, 1.0))
    denied = (ua.uaerrors.BadUserAccessDenied, ua.uaerrors.BadNotWritable)

    async def body() -> None:
        async with client(bridge.settings) as c:  # an operator
            level = await node(c, "wt21", "WALM", "kf", "Level")
            rot = await node(c, "wt21", "WROT", "RotSpd")
            for n, v in ((level, ua.Variant(0, ua.VariantType.Int32)),
                         (rot, ua.Variant(0.0, ua.VariantType.Double))):  # fmt: skip
                with pytest.raises(denied):
                    await n.write_value(v)
            name = c.get_node(ua.ObjectIds.Server_ServerStatus_BuildInfo_ProductName)
            with pytest.raises(denied):
                await name.write_value("pwned")
            with pytest.raises(ua.UaError):
                await (await node(c, "wt21")).add_object(2, "Intruder")
            assert await level.read_value() == ERROR
            assert await rot.read_value() == 1.2

    run(body)


def test_the_viewer_cannot_acknowledge_the_operator_can(bridge):
    srv, s = bridge.srv, bridge.settings
    bridge.do(srv.set_alarm("/wt31", "kf", AlarmInput(30.0, OK)))
    refused = srv.counters["acknowledge_refused"]

    async def body() -> None:
        async with client(s, "victor") as viewer, client(s, "alice") as op:
            h = Handler()
            sub = await viewer.create_subscription(20, h)
            await sub.subscribe_events(viewer.nodes.server, ua.ObjectIds.AlarmConditionType)
            bridge.do(
                srv.set_alarm("/wt31", "kf", AlarmInput(31.0, ERROR, "pitch_gain", 0.66, 30.4))
            )
            assert await until(lambda: any(e.SourceName == "wt31/kf" for e in h.events))
            ev = [e for e in h.events if e.SourceName == "wt31/kf"][-1]
            eid = ua.Variant(ev.EventId, ua.VariantType.ByteString)
            cond = await node(viewer, "wt31", "WALM", "kf", "Alarm")
            with pytest.raises(ua.uaerrors.BadUserAccessDenied):
                await cond.call_method(ACK, eid, ua.LocalizedText("not mine"))
            assert srv.counters["acknowledge_refused"] == refused + 1
            assert not [a for a in bridge.acks if a[0] == "/wt31"]
            acked = await node(op, "wt31", "WALM", "kf", "Acknowledged")
            assert await acked.read_value() is False
            cond = await node(op, "wt31", "WALM", "kf", "Alarm")
            bad = ua.Variant(b"no such event", ua.VariantType.ByteString)
            with pytest.raises(ua.uaerrors.BadEventIdUnknown):
                await cond.call_method(ACK, bad, ua.LocalizedText("?"))
            await cond.call_method(ACK, eid, ua.LocalizedText("crew sent"))
            assert await acked.read_value() is True
            assert await until(lambda: h.events[-1].Message.Text.endswith("acknowledged by alice"))
            with pytest.raises(ua.uaerrors.BadConditionBranchAlreadyAcked):
                await cond.call_method(ACK, eid, ua.LocalizedText("again"))

    run(body)
    acks = [a for a in bridge.acks if a[0] == "/wt31"]
    assert len(acks) == 1
    namespace, path, ack = acks[0]
    assert (namespace, path, ack.user, ack.comment) == ("/wt31", "kf", "alice", "crew sent")
    assert (ack.level, ack.onset_time) == (ERROR, 30.4)


def test_sign_and_encrypt_works_with_the_generated_certificate(tmp_path):
    client_key, client_cert = tmp_path / "client_key.pem", tmp_path / "client_cert.der"
    uri = "urn:hawt:test:client"
    s = settings(tmp_path, security=("Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt"))
    server_cert = Path(s.certificate_dir) / "server_cert.der"
    bg = Background(s)
    try:
        bg.do(bg.srv.set_alarm("/wt01", "kf", AlarmInput(1.0, WARN, "pitch_gain", 0.8, 0.5)))

        async def body() -> None:
            await setup_self_signed_certificate(client_key, client_cert, uri, "localhost",
                                                [ExtendedKeyUsageOID.CLIENT_AUTH],
                                                {"commonName": "test client"})  # fmt: skip
            endpoints = await Client(s.endpoint).connect_and_get_server_endpoints()
            policies = {e.SecurityPolicyUri.rsplit("#")[-1] for e in endpoints}
            assert policies == {"Basic256Sha256"}  # None is not offered unless asked for
            modes = {e.SecurityMode for e in endpoints}
            assert modes == {ua.MessageSecurityMode.Sign, ua.MessageSecurityMode.SignAndEncrypt}
            c = client(s)
            c.application_uri = uri
            await c.set_security(SecurityPolicyBasic256Sha256, str(client_cert), str(client_key),
                                 server_certificate=str(server_cert),
                                 mode=ua.MessageSecurityMode.SignAndEncrypt)  # fmt: skip
            async with c:
                assert await (await node(c, "wt01", "WALM", "kf", "Level")).read_value() == WARN
            with pytest.raises((ua.UaError, OSError, asyncio.TimeoutError)):
                async with client(s) as plain:  # no security: no endpoint for it
                    await plain.get_namespace_index("urn:hawt:fdi")

        run(body)
    finally:
        bg.close()
    key = Path(s.certificate_dir) / "server_key.pem"
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    cert = server_cert.read_bytes()
    asyncio.run(ensure_certificate(Path(s.certificate_dir)))  # the next start keeps it
    assert server_cert.read_bytes() == cert


def test_garbage_and_clients_that_drop_mid_subscription_never_stop_the_bridge(bridge):
    s = bridge.settings

    async def body() -> None:
        host, port = "127.0.0.1", int(s.endpoint.rsplit(":", 1)[1].split("/")[0])
        for junk in (b"\x00" * 64, b"HEL" + b"\xff" * 200, b"GET / HTTP/1.1\r\n\r\n"):
            _reader, writer = await asyncio.open_connection(host, port)
            writer.write(junk)
            await writer.drain()
            await asyncio.sleep(0.05)
            writer.close()
        c = client(s)
        await c.connect()
        sub = await c.create_subscription(20, Handler())
        await sub.subscribe_data_change(c.nodes.server_state)
        c.uaclient.protocol.transport.abort()  # drops without closing the session
        for name in ("_supervisor_task", "_stale_watchdog_task", "_renew_channel_task"):
            task = getattr(c, name, None)
            if task is not None:
                task.cancel()
        bridge.do(bridge.srv.set_alarm("/wt41", "kf", AlarmInput(2.0, ERROR, "pitch_gain", 0.6, 1)))
        async with client(s, "victor") as c2:
            assert await (await node(c2, "wt41", "WALM", "kf", "Level")).read_value() == ERROR

    run(body)


def test_two_turbines_are_kept_apart(bridge):
    srv = bridge.srv
    bridge.do(srv.set_alarm("/wt51", "kf", AlarmInput(5.0, ERROR, "pitch_gain", 0.6, 4.0)))
    bridge.do(srv.set_alarm("/wt52", "kf", AlarmInput(5.0, OK)))
    bridge.do(srv.set_value("/wt51", "measurements/rotor_speed", 1.1, 5.0))
    bridge.do(srv.set_value("/wt52", "measurements/rotor_speed", 1.3, 5.0))

    async def body() -> None:
        async with client(bridge.settings) as c:
            levels = [await (await node(c, t, "WALM", "kf", "Level")).read_value()
                      for t in ("wt51", "wt52")]  # fmt: skip
            speeds = [await (await node(c, t, "WROT", "RotSpd")).read_value()
                      for t in ("wt51", "wt52")]  # fmt: skip
            assert levels == [ERROR, OK] and speeds == [1.1, 1.3]
            onset = await (await node(c, "wt52", "WALM", "kf", "OnsetTime")).read_value()
            assert math.isnan(onset)

    run(body)


def test_fifty_concurrent_clients(bridge):
    srv = bridge.srv
    bridge.do(srv.set_alarm("/wt61", "kf", AlarmInput(1.0, OK)))
    sessions = srv.counters["sessions"]

    async def body() -> None:
        clients = [client(bridge.settings, "victor" if i % 2 else "alice") for i in range(50)]
        handlers = [Handler() for _ in clients]
        await asyncio.gather(*(c.connect() for c in clients))
        try:
            for c, h in zip(clients, handlers):
                sub = await c.create_subscription(20, h)
                await sub.subscribe_data_change(await node(c, "wt61", "WALM", "kf", "Level"))
            bridge.do(srv.set_alarm("/wt61", "kf", AlarmInput(2.0, ERROR, "pitch_gain", 0.6, 1.5)))
            assert await until(lambda: all(h.changes[-1:] == [ERROR] for h in handlers), 30)
        finally:
            await asyncio.gather(*(c.disconnect() for c in clients), return_exceptions=True)

    run(body)
    assert srv.counters["sessions"] - sessions == 50


def test_only_clients_in_the_trust_list_open_a_secured_session(tmp_path):
    """``scada.trusted_certificates``: a trusted client's SignAndEncrypt session works, an
    untrusted client's is refused (BadCertificateUntrusted), counted, and the bridge goes on."""
    from hawt_common.config import ConfigError
    from hawt_scada.trust import check_trusted_dir

    trusted_dir = tmp_path / "trusted"
    trusted_dir.mkdir()
    certs = {}

    async def make(name: str) -> None:
        key, cert = tmp_path / f"{name}_key.pem", tmp_path / f"{name}_cert.der"
        await setup_self_signed_certificate(key, cert, f"urn:hawt:test:{name}", "localhost",
                                            [ExtendedKeyUsageOID.CLIENT_AUTH],
                                            {"commonName": f"{name} client"})  # fmt: skip
        certs[name] = (key, cert)

    asyncio.run(make("trusted"))
    asyncio.run(make("stranger"))
    (trusted_dir / "trusted_cert.der").write_bytes(certs["trusted"][1].read_bytes())
    s = settings(tmp_path, security=("Basic256Sha256_SignAndEncrypt",),
                 trusted_certificates=str(trusted_dir))  # fmt: skip
    server_cert = Path(s.certificate_dir) / "server_cert.der"
    bg = Background(s)
    try:
        bg.do(bg.srv.set_alarm("/wt01", "kf", AlarmInput(1.0, WARN, "pitch_gain", 0.8, 0.5)))

        async def session(name: str) -> int:
            key, cert = certs[name]
            c = client(s)
            c.application_uri = f"urn:hawt:test:{name}"
            await c.set_security(SecurityPolicyBasic256Sha256, str(cert), str(key),
                                 server_certificate=str(server_cert),
                                 mode=ua.MessageSecurityMode.SignAndEncrypt)  # fmt: skip
            async with c:
                return await (await node(c, "wt01", "WALM", "kf", "Level")).read_value()

        async def body() -> None:
            refused = bg.srv.counters["sessions_refused"]
            assert await session("trusted") == WARN
            with pytest.raises(ua.UaStatusCodeError) as err:
                await session("stranger")
            assert err.value.code == ua.StatusCodes.BadCertificateUntrusted
            assert bg.srv.counters["sessions_refused"] == refused + 1
            assert await session("trusted") == WARN  # the bridge went on

        run(body)
    finally:
        bg.close()
    # refused up front, naming the field: a missing directory, one without certificates
    (tmp_path / "empty").mkdir()
    for bad in (tmp_path / "nowhere", tmp_path / "empty", certs["trusted"][1]):
        with pytest.raises(ConfigError, match="scada.trusted_certificates"):
            check_trusted_dir({"trusted_certificates": str(bad)})


def test_a_repeated_alarm_keeps_the_source_timestamp_of_its_change(bridge):
    """The latched alarm is republished every sample: a field is written when it changes, so
    its source timestamp is the stamp of the message that changed it."""
    srv, s = bridge.srv, bridge.settings
    for t, level in ((1.0, OK), (2.0, WARN), (3.0, WARN), (4.0, WARN), (5.0, ERROR)):
        fault = "pitch_gain" if level else "none"
        bridge.do(srv.set_alarm("/wt12", "kf", AlarmInput(t, level, fault, 0.7, 1.5)))
        if t == 4.0:
            stamps_at_4 = bridge.do(_stamps(s))
    stamps = bridge.do(_stamps(s))
    epoch = datetime(1970, 1, 1)
    at = {k: (v - epoch).total_seconds() for k, v in stamps_at_4.items()}
    assert at == {"Level": 2.0, "LevelName": 2.0, "FaultType": 2.0, "Estimate": 1.0}
    assert (stamps["Level"] - epoch).total_seconds() == 5.0  # the change to ERROR
    assert (stamps["FaultType"] - epoch).total_seconds() == 2.0  # unchanged since 2 s


async def _stamps(s: Settings) -> dict[str, datetime]:
    async with client(s, "victor") as c:
        out = {}
        for name in ("Level", "LevelName", "FaultType", "Estimate"):
            dv = await (await node(c, "wt12", "WALM", "kf", name)).read_data_value()
            out[name] = dv.SourceTimestamp.replace(tzinfo=None)
        return out
