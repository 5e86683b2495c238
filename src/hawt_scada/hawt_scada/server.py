"""The asyncua OPC UA server of the bridge: security, users, the address space and alarm events.

Runs on one asyncio loop. The ROS shell (:mod:`hawt_scada.node`) hands it messages through
:meth:`ScadaServer.submit` (thread-safe); the alarm logic is :mod:`hawt_scada.alarms`, the tree
:mod:`hawt_scada.model`. Security (issue 12):

* Anonymous sessions are refused unless ``allow_anonymous`` (then they are viewers); users come
  from the users file (:mod:`hawt_scada.users`), a wrong password or an unknown user is refused
  with BadUserAccessDenied and logged.
* Basic256Sha256 Sign and SignAndEncrypt; the policy None only when asked for ("none"). The
  server's key and self-signed certificate are generated on first start into
  ``certificate_dir`` (key file mode 0600).
* No client can write: Write, AddNodes, DeleteNodes, AddReferences, DeleteReferences and
  HistoryUpdate requests are refused with BadUserAccessDenied for every user, and no variable
  is writable (BadUserAccessDenied per node if a write got through).
* Acknowledge (on an alarm condition, Part 9) is for operators; a viewer gets
  BadUserAccessDenied.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from asyncua import Node, Server, ua

from hawt_scada import model
from hawt_scada.access import (
    APP_URI,
    CALLER,
    POLICIES,
    Roles,
    Settings,
    Users,
    ensure_certificate,
)
from hawt_scada.ack_store import load_acks, save_acks
from hawt_scada.alarms import Acknowledgement, AlarmCondition, AlarmEvent, AlarmInput
from hawt_scada.trust import check_trusted_dir, client_validator
from hawt_scada.users import UserEntry

LOG = logging.getLogger("hawt_scada")
EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
_ACK_METHOD = ua.NodeId(ua.ObjectIds.AcknowledgeableConditionType_Acknowledge)
_REFRESH_METHOD = ua.NodeId(ua.ObjectIds.ConditionType_ConditionRefresh)
# the alarm fields of a new source (model.ALARM_FIELDS): no alarm
_ALARM_INITIAL = {
    "Level": 0,
    "LevelName": "OK",
    "FaultType": "none",
    "Estimate": math.nan,
    "OnsetTime": math.nan,
    "Acknowledged": True,
    "Suppressed": 0,
}
# the condition node's state, kept equal to its last event (a late client reads the EventId
# to acknowledge, or calls ConditionRefresh)
_CONDITION_FIELDS = (
    "EventId",
    "Severity",
    "Message",
    "Time",
    "Retain",
    "ActiveState/Id",
    "AckedState/Id",
)


_UNSET = object()


def _same(a: Any, b: Any) -> bool:
    """Whether two field values are equal (NaN equals NaN)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def cache_subtypes(view: Any) -> None:
    """Memoise the subtypes of each reference type in asyncua's ViewService (the server's).

    asyncua 2.1.0 walks the reference-type tree for every reference a browse checks
    (``ViewService._get_sub_ref``, a recursive generator, no cache), and instantiating an
    AlarmConditionType browses each of its ~90 children: a turbine's alarm source took
    ~0.3 s of the loop, growing with the address space, and client browses paid the same walk.
    The reference-type tree is fixed once the server has started (the bridge adds no reference
    types), so each type's subtypes are computed once."""
    walk = view._get_sub_ref
    cache: dict[ua.NodeId, frozenset[ua.NodeId]] = {}

    def sub_refs(ref: ua.NodeId) -> frozenset[ua.NodeId]:
        subs = cache.get(ref)
        if subs is None:
            subs = cache[ref] = frozenset(walk(ref))
        return subs

    view._get_sub_ref = sub_refs


def source_time(stamp: float) -> datetime | None:
    """A plant-clock stamp [s] as an OPC UA source timestamp (the epoch plus the stamp)."""
    if not math.isfinite(stamp) or not 0 <= stamp < 1e11:
        return None
    return EPOCH + timedelta(seconds=stamp)


@dataclass
class SourceNodes:
    """The nodes of one alarm source of one turbine, with its alarm logic."""

    turbine: str
    path: str  # ROS path under fdi/ ('imm/gain')
    alarm: AlarmCondition
    folder: Node
    values: dict[str, Node]
    condition: Node
    events: Any  # asyncua EventGenerator
    event_ids: deque[bytes] = field(default_factory=lambda: deque(maxlen=32))
    condition_fields: dict[str, Node] = field(default_factory=dict)
    shown: dict[str, Any] = field(default_factory=dict)  # the fields' last written values


@dataclass
class TurbineNodes:
    """The nodes of one turbine."""

    name: str
    namespace: str
    root: Node
    folders: dict[str, Node]
    values: dict[str, Node] = field(default_factory=dict)
    sources: dict[str, SourceNodes] = field(default_factory=dict)


class ScadaServer:
    """The OPC UA server and the bridge's state (one per process, on one asyncio loop)."""

    def __init__(
        self,
        settings: Settings,
        users: dict[str, UserEntry],
        on_acknowledge: Callable[[str, str, Acknowledgement], None] | None = None,
    ) -> None:
        self.settings, self.users = settings, users
        self.on_acknowledge = on_acknowledge  # (namespace, path, ack), called on the loop
        self.counters = {
            "sessions": 0,
            "sessions_refused": 0,
            "events": 0,
            "acknowledged": 0,
            "acknowledge_refused": 0,
            "inputs_dropped": 0,
            "values_coalesced": 0,
        }
        self.turbines: dict[str, TurbineNodes] = {}
        self._by_condition: dict[ua.NodeId, SourceNodes] = {}
        self.loop: asyncio.AbstractEventLoop | None = None
        self.server: Server | None = None
        self.idx = 0
        self._worker: asyncio.Task[None] | None = None
        self.last_update = 0.0  # monotonic time the last input was applied (benchmarks)
        self.plant: Node | None = None
        self._lock = threading.Lock()
        self._inbox: deque[tuple[str, Any]] = deque()
        self._wake = asyncio.Event()
        self._wake_pending = False
        self._latest: dict[tuple[str, str, str], tuple[Any, ...]] = {}
        self._saved = load_acks(settings.state_file)  # (namespace, path) -> Acknowledgement
        self._notifiers: set[ua.NodeId] = set()

    # -- lifecycle -------------------------------------------------------------------------
    async def start(self) -> None:
        """Certificates, endpoints, users, the plant folder, the Acknowledge method; listen."""
        self.loop = asyncio.get_running_loop()
        server = Server(
            user_manager=Users(self.users, self.settings.allow_anonymous, self.counters)
        )
        await server.init()
        cache_subtypes(server.iserver.view_service)
        server.set_endpoint(self.settings.endpoint)
        server.set_server_name("HAWT FDI SCADA bridge")
        await server.set_application_uri(APP_URI)
        tokens: list[type] = [ua.UserNameIdentityToken]
        if self.settings.allow_anonymous:
            tokens.append(ua.AnonymousIdentityToken)
        server.set_identity_tokens(tokens)
        secure = [p for p in self.settings.security if p != "none"]
        if secure:
            key, cert = await ensure_certificate(Path(self.settings.certificate_dir).expanduser())
            await server.load_certificate(str(cert))
            await server.load_private_key(str(key))
        server.set_security_policy([POLICIES[p] for p in self.settings.security], Roles())
        trusted = check_trusted_dir({"trusted_certificates": self.settings.trusted_certificates})
        if trusted is not None:
            server.set_certificate_validator(await client_validator(trusted, self.counters))
        self.idx = await server.register_namespace(model.NAMESPACE_URI)
        self.plant = await server.nodes.objects.add_object(
            ua.NodeId(model.PLANT, self.idx), ua.QualifiedName(model.PLANT, self.idx)
        )
        server.link_method(server.get_node(_ACK_METHOD), self._acknowledge)
        server.link_method(server.get_node(_REFRESH_METHOD), self._refresh)
        self.server = server
        await server.start()
        gc.freeze()  # the standard address space (see source())
        self._worker = asyncio.create_task(self._drain())
        LOG.info(
            "OPC UA server on %s (%s)", self.settings.endpoint, ", ".join(self.settings.security)
        )

    async def stop(self) -> None:
        """Stop serving (clients are disconnected)."""
        if self._worker is not None:
            self._worker.cancel()
            try:
                await self._worker
            except asyncio.CancelledError:
                pass
        if self.server is not None:
            await self.server.stop()

    # -- input from ROS (any thread) -------------------------------------------------------
    def submit(self, kind: str, *args: Any) -> None:
        """Queue one ROS message for the loop: 'value', 'modes', 'alarm' or 'ack' (thread-safe).

        Alarms and acknowledgements are applied in order, every one. Values are coalesced: if
        the loop is behind, only the latest value of each topic is applied (counted in
        ``values_coalesced``), so a burst cannot grow the queue without bound. Messages are
        handed over in batches: the loop is woken once per batch, not once per message."""
        loop = self.loop
        if loop is None or loop.is_closed():
            self.counters["inputs_dropped"] += 1
            return
        with self._lock:
            if kind in ("value", "modes"):
                key = (kind, args[0], args[1])
                pending = key in self._latest
                self._latest[key] = args
                if pending:
                    self.counters["values_coalesced"] += 1
                    return
                self._inbox.append(("latest", key))
            else:
                self._inbox.append((kind, args))
            wake, self._wake_pending = not self._wake_pending, True
        if wake:
            try:
                loop.call_soon_threadsafe(self._wake.set)
            except RuntimeError:  # loop closed while shutting down
                self.counters["inputs_dropped"] += 1

    async def _drain(self) -> None:
        handlers = {
            "value": self.set_value,
            "modes": self.set_modes,
            "alarm": self.set_alarm,
            "ack": self.restore_ack,
        }
        while True:
            await self._wake.wait()
            self._wake.clear()
            with self._lock:
                self._wake_pending = False
                batch = list(self._inbox)
                self._inbox.clear()
            # alarms and acknowledgements first (in their order), then the latest values: an
            # alarm does not wait behind a tick's worth of values (a stable sort, O(n))
            batch.sort(key=lambda item: item[0] == "latest")
            for i, (kind, args) in enumerate(batch):
                if kind == "latest":
                    with self._lock:
                        kind, args = args[0], self._latest.pop(args)
                try:
                    await handlers[kind](*args)
                except Exception:  # a bad message must never stop the bridge
                    LOG.exception("could not apply a %s message", kind)
                if i % 200 == 199:
                    # the clients' requests now and then (not after every message: each yield
                    # may hand the GIL to the ROS thread for a whole switch interval)
                    await asyncio.sleep(0)
            self.last_update = time.monotonic()

    # -- the address space -----------------------------------------------------------------
    async def turbine(self, namespace: str) -> TurbineNodes:
        """The nodes of the turbine of ``namespace``, created on first use."""
        name = model.turbine_name(namespace)
        t = self.turbines.get(name)
        if t is not None:
            return t
        assert self.plant is not None
        root = await self.plant.add_object(self._id(name), self._q(name))
        folders = {}
        for folder in ("WROT", "FDI", model.ALARM_FOLDER):
            folders[folder] = await root.add_object(self._id(name, folder), self._q(folder))
        t = TurbineNodes(name, namespace, root, folders)
        self.turbines[name] = t
        LOG.info("turbine %s (%s)", name, namespace)
        return t

    def _id(self, *parts: str) -> ua.NodeId:
        return ua.NodeId("/".join((model.PLANT, *parts)), self.idx)

    def _q(self, name: str) -> ua.QualifiedName:
        return ua.QualifiedName(name, self.idx)

    async def _variable(
        self,
        parent: Node,
        node_id: ua.NodeId,
        name: str,
        value: Any,
        vtype: ua.VariantType,
        unit: model.Unit | None = None,
    ) -> Node:
        var = await parent.add_variable(node_id, self._q(name), ua.Variant(value, vtype))
        if unit is not None:
            eu = ua.EUInformation(
                NamespaceUri=model.UNECE_URI,
                UnitId=unit.unit_id,
                DisplayName=ua.LocalizedText(unit.symbol),
                Description=ua.LocalizedText(unit.description),
            )
            await var.add_property(
                ua.NodeId(f"{node_id.Identifier}/EngineeringUnits", self.idx),
                "EngineeringUnits",
                eu,
            )
        return var

    async def _write(self, node: Node, value: Any, vtype: ua.VariantType, stamp: float) -> None:
        dv = ua.DataValue(
            ua.Variant(value, vtype),
            SourceTimestamp=source_time(stamp),
            ServerTimestamp=datetime.now(UTC),
        )
        await self.server.write_attribute_value(node.nodeid, dv)  # type: ignore[union-attr]

    async def set_value(self, namespace: str, topic: str, value: float, stamp: float) -> None:
        """A physical value (a topic of :data:`model.VALUES`) at its sample's stamp [s]."""
        spec = model.VALUE_BY_TOPIC[topic]
        t = await self.turbine(namespace)
        node = t.values.get(spec.name)
        if node is None:
            node = await self._variable(
                t.folders[spec.folder],
                self._id(t.name, spec.folder, spec.name),
                spec.name,
                math.nan,
                ua.VariantType.Double,
                spec.unit,
            )
            t.values[spec.name] = node
        await self._write(node, float(value), ua.VariantType.Double, stamp)

    async def set_modes(
        self, namespace: str, bank: str, labels: list[str], values: list[float], stamp: float
    ) -> None:
        """The mode probabilities of an IMM bank, one variable per labelled mode."""
        t = await self.turbine(namespace)
        key = f"{model.MODES_FOLDER}/{bank}"
        folder = t.folders.get(key)
        if folder is None:
            modes = t.folders.get(model.MODES_FOLDER)
            if modes is None:
                modes = await t.folders["FDI"].add_object(
                    self._id(t.name, "FDI", model.MODES_FOLDER), self._q(model.MODES_FOLDER)
                )
                t.folders[model.MODES_FOLDER] = modes
            folder = await modes.add_object(self._id(t.name, "FDI", key), self._q(bank))
            t.folders[key] = folder
        for label, value in zip(labels, values, strict=False):
            name = model.mode_label(label)
            vkey = f"{key}/{name}"
            node = t.values.get(vkey)
            if node is None:
                node = await self._variable(
                    folder,
                    self._id(t.name, "FDI", vkey),
                    name,
                    math.nan,
                    ua.VariantType.Double,
                    model.ONE,
                )
                t.values[vkey] = node
            await self._write(node, float(value), ua.VariantType.Double, stamp)

    async def source(self, namespace: str, path: str) -> SourceNodes:
        """The nodes and the alarm condition of one alarm source, created on first use."""
        t = await self.turbine(namespace)
        name = path.replace("/", "_")
        s = t.sources.get(name)
        if s is not None:
            return s
        folder = await t.folders[model.ALARM_FOLDER].add_object(
            self._id(t.name, model.ALARM_FOLDER, name), self._q(name)
        )
        alarm = AlarmCondition(
            t.name, name, self.settings.chatter_max_changes, self.settings.chatter_window
        )
        values = await self._alarm_fields(t, folder, name)
        assert self.server is not None
        condition = await folder.add_object(
            self._id(t.name, model.ALARM_FOLDER, name, "Alarm"),
            self._q("Alarm"),
            objecttype=ua.ObjectIds.AlarmConditionType,
        )
        # emitted by the Server object (where alarm clients subscribe), then by the turbine's
        gen = await self.server.get_event_generator(ua.ObjectIds.AlarmConditionType)
        ev = gen.event
        ev.SourceNode = folder.nodeid
        ev.SourceName = f"{t.name}/{name}"
        ev.ConditionName = f"{t.name}/{name}"
        ev.NodeId = condition.nodeid  # the ConditionId
        saved = self._saved.get((t.namespace, path))
        if saved is not None:
            alarm.restore_ack(saved)  # a restarted bridge: applies to the same standing alarm
        s = SourceNodes(t.name, path, alarm, folder, values, condition, gen)
        for field_path in _CONDITION_FIELDS:
            try:
                s.condition_fields[field_path] = await condition.get_child(
                    [f"0:{p}" for p in field_path.split("/")]
                )
            except ua.UaError:
                pass
        t.sources[name] = s
        self._by_condition[condition.nodeid] = s
        # the address space lives as long as the server: out of the cyclic garbage collector's
        # sight (gc.freeze), which otherwise walks its million objects in every full collection
        # (pauses of up to a second, the p99 of the 100-turbine benchmark)
        gc.freeze()
        await asyncio.sleep(0)  # ~40 ms of node creation: let the clients' requests in
        return s

    async def _alarm_fields(self, t: TurbineNodes, folder: Node, name: str) -> dict[str, Node]:
        """The variables of an alarm source under ``WALM/<name>``, at OK."""
        values = {}
        for fname, (vtype, unit) in model.ALARM_FIELDS.items():
            values[fname] = await self._variable(
                folder,
                self._id(t.name, model.ALARM_FOLDER, name, fname),
                fname,
                _ALARM_INITIAL[fname],
                getattr(ua.VariantType, vtype),
                unit,
            )
        return values

    async def set_alarm(self, namespace: str, path: str, alarm_in: AlarmInput) -> None:
        """One FDI alarm message: the alarm logic decides; nodes and an event follow."""
        s = await self.source(namespace, path)
        event = s.alarm.update(alarm_in)
        await self._show(s, alarm_in.stamp)
        if event is not None:
            await self._emit(s, event.message, event)

    async def _show(self, s: SourceNodes, stamp: float) -> None:
        a = s.alarm
        V = ua.VariantType
        for fname, value, vtype in (
            ("Level", a.level, V.Int32),
            ("LevelName", a.level_name, V.String),
            ("FaultType", a.fault_type, V.String),
            ("Estimate", a.estimate, V.Double),
            ("OnsetTime", a.onset_time, V.Double),
            ("Acknowledged", a.acked, V.Boolean),
            ("Suppressed", a.suppressed, V.UInt32),
        ):
            # the latched alarm is republished every sample, mostly unchanged: a field is
            # written when its value changes (its source timestamp: the stamp of the message
            # that changed it), not 7 writes per message for nothing a subscriber would see
            last = s.shown.get(fname, _UNSET)
            if last is _UNSET or not _same(last, value):
                s.shown[fname] = value
                await self._write(s.values[fname], value, vtype, stamp)

    async def _emit(self, s: SourceNodes, message: str, event: AlarmEvent | None) -> None:
        """Trigger the condition's event on the Server object and on the turbine object."""
        a, ev = s.alarm, s.events.event
        ev.Severity = a.severity
        setattr(ev, "ActiveState/Id", a.level > 0)
        ev.ActiveState = ua.LocalizedText("Active" if a.level > 0 else "Inactive")
        setattr(ev, "AckedState/Id", a.acked)
        ev.AckedState = ua.LocalizedText("Acknowledged" if a.acked else "Unacknowledged")
        setattr(ev, "EnabledState/Id", True)
        ev.EnabledState = ua.LocalizedText("Enabled")
        ev.Retain = a.level > 0 or not a.acked
        if a.ack is not None:
            ev.ClientUserId = a.ack.user
            ev.Comment = ua.LocalizedText(a.ack.comment)
        when = source_time(event.stamp) if event is not None else None
        await s.events.trigger(time_attr=when or datetime.now(UTC), message=message)
        s.event_ids.append(ev.EventId.Value if isinstance(ev.EventId, ua.Variant) else ev.EventId)
        # the same event (same EventId) to clients subscribed to the turbine's object
        t = self.turbines[s.turbine]
        emitting = ev.emitting_node
        ev.emitting_node = t.root.nodeid
        try:
            assert self.server is not None
            if t.root.nodeid not in self._notifiers:
                await t.root.set_event_notifier([ua.EventNotifier.SubscribeToEvents])
                self._notifiers.add(t.root.nodeid)
            await self.server.iserver.isession.subscription_service.trigger_event(ev)
        finally:
            ev.emitting_node = emitting
        self.counters["events"] += 1
        await self._write_condition(s)

    async def _write_condition(self, s: SourceNodes) -> None:
        """The condition node's fields from its event (what a late client reads)."""
        ev, V = s.events.event, ua.VariantType
        values = {
            "EventId": (
                ev.EventId.Value if isinstance(ev.EventId, ua.Variant) else ev.EventId,
                V.ByteString,
            ),
            "Severity": (ev.Severity, V.UInt16),
            "Message": (ev.Message, V.LocalizedText),
            "Time": (ev.Time, V.DateTime),
            "Retain": (bool(ev.Retain), V.Boolean),
            "ActiveState/Id": (s.alarm.level > 0, V.Boolean),
            "AckedState/Id": (s.alarm.acked, V.Boolean),
        }
        for name, node in s.condition_fields.items():
            value, vtype = values[name]
            if value is not None:
                await self.server.write_attribute_value(  # type: ignore[union-attr]
                    node.nodeid, ua.DataValue(ua.Variant(value, vtype))
                )

    async def _refresh(self, parent: ua.NodeId, subscription_id: Any = None) -> ua.StatusCode:
        """Part 9 ConditionRefresh(SubscriptionId): the retained conditions' last events again."""
        sid = subscription_id.Value if isinstance(subscription_id, ua.Variant) else subscription_id
        assert self.server is not None
        service = self.server.iserver.isession.subscription_service
        for t in self.turbines.values():
            for s in t.sources.values():
                ev = s.events.event
                if ev.EventId is not None and ev.Retain:
                    await service.trigger_event(ev, subscription_id=sid)
        return ua.StatusCode(ua.StatusCodes.Good)

    async def restore_ack(self, namespace: str, path: str, ack: Acknowledgement) -> None:
        """An acknowledgement read back from ROS (latched): a restarted bridge keeps it."""
        s = await self.source(namespace, path)
        if s.alarm.restore_ack(ack):
            await self._show(s, s.alarm.stamp)
            ev = s.events.event
            setattr(ev, "AckedState/Id", True)
            ev.AckedState = ua.LocalizedText("Acknowledged")
            ev.Retain = s.alarm.level > 0
            await self._write_condition(s)

    async def _acknowledge(
        self, parent: ua.NodeId, event_id: Any = None, comment: Any = None
    ) -> ua.StatusCode:
        """Part 9 Acknowledge(EventId, Comment) on a condition; operators only."""
        user = CALLER.get(None)
        role = "viewer"
        if user is not None and user.name in self.users:
            role = self.users[user.name].role
        s = self._by_condition.get(parent)
        if role != "operator":
            self.counters["acknowledge_refused"] += 1
            LOG.warning("refused Acknowledge by %s (role %s)", getattr(user, "name", None), role)
            return ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
        if s is None:
            return ua.StatusCode(ua.StatusCodes.BadNodeIdInvalid)
        eid = event_id.Value if isinstance(event_id, ua.Variant) else event_id
        if eid not in s.event_ids:
            return ua.StatusCode(ua.StatusCodes.BadEventIdUnknown)
        text = comment.Value if isinstance(comment, ua.Variant) else comment
        text = text.Text if isinstance(text, ua.LocalizedText) else text
        ack = s.alarm.acknowledge(str(user.name), time.time(), str(text or "")[:500])
        if ack is None:
            return ua.StatusCode(ua.StatusCodes.BadConditionBranchAlreadyAcked)
        self.counters["acknowledged"] += 1
        self._saved[(self.turbines[s.turbine].namespace, s.path)] = ack
        save_acks(self.settings.state_file, self._saved)
        LOG.info("%s/%s acknowledged by %s", s.turbine, s.alarm.source, ack.user)
        await self._show(s, s.alarm.stamp)
        await self._emit(s, f"{s.turbine}/{s.alarm.source}: acknowledged by {ack.user}", None)
        if self.on_acknowledge is not None:
            self.on_acknowledge(self.turbines[s.turbine].namespace, s.path, ack)
        return ua.StatusCode(ua.StatusCodes.Good)
