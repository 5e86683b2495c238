"""Base class of the project's nodes: scenario parameters, topic helpers, bad-input reports.

Duplicate protection: a node becomes ready (and subscribes to its inputs) only after
``farm.discovery_wait`` seconds, and then refuses to start (:class:`DuplicateNamespaceError`)
if another node publishes on one of its topics: a second graph with the same namespace, or a
second graph on the domain that would share a global topic such as /clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

from hawt_common import topics as T
from hawt_common.config import load_scenario
from hawt_common.errors import HawtError
from hawt_common.messages import diagnostic_array
from hawt_common.qos import no_event_handlers, profile
from hawt_common.runtime import PublishStats, RetryingPublisher
from hawt_common.scenario_node import declare_scenario

REFUSED_EXIT = 78  # exit of a node process that refused to start (sysexits EX_CONFIG)
# topics that every node publishes by design (several publishers are expected)
SHARED_TOPICS = ("/diagnostics", "/rosout", "/parameter_events")


class DuplicateNamespaceError(HawtError, RuntimeError):
    """Another node publishes on this node's topics: the node refuses to start."""


class NamespacesError(HawtError, ValueError):
    """The ``namespaces`` and ``scenarios`` parameters of a shared node disagree."""


@dataclass
class Turbine:
    """One turbine a node serves: its namespace ('/wt01') and validated scenario."""

    namespace: str
    cfg: dict[str, Any]

    @property
    def name(self) -> str:
        """The namespace without its slashes ('wt01'): the diagnostics' hardware_id."""
        return self.namespace.strip("/")


class ScenarioNode(Node):
    """A node configured by a scenario (given in-process, or via the declared parameters).

    It serves one turbine, its own namespace, or, in a farm's shared process, every turbine of
    the parameter ``namespaces`` (``-p namespaces:=[/wt01,/wt02]``, each with its scenario from
    the list ``scenarios``, else the node's): :attr:`turbines`. Subclasses create a turbine's
    publishers and subscriptions with ``turbine=``, which resolves the topic in its namespace.
    """

    def __init__(self, name: str, cfg: dict[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.cfg = cfg if cfg is not None else declare_scenario(self)
        self.turbines = self._declare_turbines()
        self.shared = len(self.turbines) > 1 or self.turbines[0].namespace != self.get_namespace()
        if not self.has_parameter("expected_subscribers"):
            self.declare_parameter("expected_subscribers", [""])
        self.expected = {}
        for item in self.get_parameter("expected_subscribers").value:
            if item:
                name, _, count = item.rpartition("=")
                for turbine in self.turbines:
                    self.expected[self.topic_name(name, turbine)] = int(count)
        self.publish_stats = PublishStats()
        # stamp [ns] of the latest input sample (nodes set it): the stamp of publish-failure
        # diagnostics, so that they stay on the simulation's time line
        self.sample_stamp_ns = 0
        self._reporting = False
        self._diag = RetryingPublisher(
            self.create_publisher(DiagnosticArray, T.DIAGNOSTICS.name, profile(T.DIAGNOSTICS.qos)),
            self.publish_stats,
        )
        self.ready = False
        self._on_ready: list = []
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._created_ns = self._steady.now().nanoseconds
        farm = self.cfg.get("farm") or {}
        self.discovery_wait_ns = int(float(farm.get("discovery_wait", 0.0)) * 1e9)
        self._ready_timer = self.create_timer(
            0.02, self._check_ready, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def _declare_turbines(self) -> list[Turbine]:
        """The turbines of the ``namespaces`` parameter (default: this node's namespace)."""
        spaces = [n for n in self.declare_parameter("namespaces", [""]).value or [] if n]
        files = [f for f in self.declare_parameter("scenarios", [""]).value or [] if f]
        if not spaces:
            return [Turbine(self.get_namespace(), self.cfg)]
        if files and len(files) != len(spaces):
            raise NamespacesError(
                f"parameter scenarios: expected one entry per namespace ({len(spaces)}), "
                f"found {len(files)}"
            )
        cfgs = [load_scenario(f) for f in files] if files else [self.cfg] * len(spaces)
        return [Turbine("/" + ns.strip("/"), c) for ns, c in zip(spaces, cfgs)]

    def topic_name(self, topic: T.Topic | str, turbine: Turbine | None = None) -> str:
        """The absolute name of ``topic`` in ``turbine``'s namespace (default: the node's)."""
        if turbine is None:
            return self.resolve_topic_name(topic.name if isinstance(topic, T.Topic) else topic)
        return T.resolve(turbine.namespace, topic)

    def when_ready(self, callback: Callable[[], None]) -> None:
        """Call ``callback`` once every publisher of this node has matched its expected subscribers.

        Nodes create their input subscriptions only then, so that upstream nodes (and at the
        head of the chain the plant) cannot start before every sample has somewhere to go.
        """
        if self.ready:
            callback()
        else:
            self._on_ready.append(callback)

    def publishers_matched(self) -> bool:
        """Whether every publisher has at least its expected number of matched subscribers."""
        for pub in self.publishers:
            if pub.get_subscription_count() < self.expected.get(pub.topic_name, 0):
                return False
        return True

    def foreign_publishers(self) -> list[tuple[str, str]]:
        """(topic, node) of every other node that publishes on one of this node's topics
        (a node of the same name in the same namespace counts: a second process)."""
        me = self.get_fully_qualified_name()
        own: dict[str, int] = {}
        for pub in self.publishers:
            own[pub.topic_name] = own.get(pub.topic_name, 0) + 1
        out = []
        for topic, count in own.items():
            if topic in SHARED_TOPICS:
                continue
            mine = 0
            for info in self.get_publishers_info_by_topic(topic):
                ns = info.node_namespace.rstrip("/")
                fqn = f"{ns}/{info.node_name}"
                if fqn == me and mine < count:
                    mine += 1
                    continue
                out.append((topic, fqn))
        return out

    def check_unique(self) -> None:
        """DuplicateNamespaceError naming the namespace and the other node if another node
        publishes on one of this node's topics."""
        found = self.foreign_publishers()
        if not found:
            return
        topic, other = found[0]
        domain = self.context.get_domain_id()
        ns = next((t.namespace for t in self.turbines if topic.startswith(t.namespace + "/")),
                  self.get_namespace())  # fmt: skip
        raise DuplicateNamespaceError(
            f"namespace {ns}: node {other} already publishes {topic} "
            f"({len(found)} topic(s) shared) on ROS_DOMAIN_ID {domain}; {self.get_name()} "
            "refuses to start (a second graph with this namespace, or on this domain: use "
            "another namespace, hawt launch --turbines N for a farm, or another --domain)"
        )

    def _check_ready(self) -> None:
        if self.ready or not self.publishers_matched():
            return
        if self._steady.now().nanoseconds - self._created_ns < self.discovery_wait_ns:
            return  # let discovery of other graphs' publishers settle first
        self.check_unique()
        self.ready = True
        self._ready_timer.cancel()
        for cb in self._on_ready:
            cb()
        self._on_ready.clear()

    def publisher(
        self, topic: T.Topic, msg_type: type, turbine: Turbine | None = None
    ) -> Publisher:
        """A publisher of ``topic`` (in ``turbine``'s namespace) with the QoS profile of its class
        that survives transient RMW errors (:class:`~hawt_common.runtime.RetryingPublisher`;
        failures are counted in :attr:`publish_stats` and reported on /diagnostics)."""
        pub = self.create_publisher(
            msg_type, self.topic_name(topic, turbine), profile(topic.qos), **self._events()
        )
        return RetryingPublisher(pub, self.publish_stats, on_failure=self._publish_failed)  # type: ignore[return-value]

    def _events(self, kind: str = "publisher") -> dict[str, Any]:
        """No QoS event handlers in a shared node (:func:`hawt_common.qos.no_event_handlers`)."""
        return no_event_handlers(kind) if self.shared else {}

    def _publish_failed(self, text: str) -> None:
        """Log (throttled) and publish a WARN diagnostic with the publish failure counters."""
        self.get_logger().warning(text, throttle_duration_sec=5.0)
        if self._reporting:
            return
        self._reporting = True  # a failing /diagnostics must not recurse
        try:
            st = self.publish_stats
            now = self.sample_stamp_ns
            values = {"publish_retried": str(st.retried), "publish_dropped": str(st.dropped)}
            self._diag.publish(
                diagnostic_array(now, self.status_name, 1, text, values, self.hardware_id)
            )
        finally:
            self._reporting = False

    def subscribe(
        self,
        topic: T.Topic,
        msg_type: type,
        callback: Callable[[Any], None],
        turbine: Turbine | None = None,
    ) -> Subscription:
        """A subscription to ``topic`` (in ``turbine``'s namespace) with its class's QoS."""
        name = self.topic_name(topic, turbine)
        return self.create_subscription(
            msg_type, name, callback, profile(topic.qos), **self._events("subscription")
        )

    @property
    def hardware_id(self) -> str:
        """The turbine of this node's diagnostics: its namespace without the leading '/'."""
        return self.get_namespace().strip("/")

    @property
    def status_name(self) -> str:
        """The name of this node's diagnostic status: 'namespace/node'."""
        return f"{self.get_namespace().strip('/')}/{self.get_name()}"

    def status_name_of(self, turbine: Turbine | None) -> str:
        """The diagnostic status name of this node for ``turbine``: 'wt01/node'."""
        return self.status_name if turbine is None else f"{turbine.name}/{self.get_name()}"

    def report_bad_input(
        self, stamp: int, message: str, count: int, turbine: Turbine | None = None
    ) -> None:
        """Log (throttled) and publish a WARN diagnostic for a rejected input of ``turbine``;
        ``count`` so far."""
        name = self.status_name_of(turbine)
        self.get_logger().warning(f"{name}: {message} (count {count})", throttle_duration_sec=5.0)
        hardware = self.hardware_id if turbine is None else turbine.name
        values = {"rejected_inputs": str(count)}
        self._diag.publish(diagnostic_array(stamp, name, 1, message, values, hardware))
