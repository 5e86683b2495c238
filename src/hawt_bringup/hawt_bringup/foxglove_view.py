"""The live view: every topic of a running graph or farm over the Foxglove WebSocket protocol.

``hawt view`` (any graph or farm on the domain) and ``hawt launch --foxglove`` (one more
supervised process of the launched graph) run the node ``foxglove_view``: a thin rclpy shell
(:class:`FoxgloveViewNode`) around :class:`ViewServer`, the Foxglove side (foxglove-sdk, no
rclpy), which serves one channel per ROS topic on ``ws://127.0.0.1:8765`` by default.

* Topics: every topic with a publisher (``/rosout`` and ``/parameter_events`` excepted) in the
  ``namespaces`` given, else in the node's own namespace when it is not ``/`` (``hawt launch
  --foxglove``), else in every namespace; the graph's global ``/clock`` and ``/diagnostics``
  always. The graph is looked at every ``discovery_period`` s, so turbines started later appear
  (advertised to the connected clients at once).
* Bytes: raw subscriptions (the serialized CDR as it came, never deserialized) logged on a
  channel with message encoding ``cdr`` and schema encoding ``ros2msg``, whose schema is the
  full message definition with its dependencies as rosbag2's MCAP files carry it
  (:func:`hawt_bag.message_definition`, the project's bag writer's schemas).
* QoS: each contract topic with its class's reliability and durability
  (:func:`hawt_common.qos.profile`: alarms latched, so a late view gets the standing alarm, and
  sends a latched topic's last message to each client that subscribes later), but a bounded
  history, KEEP_LAST(:data:`VIEW_DEPTH`), for the KEEP_ALL stream classes: a view
  that falls behind drops its oldest samples instead of applying back-pressure to the graph
  (as the SCADA bridge). A topic outside the contract takes the QoS its publishers offer.
* Log time: the header stamp of a message that has one (JointState, Imu, DiagnosticArray,
  Clock); else the graph's time when it was published: the latest ``/clock`` published before
  it (by the DDS source timestamps, as the recorder logs it), the wall clock while the graph has
  no ``/clock``. So stamped and headerless messages share one time line, as in a recorded bag.
  The server has Foxglove's ``time`` capability and broadcasts that time at 10 Hz; a ``/clock``
  that goes back (a new run) starts a new session, so that clients clear their plots.
"""

from __future__ import annotations

import argparse
import bisect
import sys
import time
from collections import deque
from collections.abc import Sequence
from functools import cache
from typing import Any

from hawt_bag.cdr import CdrError, decode_clock, stamp_ns_of
from hawt_common.errors import HawtError
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hawt_bringup.verbs.view import DEFAULT_HOST, DEFAULT_PORT, add_view_arguments
from hawt_common import topics as T

SUBPROTOCOL = "foxglove.sdk.v1"  # what the SDK's server accepts (also foxglove.sdk.v1.1)
VIEW_DEPTH = 100  # history of the view's subscriptions to the KEEP_ALL stream topics
IGNORED_TOPICS = frozenset({"/rosout", "/parameter_events"})
TIME_PERIOD_S = 0.1  # ViewServer.tick: the graph's time, latched messages to new subscribers
MAX_CLOCKS = 20000  # /clock messages kept to place headerless messages on the time line


class ViewError(HawtError, RuntimeError):
    """The view cannot serve (the port is in use, a bad host)."""


# -- the topic contract: which QoS class a discovered topic has ---------------------------------
@cache
def contract_qos() -> dict[str, str]:
    """Name -> QoS class of every topic of the contract (:mod:`hawt_common.topics`) and of every
    registered estimator kind; names relative to the turbine namespace unless they start with
    ``/``."""
    from hawt_fdi_common.registry import kinds

    out = {t.name: t.qos for t in vars(T).values() if isinstance(t, T.Topic)}
    for kind in kinds():
        out.update({t.name: t.qos for t in kind.topics})
    return out


def qos_class_of(name: str) -> str | None:
    """The contract's QoS class of the absolute topic ``name`` (``/wt01/fdi/kf/alarm``:
    ``state``), None for a topic outside the contract."""
    table = contract_qos()
    if name in table:
        return table[name]
    best = ""
    for rel in table:
        if not rel.startswith("/") and name.endswith("/" + rel) and len(rel) > len(best):
            best = rel
    return table[best] if best else None


def accepted(name: str, namespaces: Sequence[str]) -> bool:
    """Whether the view serves the topic ``name``: every topic when ``namespaces`` is empty,
    else those in one of them, and the graph's global topics (``/clock``, ``/diagnostics``)."""
    if name in IGNORED_TOPICS:
        return False
    if not namespaces or name in (T.CLOCK.name, T.DIAGNOSTICS.name):
        return True
    return any(name.startswith(ns.rstrip("/") + "/") for ns in namespaces)


def normalize_namespaces(namespaces: Sequence[str] | None) -> list[str]:
    """``['wt01', '/wt02/']`` -> ``['/wt01', '/wt02']`` (empty entries dropped)."""
    return ["/" + ns.strip("/") for ns in namespaces or [] if ns.strip("/")]


# -- time ----------------------------------------------------------------------------------------
class TimeLine:
    """The graph's time of a headerless message from its DDS source timestamp: the sim time of
    the latest ``/clock`` published at or before it; the wall clock while no ``/clock`` came."""

    def __init__(self) -> None:
        self._src: list[int] = []  # source timestamps of /clock messages [wall ns], ascending
        self._sim: list[int] = []  # their sim times [ns]

    def on_clock(self, source_ns: int, sim_ns: int) -> bool:
        """Record a ``/clock`` message; True when the time went back (a new run: the table
        restarts with it)."""
        restarted = bool(self._sim) and sim_ns < self._sim[-1]
        if restarted:
            self._src.clear()
            self._sim.clear()
        if self._src and source_ns < self._src[-1]:
            source_ns = self._src[-1]  # keep the table sorted with a jumping wall clock
        self._src.append(source_ns)
        self._sim.append(sim_ns)
        if len(self._src) > MAX_CLOCKS:
            del self._src[: MAX_CLOCKS // 2]
            del self._sim[: MAX_CLOCKS // 2]
        return restarted

    def time_of(self, source_ns: int) -> int:
        """The graph's time [ns] of a message published at ``source_ns`` (wall ns)."""
        if not self._src:
            return time.time_ns()
        i = bisect.bisect_right(self._src, source_ns) - 1
        return self._sim[max(i, 0)]

    def now(self) -> int:
        """The graph's current time [ns]: the latest ``/clock``, else the wall clock."""
        return self._sim[-1] if self._sim else time.time_ns()


# -- the Foxglove side --------------------------------------------------------------------------
class Forwarder:
    """The raw-subscription callback of one topic: logs its bytes on its channel (a latched
    topic's last message is kept, for the clients that subscribe later)."""

    __slots__ = ("channel", "count", "last", "latched", "stamped", "timeline", "topic")

    def __init__(
        self, topic: str, channel: Any, stamped: bool, timeline: TimeLine, latched: bool = False
    ) -> None:
        self.topic = topic
        self.channel = channel
        self.stamped = stamped
        self.timeline = timeline
        self.latched = latched
        self.last: tuple[bytes, int] | None = None  # a latched topic's (bytes, log time)
        self.count = 0  # messages forwarded to the clients

    def log_time(self, data: bytes, info: dict[str, int]) -> int:
        """The header stamp of a stamped message, else the graph's time at its publication."""
        if self.stamped:
            try:
                return max(stamp_ns_of(data), 0)
            except CdrError:
                pass
        return self.timeline.time_of(int(info["source_timestamp"]))

    def __call__(self, data: bytes, info: dict[str, int]) -> None:
        """Forward one message (``info``: rclpy's message info) if a client subscribed."""
        if self.latched:
            self.last = (data, self.log_time(data, info))
            if self.channel.has_sinks():
                self.channel.log(data, log_time=self.last[1])
                self.count += 1
        elif self.channel.has_sinks():  # else no client subscribed to it: nothing to do
            self.channel.log(data, log_time=self.log_time(data, info))
            self.count += 1


class ClockForwarder(Forwarder):
    """The ``/clock`` callback: the time line first (every message), then as any topic."""

    __slots__ = ("on_restart",)

    def __init__(self, topic: str, channel: Any, timeline: TimeLine, on_restart: Any) -> None:
        super().__init__(topic, channel, True, timeline)
        self.on_restart = on_restart

    def __call__(self, data: bytes, info: dict[str, int]) -> None:
        """Advance the time line (a new session if it went back), then forward."""
        try:
            sim = decode_clock(data)
        except CdrError:
            return
        if self.timeline.on_clock(int(info["source_timestamp"]), sim):
            self.on_restart()
        super().__call__(data, info)


class _Subscriptions:
    """The server's listener: notes which channels clients subscribe to (called on the
    server's thread: it only appends to a deque, :meth:`ViewServer.tick` does the rest)."""

    def __init__(self) -> None:
        self.new: deque[int] = deque()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed to ``channel``."""
        self.new.append(channel.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """A client unsubscribed from ``channel`` (or left): nothing to do."""


class ViewServer:
    """A Foxglove WebSocket server with one channel per ROS topic (no rclpy): :meth:`add`
    returns the callback that forwards a topic's serialized messages; :meth:`tick` (10 Hz)
    sends the graph's time and a latched topic's last message to a client that subscribed."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
        import foxglove
        from foxglove.websocket import Capability

        self.context = foxglove.Context()  # this server's channels only
        self._listener = _Subscriptions()
        try:
            self.server = foxglove.start_server(
                name="hawt view",
                host=host,
                port=port,
                context=self.context,
                capabilities=[Capability.Time],
                server_listener=self._listener,
            )
        except (RuntimeError, ValueError, OverflowError) as exc:
            raise ViewError(
                f"expected to serve the Foxglove WebSocket on {host}:{port}, found "
                f"{str(exc).removeprefix('FoxgloveError: ')} (another view? --port N)"
            ) from None
        self.host = host
        self.port = self.server.port  # port 0: the one the system chose
        self.timeline = TimeLine()
        self.forwarders: dict[str, Forwarder] = {}
        self._by_channel: dict[int, Forwarder] = {}
        self._closed = False

    @property
    def url(self) -> str:
        """The address a client opens (Foxglove: Open connection -> Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def add(self, topic: str, msgtype: str, latched: bool = False) -> Forwarder:
        """The channel of ``topic`` (a ROS 2 type 'pkg/msg/Name') and its forwarder;
        :class:`hawt_bag.BagError` for a type without a known definition."""
        import foxglove

        from hawt_bag import message_definition
        from hawt_bringup.recorder_node import is_stamped

        definition, _ = message_definition(msgtype)
        schema = foxglove.Schema(name=msgtype, encoding="ros2msg", data=definition.encode())
        channel = foxglove.Channel(
            topic, schema=schema, message_encoding="cdr", context=self.context
        )
        if topic == T.CLOCK.name and msgtype == T.CLOCK.type:
            fwd: Forwarder = ClockForwarder(topic, channel, self.timeline, self.new_session)
        else:
            fwd = Forwarder(topic, channel, is_stamped(msgtype), self.timeline, latched)
        self.forwarders[topic] = fwd
        self._by_channel[channel.id()] = fwd
        return fwd

    def new_session(self) -> None:
        """Tell the clients to clear their state (the graph's time went back: a new run); the
        latched messages of the previous run are forgotten."""
        for fwd in self.forwarders.values():
            fwd.last = None
        if not self._closed:
            self.server.clear_session()

    def tick(self) -> None:
        """Send the graph's time to the clients (``time`` capability), and the last message of
        each latched topic a client subscribed to since (the standing alarm, the diagnosis)."""
        if self._closed:
            return
        self.server.broadcast_time(self.timeline.now())
        new = self._listener.new
        while new:
            fwd = self._by_channel.get(new.popleft())
            if fwd is not None and fwd.last is not None:
                fwd.channel.log(fwd.last[0], log_time=fwd.last[1])

    @property
    def forwarded(self) -> int:
        """Messages forwarded so far, over every topic."""
        return sum(f.count for f in self.forwarders.values())

    def close(self) -> None:
        """Stop the server (clients are disconnected) and close the channels (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.server.stop()
        for fwd in self.forwarders.values():
            fwd.channel.close()


# -- the ROS shell ------------------------------------------------------------------------------


def view_qos(qos_class: str) -> QoSProfile:
    """The view's profile of a contract QoS class: the class's, its KEEP_ALL bounded to
    KEEP_LAST(:data:`VIEW_DEPTH`) (a slow view drops, it never slows the graph down)."""
    from hawt_common.qos import profile

    p = profile(qos_class)
    if p.history != HistoryPolicy.KEEP_ALL:
        return p
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=VIEW_DEPTH,
        reliability=p.reliability,
        durability=p.durability,
    )


def offered_qos(profiles: Sequence[QoSProfile]) -> QoSProfile:
    """A profile compatible with every offered one: reliable (transient local) only if every
    publisher is, KEEP_LAST(:data:`VIEW_DEPTH`)."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=VIEW_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class FoxgloveViewNode(Node):
    """Node ``foxglove_view``: discovers the graph's topics and forwards them to a
    :class:`ViewServer` (parameters ``host``, ``port``, ``namespaces``, ``discovery_period``;
    the arguments, when given, take precedence)."""

    def __init__(
        self,
        cfg: dict[str, Any] | None = None,  # (the launcher's in-process factory passes one)
        namespaces: Sequence[str] | None = None,
        host: str | None = None,
        port: int | None = None,
        discovery_period: float | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__("foxglove_view", **kwargs)
        host = host if host is not None else self.declare_parameter("host", DEFAULT_HOST).value
        port = port if port is not None else self.declare_parameter("port", DEFAULT_PORT).value
        period = self.declare_parameter("discovery_period", 1.0).value
        period = discovery_period if discovery_period is not None else period
        if namespaces is None:
            namespaces = [n for n in self.declare_parameter("namespaces", [""]).value if n]
            own = self.get_namespace()
            namespaces = namespaces or ([own] if own != "/" else [])
        self.namespaces = normalize_namespaces(namespaces)  # empty: every namespace
        self.view = ViewServer(str(host), int(port))
        self.get_logger().debug(f"serving the Foxglove WebSocket on {self.view.url}")
        self._served: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._destroyed = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discover()
        self.create_timer(float(period), self._discover, clock=steady)
        self.create_timer(TIME_PERIOD_S, self.view.tick, clock=steady)

    def _discover(self) -> None:
        """Subscribe to every accepted topic that has a publisher and is not served yet."""
        from hawt_common.qos import no_event_handlers

        from hawt_bringup.recorder_node import import_message

        found = sorted(self.get_topic_names_and_types(), key=lambda nt: nt[0] != T.CLOCK.name)
        for name, types in found:  # /clock first: its callback runs first in a wake-up
            if name in self._served or name in self._skipped or not accepted(name, self.namespaces):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # subscribers only, so far: looked at again next time
            if len(types) != 1:
                self._skip(name, f"expected one type, found {types}")
                continue
            qos_class = qos_class_of(name)
            qos = view_qos(qos_class) if qos_class else offered_qos([i.qos_profile for i in infos])
            try:
                cls = import_message(types[0])
                latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                forwarder = self.view.add(name, types[0], latched)
            except (HawtError, ImportError) as exc:
                self._skip(name, str(exc))
                continue
            self._served[name] = self.create_subscription(
                cls, name, forwarder, qos, raw=True, **no_event_handlers("subscription")
            )
            self.get_logger().debug(f"serving {name} ({types[0]})")

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self.get_logger().warning(f"not serving {name}: {why}")

    def destroy_node(self) -> None:
        """Stop the WebSocket server (clients are disconnected), then the node (once)."""
        if self._destroyed:
            return
        self._destroyed = True
        self.view.close()
        super().destroy_node()


# -- command line -------------------------------------------------------------------------------
def run(args: argparse.Namespace, ros_args: list[str] | None = None) -> int:
    """Serve until Ctrl-C or SIGTERM (``hawt view``)."""
    from hawt_common.runtime import run_nodes

    if not 0 <= args.port <= 65535:
        raise ViewError(f"--port: expected a port in [0, 65535], found {args.port}")
    if args.discovery_period <= 0:
        raise ViewError(
            f"--discovery-period: expected a positive period, found {args.discovery_period}"
        )
    holder: list[FoxgloveViewNode] = []

    def make(ctx: Any) -> list[Node]:
        node = FoxgloveViewNode(
            None, args.namespaces or [], args.host, args.port, args.discovery_period, context=ctx
        )
        holder.append(node)
        which = " ".join(node.namespaces) or "every namespace"
        print(
            f"hawt view: serving {which} on {node.view.url} (Foxglove: Open connection -> "
            f"Foxglove WebSocket -> {node.view.url}); Ctrl-C to stop",
            file=sys.stderr,
            flush=True,
        )
        return [node]

    def on_stop() -> None:
        view = holder[0].view
        n = len(view.forwarders)
        print(f"hawt view: forwarded {view.forwarded} messages on {n} topics", file=sys.stderr)

    return run_nodes(make, args=ros_args, on_stop=on_stop, allow_events=False)  # raw subs


def main(argv: list[str] | None = None) -> int:
    """``python -m hawt_bringup.foxglove_view``: the flags of ``hawt view``, or ROS arguments
    from the launcher (``hawt launch --foxglove``: ``-p port:=N``); one line and exit 2 (78
    when started by the launcher, which then ends the run) if it cannot serve."""
    from hawt_common.node_base import REFUSED_EXIT
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    if "--ros-args" in argv:  # started by hawt launch: the settings come as parameters
        from hawt_common.runtime import run_nodes

        try:
            return run_nodes(
                lambda ctx: [FoxgloveViewNode(context=ctx)], args=argv, allow_events=False
            )
        except ViewError as exc:
            print(f"foxglove_view: refused to start: {exc}", file=sys.stderr, flush=True)
            return REFUSED_EXIT
    parser = argparse.ArgumentParser(prog="foxglove_view", description=__doc__.splitlines()[0])
    add_view_arguments(parser)
    args = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        return run(args)
    except ViewError as exc:
        print(f"foxglove_view: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
