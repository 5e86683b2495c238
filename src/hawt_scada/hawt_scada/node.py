"""The ROS shell of the SCADA bridge: node ``scada_bridge`` (subscriptions, discovery, acks).

It translates topics into :class:`~hawt_scada.server.ScadaServer` inputs and the operators'
acknowledgements into ``fdi/<path>/acknowledge`` messages; the OPC UA server runs on its own
asyncio thread, owned by the node (created with it, stopped by :meth:`destroy_node`).

* Namespaces: the ``namespaces`` given, else the node's own namespace when it is not ``/``
  (``hawt launch --scada``), else every namespace that has an ``*/fdi/*/alarm`` topic, checked
  every ``scada.discovery_period`` s, so turbines that appear later are bridged too.
* QoS: the alarms and the acknowledgements with the latched ``state`` profile (a late bridge gets
  the standing alarm at once; a restarted one reads its acknowledgements back); the estimates,
  mode probabilities and rotor speed (``stream`` topics, VOLATILE) reliably with KEEP_LAST(10),
  so that a slow bridge never applies back-pressure to the graph.
* Stamps: alarms and the rotor speed carry theirs; the headerless estimates take the stamp of
  the turbine's latest rotor speed (the estimators publish sample k's outputs after it).
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
import threading
from datetime import UTC, datetime
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hawt_common.config import ConfigError, defaults, validate
from hawt_common.messages import joint_value, stamp_ns
from hawt_common.node_base import ScenarioNode
from hawt_common.qos import profile
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from hawt_common import topics as T
from hawt_scada import model
from hawt_scada.access import Settings
from hawt_scada.alarms import Acknowledgement, parse_alarm
from hawt_scada.server import ScadaServer
from hawt_scada.trust import check_trusted_dir
from hawt_scada.users import UserEntry, check_users

STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# No QoS event handlers on the bridge's per-turbine subscriptions and publishers: rclpy 7.1's
# executor rebuilds its wait set on every wait and checks each event handler with a list
# membership test (`wt in waitables`), O(handlers^2) per wait; rclpy's default handlers (which
# log an incompatible QoS or type) on the 600 subscriptions and 100 publishers of 100 turbines
# made each wait take ~0.3 s (the bridge fell behind at 5000 messages/s). The topics' QoS is the
# project's own profiles on both sides (hawt_common.qos), so there is no mismatch to report.
NO_SUB_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)
NO_PUB_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
# The alarm reader: the latched ``state`` class itself (TRANSIENT_LOCAL, RELIABLE, depth 1), so a
# late bridge gets the standing alarm and a bridge that falls behind applies each alarm topic's
# newest message (the level change shows, stamped by its repeat). A reader depth of 10 (every
# message applied in order) was measured: 100 turbines p50 125 ms, p99 1.3 s, the bridge a whole
# sample behind, against p50 41 ms, p99 105 ms with depth 1 (docs/benchmarks.md).
ALARM_QOS = profile("state")
_VALUE_TOPICS = (*model.VALUE_BY_TOPIC, *model.MODE_TOPICS)


class ScadaError(ConfigError):
    """The bridge cannot start (endpoint in use, unreadable certificate directory, ...)."""


def _level(raw: Any) -> int:
    if isinstance(raw, bytes | bytearray):
        return raw[0] if raw else 0
    return int(raw)


def ack_message(turbine: str, ack: Acknowledgement) -> DiagnosticStatus:
    """The acknowledgement as a DiagnosticStatus: who, when, comment, which alarm."""
    when = datetime.fromtimestamp(ack.time, UTC).isoformat()
    st = DiagnosticStatus()
    st.level = bytes([ack.level])
    st.name = f"{turbine}/scada_bridge"
    st.hardware_id = turbine
    st.message = f"acknowledged by {ack.user}: {ack.comment}"
    onset = "" if math.isnan(ack.onset_time) else f"{ack.onset_time:.3f}"
    values = {
        "user": ack.user,
        "time": f"{ack.time:.6f}",
        "time_iso": when,
        "comment": ack.comment,
        "onset_time": onset,
        "level": str(ack.level),
    }
    st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    return st


def parse_ack(st: DiagnosticStatus) -> Acknowledgement | None:
    """An :class:`Acknowledgement` from an acknowledge message; None if malformed."""
    v = {kv.key: kv.value for kv in st.values}
    try:
        onset = float(v["onset_time"]) if v.get("onset_time") else math.nan
        return Acknowledgement(
            v["user"], float(v["time"]), v.get("comment", ""), onset, int(v["level"])
        )
    except (KeyError, ValueError):
        return None


class ScadaBridgeNode(ScenarioNode):
    """Subscribes to the FDI topics of the turbines and serves them over OPC UA."""

    def __init__(
        self,
        cfg: dict[str, Any] | None = None,
        namespaces: list[str] | None = None,
        users: dict[str, UserEntry] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__("scada_bridge", cfg, **kwargs)
        sc = self.cfg["scada"]
        if users is None:
            users = check_users(sc)
        if not users and not sc["allow_anonymous"]:
            self.get_logger().warning("no users and anonymous access off: no client can connect")
        if namespaces is None:
            own = self.get_namespace()
            namespaces = [own] if own != "/" else []
        self.namespaces = {"/" + ns.strip("/") for ns in namespaces}  # empty: discover all
        self.server = ScadaServer(Settings.from_config(sc), users, self._on_acknowledge)
        self._subs: dict[str, Any] = {}
        self._ack_pubs: dict[tuple[str, str], Any] = {}
        self._stamp: dict[str, float] = {}  # namespace -> latest rotor-speed stamp [s]
        self._bridged: set[str] = set()  # namespaces whose value topics are bridged
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._serve, name="opcua", daemon=True)
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._destroyed = False
        self._thread.start()
        self._started.wait(60.0)
        if self._error is not None or not self._started.is_set():
            self._stop_loop()
            raise ScadaError(f"scada.endpoint {sc['endpoint']}: cannot serve ({self._error})")
        for ns in sorted(self.namespaces):
            self._bridged.add(ns)
            for path in model.ALARM_PATHS:
                self._watch_alarm(ns, path)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discover()
        self.create_timer(sc["discovery_period"], self._discover, clock=steady)
        self.create_timer(1.0, self._report, clock=steady)

    # -- the asyncio thread ----------------------------------------------------------------
    def _serve(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self.server.start())
        except BaseException as exc:  # noqa: BLE001 - reported by the constructor
            self._error = exc
            self._started.set()
            return
        self._started.set()
        self._loop.run_forever()

    def _stop_loop(self) -> None:
        if self._loop.is_running():
            fut = asyncio.run_coroutine_threadsafe(self.server.stop(), self._loop)
            try:
                fut.result(10.0)
            except Exception as exc:  # noqa: BLE001 - best effort at shutdown
                self.get_logger().warning(f"OPC UA server stop: {exc}")
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10.0)
        if not self._loop.is_running() and not self._loop.is_closed():
            self._loop.close()

    def destroy_node(self) -> None:
        """Stop the OPC UA server (clients are disconnected), then the node (once)."""
        if self._destroyed:
            return
        self._destroyed = True
        self._stop_loop()
        super().destroy_node()

    # -- subscriptions -----------------------------------------------------------------------
    def _accept(self, namespace: str) -> bool:
        return not self.namespaces or namespace in self.namespaces

    def _discover(self) -> None:
        """Bridge every alarm topic ``*/fdi/*/alarm`` of an accepted namespace, and the value
        topics of the bridged namespaces that exist (no subscription to absent estimators)."""
        names = self.get_topic_names_and_types()
        for name, types in names:
            parsed = model.parse_alarm_topic(name)
            if parsed is None or "diagnostic_msgs/msg/DiagnosticArray" not in types:
                continue
            ns, _source, path = parsed
            if self._accept(ns):
                self._bridged.add(ns)
                self._watch_alarm(ns, path)
        for name, _types in names:
            if name in self._subs:
                continue
            for rel in _VALUE_TOPICS:
                if name.endswith("/" + rel):
                    ns = name[: -len(rel) - 1] or "/"
                    if ns in self._bridged:
                        self._watch_value(ns, rel)

    def _sub(self, topic: str, msg_type: type, callback: Any, qos: QoSProfile) -> None:
        if topic not in self._subs:
            self._subs[topic] = self.create_subscription(
                msg_type, topic, callback, qos, event_callbacks=NO_SUB_EVENTS
            )

    def _watch_value(self, ns: str, rel: str) -> None:
        """Subscribe to one value topic of :data:`model.VALUES` or :data:`model.MODE_TOPICS`."""
        topic = T.resolve(ns, rel)
        if topic in self._subs:
            return
        submit = self.server.submit
        if rel == T.ROTOR_SPEED.name:

            def on_rotor(msg: JointState) -> None:
                stamp = stamp_ns(msg.header.stamp) / 1e9
                self._stamp[ns] = stamp
                submit("value", ns, rel, joint_value(msg, T.ROTOR_JOINT, "velocity"), stamp)

            self._sub(topic, JointState, on_rotor, STREAM)
        elif rel in model.MODE_TOPICS:
            bank = model.MODE_TOPICS[rel]

            def on_modes(msg: Float64MultiArray) -> None:
                data = [float(v) for v in msg.data]
                dims = msg.layout.dim
                labels = dims[0].label.split(",") if dims and dims[0].label else []
                if len(labels) != len(data):
                    labels = [f"mode{j}" for j in range(len(data))]
                submit("modes", ns, bank, labels, data, self._stamp.get(ns, math.nan))

            self._sub(topic, Float64MultiArray, on_modes, STREAM)
        else:

            def on_value(msg: Float64) -> None:
                submit("value", ns, rel, float(msg.data), self._stamp.get(ns, math.nan))

            self._sub(topic, Float64, on_value, STREAM)

    def _watch_alarm(self, ns: str, path: str) -> None:
        topic = T.resolve(ns, model.alarm_topic(path))
        if topic in self._subs:
            return
        submit = self.server.submit

        def on_alarm(msg: DiagnosticArray) -> None:
            if not msg.status:
                return
            st = msg.status[0]
            values = {kv.key: kv.value for kv in st.values}
            alarm = parse_alarm(
                stamp_ns(msg.header.stamp) / 1e9, _level(st.level), values, st.message
            )
            submit("alarm", ns, path, alarm)

        def on_ack(st: DiagnosticStatus) -> None:
            ack = parse_ack(st)
            if ack is not None:
                submit("ack", ns, path, ack)

        ack_topic = T.resolve(ns, model.acknowledge_topic(path))
        self._ack_pubs[(ns, path)] = self.create_publisher(
            DiagnosticStatus, ack_topic, profile("state"), event_callbacks=NO_PUB_EVENTS
        )
        self._sub(ack_topic, DiagnosticStatus, on_ack, profile("state"))
        self._sub(topic, DiagnosticArray, on_alarm, ALARM_QOS)
        self.get_logger().info(f"bridging {topic}")

    def _on_acknowledge(self, namespace: str, path: str, ack: Acknowledgement) -> None:
        """Called on the asyncio thread: publish the acknowledgement on ROS (latched)."""
        pub = self._ack_pubs.get((namespace, path))
        if pub is not None:
            pub.publish(ack_message(model.turbine_name(namespace), ack))

    def _report(self) -> None:
        """The bridge's counters on /diagnostics (1 Hz)."""
        from hawt_common.messages import diagnostic_array

        c = dict(self.server.counters)
        c["turbines"] = len(self.server.turbines)
        stamp = int(max(self._stamp.values(), default=0.0) * 1e9)
        self._diag.publish(
            diagnostic_array(
                stamp, self.status_name, 0, "bridging", {k: str(v) for k, v in c.items()}
            )
        )


# -- command line ----------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``hawt scada`` and of the ``scada_bridge`` console script."""
    p.add_argument("--scenario", default=None, help="scenario YAML whose 'scada' block to use")
    p.add_argument("--endpoint", default=None, help="opc.tcp://HOST:PORT/PATH (default loopback)")
    p.add_argument(
        "--namespaces",
        nargs="+",
        default=None,
        metavar="NS",
        help="turbine namespaces (default: discover */fdi/*/alarm)",
    )
    p.add_argument("--users", default=None, metavar="FILE", help="users YAML (name, hash, role)")
    p.add_argument("--allow-anonymous", action="store_true", help="admit anonymous viewers")
    p.add_argument(
        "--security",
        nargs="+",
        default=None,
        metavar="POLICY",
        choices=["Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt", "none"],
        help="security policies (default: Basic256Sha256 Sign and SignAndEncrypt)",
    )
    p.add_argument(
        "--certificate-dir",
        default=None,
        metavar="DIR",
        help="where the server's key and certificate are (generated on first start)",
    )
    p.add_argument(
        "--trusted-certificates",
        default=None,
        metavar="DIR",
        help="only clients whose certificate is in DIR may open a secured session",
    )
    p.add_argument(
        "--hash-password",
        action="store_true",
        help="read a password on stdin and print its salted hash for the users file",
    )


def config_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The validated scenario of the command line (its ``scada`` block overridden by flags)."""
    from hawt_common.config import load_scenario

    data = load_scenario(args.scenario) if args.scenario else defaults()
    sc = data["scada"]
    for key in ("endpoint", "users", "security", "certificate_dir", "trusted_certificates"):
        value = getattr(args, key)
        if value is not None:
            sc[key] = value
    if args.allow_anonymous:
        sc["allow_anonymous"] = True
    return validate(data)


def hash_from_stdin() -> int:
    """``--hash-password``: one password from stdin (or the terminal) to its hash on stdout."""
    import getpass

    from hawt_scada.users import hash_password

    password = getpass.getpass("password: ") if sys.stdin.isatty() else sys.stdin.readline()
    password = password.rstrip("\n")
    if not password:
        raise ConfigError("--hash-password: expected a non-empty password")
    print(hash_password(password))
    return 0


def run(args: argparse.Namespace, ros_args: list[str] | None = None) -> int:
    """Run the bridge until Ctrl-C or SIGTERM."""
    from hawt_common.runtime import run_nodes

    if args.hash_password:
        return hash_from_stdin()
    cfg = config_from_args(args)
    users = check_users(cfg["scada"])  # before ROS: a bad file starts nothing
    check_trusted_dir(cfg["scada"])
    return run_nodes(
        lambda ctx: [ScadaBridgeNode(cfg, args.namespaces, users, context=ctx)],
        args=ros_args,
        allow_events=True,
    )


def main(argv: list[str] | None = None) -> int:
    """Console script ``scada_bridge``: the flags above, or ROS arguments from the launcher."""
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    if "--ros-args" in argv:  # started by hawt launch: the scenario comes as a parameter
        from hawt_common.runtime import run_nodes

        return run_nodes(
            lambda ctx: [ScadaBridgeNode(None, context=ctx)], args=argv, allow_events=False
        )
    parser = argparse.ArgumentParser(prog="scada_bridge", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        return run(args)
    except ConfigError as exc:
        print(f"scada_bridge: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
