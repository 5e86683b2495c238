"""rclpy QoS profiles of the QoS classes of :mod:`hawt_common.topics`.

The classes are the plain-data table :data:`hawt_common.topics.QOS_CLASSES`; this module turns a
class, or the ``offered_qos_profiles`` recorded in a bag, into an rclpy ``QoSProfile``.
"""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hawt_common.topics import QOS_CLASSES

__all__ = ["PROFILES", "no_event_handlers", "profile", "qos_profile_from_offered"]

# rosbag2 writes the policies by name; older bags (and rmw) by their enum value
_HISTORY_INT = {1: "keep_last", 2: "keep_all"}
_RELIABILITY_INT = {1: "reliable", 2: "best_effort"}
_DURABILITY_INT = {1: "transient_local", 2: "volatile"}


def _name(value: Any, table: dict[int, str]) -> str:
    return table.get(value, "") if isinstance(value, int) else str(value).lower()


def qos_profile_from_offered(profiles: list[dict[str, Any]]) -> QoSProfile:
    """The ``QoSProfile`` of the first of ``offered_qos_profiles`` (a bag's or a QoS class's
    entry of :data:`QOS_CLASSES`); keep-all, reliable, volatile if there is none."""
    p = profiles[0] if profiles else {}
    reliability = _name(p.get("reliability"), _RELIABILITY_INT)
    durability = _name(p.get("durability"), _DURABILITY_INT)
    kwargs = {
        "reliability": ReliabilityPolicy.BEST_EFFORT
        if reliability == "best_effort"
        else ReliabilityPolicy.RELIABLE,
        "durability": DurabilityPolicy.TRANSIENT_LOCAL
        if durability == "transient_local"
        else DurabilityPolicy.VOLATILE,
    }
    if _name(p.get("history"), _HISTORY_INT) == "keep_last":
        depth = int(p.get("depth") or 0)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(depth, 1), **kwargs)
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, **kwargs)


PROFILES: dict[str, QoSProfile] = {
    name: qos_profile_from_offered([policies]) for name, policies in QOS_CLASSES.items()
}


def profile(qos_class: str) -> QoSProfile:
    """The rclpy profile of a QoS class of the topic contract."""
    return PROFILES[qos_class]


def no_event_handlers(kind: str) -> dict[str, Any]:
    """``create_publisher`` (``kind`` 'publisher') or ``create_subscription`` ('subscription')
    keyword arguments without rclpy's default QoS event handlers.

    Those handlers only log an incompatible QoS, but rclpy adds each one to the executor's wait
    set in Python on every wait: in a node with hundreds of entities (a farm's shared node, its
    clock master and recorder) they dominate the wait (78 ms per wait at 100 turbines instead
    of about 1 ms; docs/farm.md). An incompatible QoS still shows as a subscriber that never
    matches, which the graph's start-up check waits for."""
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks

    if kind == "publisher":
        return {"event_callbacks": PublisherEventCallbacks(use_default_callbacks=False)}
    return {"event_callbacks": SubscriptionEventCallbacks(use_default_callbacks=False)}
