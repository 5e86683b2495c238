"""The recorder: every topic of the graph into a rosbag2 (Jazzy) MCAP bag, log time = sim time.

Subscriptions are raw (serialized CDR, no deserialization) with each topic's contract QoS.
Log time of a message:

* a message that starts with a ``std_msgs/Header`` or a ``builtin_interfaces/Time``
  (JointState, Imu, DiagnosticArray, Clock): its stamp, parsed from the CDR bytes;
* a headerless message (Float64, Float64MultiArray): the simulation time of the latest
  ``/clock`` message *published* before it, by comparing the DDS source timestamps of the
  message and of the ``/clock`` messages. A headerless message waits in a small buffer until a
  ``/clock`` published after it arrived (so the answer is final), or until the bag is closed.
  Without any ``/clock`` the source timestamp (wall clock) is used.

``python -m hawt_bringup.recorder_node --bag DIR [--namespace /wt01] [--topic name:type:qos ...]``;
without ``--topic`` the topics of the contract (``SIM_TOPICS``) in the namespace are recorded.
SIGINT/SIGTERM drain what was received and close the bag (summary, index, metadata.yaml).
metadata.yaml is rewritten on every periodic flush (1 s). With ``--resume`` (how ``hawt launch``
restarts a killed recorder) the files left open in the bag are closed and recording continues
into the next file ``<bag>_<k>.mcap`` (a split bag); lost are only the messages in flight: those
of the chunk not yet flushed when the recorder was killed, and those published while it was
down.
"""

from __future__ import annotations

import argparse
import bisect
import sys
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

from hawt_bag.cdr import CdrError, decode_clock, stamp_ns_of
from rclpy.node import Node

from hawt_bag import BagError, BagWriter, message_definition

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTICS_TOPIC = "/diagnostics"
MAX_PENDING = (
    20000  # headerless messages waiting for a later /clock (bounds memory if /clock stops)
)
MAX_CLOCKS = 20000
READY_LIMIT_S = 5.0  # ... or after this long (a publisher may be down itself)


def is_stamped(msgtype: str) -> bool:
    """True if the message starts with a Header or a builtin Time (its stamp is at offset 4)."""
    text = message_definition(msgtype)[0]
    first = text.split("\n", 1)[0].split()
    return bool(first) and first[0] in ("std_msgs/Header", "builtin_interfaces/Time", "Header")


def import_message(msgtype: str) -> Any:
    """The rclpy message class of ``msgtype`` ('pkg/msg/Name')."""
    import importlib

    try:
        pkg, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise BagError(
            f"message type {msgtype!r}: expected an installed ROS 2 type 'pkg/msg/Name', found none"
        ) from None


class Recorder(Node):
    """Records ``topics`` [(absolute name, msgtype, qos class)] into the bag ``bag_dir``."""

    def __init__(
        self,
        topics: Sequence[tuple[str, str, str]],
        bag_dir: str,
        *,
        compression: str | None = "zstd",
        flush_period_s: float = 1.0,
        node_name: str = "recorder",
        resume: bool = False,
        diagnostics_of: str = "",
        qos_events: bool = True,
        **node_kwargs: Any,
    ) -> None:
        super().__init__(node_name, **node_kwargs)
        self.qos_events = qos_events  # False: no QoS event handlers (a farm's recorder)
        from hawt_common.qos import profile

        self.bag_dir = bag_dir
        self.counts: dict[str, int] = {}
        self.errors: dict[str, str] = {}
        self._clock_src: list[int] = []  # source timestamps of /clock messages (wall ns), ascending
        self._clock_sim: list[int] = []
        self._pending: deque[tuple[int, str, bytes]] = deque()  # (source ts, topic, data)
        self._has_clock = any(name == CLOCK_TOPIC for name, _, _ in topics)
        self._closed = False
        self._stamped: dict[str, bool] = {}
        # a turbine's bag in a farm: only the /diagnostics of that turbine (hardware_id) and the
        # farm clock's
        self.diagnostics_of = {diagnostics_of, "farm"} if diagnostics_of else None
        for name, msgtype, qos in topics:
            self._stamped[name] = is_stamped(msgtype)
            import_message(msgtype)  # fail early on a bad type
            profile(qos)
        # resume: a restarted recorder closes the files left open and writes the next file
        self.writer = BagWriter(bag_dir, compression=compression, resume=resume)
        try:
            for name, msgtype, qos in topics:
                self.writer.add_topic(name, msgtype, qos)
                self.counts[name] = 0
            self._subs = [
                self._subscribe(name, msgtype, profile(qos)) for name, msgtype, qos in topics
            ]
        except Exception:
            self.writer.close()
            raise
        self._timer = (
            self.create_timer(flush_period_s, self._periodic_flush) if flush_period_s > 0 else None
        )
        self._t_created = time.monotonic()
        self._ready_timer = self.create_timer(0.05, self._check_ready)
        self.get_logger().info(f"recording {len(topics)} topics to {bag_dir}")

    def _subscribe(self, name: str, msgtype: str, qos: Any) -> Any:
        cls = import_message(msgtype)
        if name == CLOCK_TOPIC and msgtype == CLOCK_TYPE:

            def cb(data: bytes, info: dict[str, int]) -> None:
                self._on_clock(data, info)
        elif self._stamped[name]:

            def cb(data: bytes, info: dict[str, int]) -> None:
                self._on_stamped(name, data)
        else:

            def cb(data: bytes, info: dict[str, int]) -> None:
                self._on_headerless(name, data, info)

        from hawt_common.qos import no_event_handlers

        events = {} if self.qos_events else no_event_handlers("subscription")
        return self.create_subscription(cls, name, cb, qos, raw=True, **events)

    # callbacks
    def _tick(self) -> None:
        try:
            from hawt_common.runtime import ACTIVITY

            ACTIVITY.tick()
        except ImportError:  # pragma: no cover
            pass

    def _write(self, name: str, t: int, data: bytes) -> None:
        if self._closed:
            return
        self.writer.write(name, t, data)
        self.counts[name] += 1

    def _on_stamped(self, name: str, data: bytes) -> None:
        self._tick()
        if name == DIAGNOSTICS_TOPIC and self.diagnostics_of is not None and not self._ours(data):
            return
        try:
            t = stamp_ns_of(data)
        except CdrError as exc:
            self._error(name, str(exc))
            return
        self._write(name, t, data)

    def _ours(self, data: bytes) -> bool:
        """Whether a /diagnostics message has a status of this bag's turbine."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message

        try:
            msg = deserialize_message(data, DiagnosticArray)
        except Exception:  # noqa: BLE001 - undecodable: keep it (the stamp check reports it)
            return True
        return any(st.hardware_id in self.diagnostics_of for st in msg.status)

    def _on_clock(self, data: bytes, info: dict[str, int]) -> None:
        self._tick()
        try:
            sim = decode_clock(data)
        except CdrError as exc:
            self._error(CLOCK_TOPIC, str(exc))
            return
        src = int(info["source_timestamp"])
        if self._clock_src and src < self._clock_src[-1]:
            src = self._clock_src[-1]  # keep the table sorted even with a jumping wall clock
        self._clock_src.append(src)
        self._clock_sim.append(sim)
        if len(self._clock_src) > MAX_CLOCKS:
            del self._clock_src[: MAX_CLOCKS // 2]
            del self._clock_sim[: MAX_CLOCKS // 2]
        self._write(CLOCK_TOPIC, sim, data)
        # every headerless message published before this /clock is now resolved
        while self._pending and self._pending[0][0] < src:
            s, name, payload = self._pending.popleft()
            self._write(name, self.sim_time_of(s), payload)

    def _on_headerless(self, name: str, data: bytes, info: dict[str, int]) -> None:
        self._tick()
        src = int(info["source_timestamp"])
        if not self._has_clock:
            self._write(name, src, data)
            return
        if self._clock_src and src < self._clock_src[-1]:
            self._write(name, self.sim_time_of(src), data)
            return
        self._pending.append((src, name, data))
        if len(self._pending) > MAX_PENDING:
            s, n, payload = self._pending.popleft()
            self._write(n, self.sim_time_of(s), payload)

    def sim_time_of(self, source_timestamp: int) -> int:
        """Sim time of the latest /clock published at or before ``source_timestamp`` (wall ns)."""
        if not self._clock_src:
            return source_timestamp
        i = bisect.bisect_right(self._clock_src, source_timestamp) - 1
        return self._clock_sim[max(i, 0)]  # before the first /clock: the first sim time

    def _error(self, name: str, text: str) -> None:
        if name not in self.errors:
            self.get_logger().error(f"{name}: dropping undecodable message: {text}")
        self.errors[name] = text

    def _check_ready(self) -> None:
        """Announce readiness (``hawt_common.runtime.READY_LINE``) once every subscription has
        matched a publisher (or after
        READY_LIMIT_S): the launcher resumes a plant it paused while the recorder restarted."""
        matched = all(sub.get_publisher_count() > 0 for sub in self._subs)
        if matched or time.monotonic() - self._t_created > READY_LIMIT_S:
            self._ready_timer.cancel()
            from hawt_common.runtime import announce_ready

            announce_ready()

    def _periodic_flush(self) -> None:
        if not self._closed:
            self.writer.flush()

    # shutdown
    def close(self) -> dict[str, int]:
        """Resolve the buffered messages, close the bag (idempotent); returns the counts."""
        if self._closed:
            return dict(self.counts)
        while self._pending:
            s, name, payload = self._pending.popleft()
            self._write(name, self.sim_time_of(s), payload)
        self._closed = True
        if self._timer is not None:
            self._timer.cancel()
        self._ready_timer.cancel()
        self.writer.close()
        return dict(self.counts)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()


def parse_topic(spec: str) -> tuple[str, str, str]:
    """'name:type:qos' -> (name, type, qos class)."""
    parts = spec.rsplit(":", 2)
    if len(parts) != 3 or not all(parts):
        raise BagError(
            f"--topic {spec!r}: expected name:type:qos, "
            "e.g. /wt01/truth/wind_speed:std_msgs/msg/Float64:stream"
        )
    return parts[0], parts[1], parts[2]


def resolve_topics(namespace: str, specs: Sequence[str] | None) -> list[tuple[str, str, str]]:
    """The topics to record: ``specs`` ('name:type:qos') resolved in ``namespace``, or the
    simulation's topics."""
    from hawt_common import topics as T

    if not specs:
        return [(T.resolve(namespace, t), t.type, t.qos) for t in T.SIM_TOPICS]
    out = []
    for spec in specs:
        name, msgtype, qos = parse_topic(spec)
        out.append((T.resolve(namespace, name), msgtype, qos))
    return out


def _arguments() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="recorder", description="Record the turbine graph into a rosbag2 (Jazzy) MCAP bag."
    )
    parser.add_argument("--bag", required=True, help="bag directory to create")
    parser.add_argument(
        "--namespace", default="/wt01", help="namespace of relative topic names (default /wt01)"
    )
    parser.add_argument(
        "--topic",
        nargs="+",
        action="extend",
        default=[],
        help="name:type:qos (default: the topic contract)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue an existing bag into its next file (a restarted recorder)",
    )
    parser.add_argument(
        "--diagnostics-of",
        default="",
        metavar="TURBINE",
        help="record only the /diagnostics statuses of this hardware_id (and the farm clock's)",
    )
    parser.add_argument(
        "--no-qos-events",
        action="store_true",
        help="subscribe without rclpy's QoS event handlers (a farm's recorder: hundreds of "
        "topics, where they dominate each wait; hawt_common.qos.no_event_handlers)",
    )
    parser.add_argument(
        "--compression",
        default="zstd",
        choices=["zstd", "lz4", "none"],
        help="per-chunk compression",
    )
    return parser


def main(args: list[str] | None = None) -> int:
    """The ``recorder`` entry point."""
    from rclpy.utilities import remove_ros_args

    argv = sys.argv[1:] if args is None else list(args)
    ns = _arguments().parse_args(remove_ros_args(["recorder", *argv])[1:])
    try:
        topics = resolve_topics(ns.namespace, ns.topic)
    except BagError as exc:
        print(f"recorder: {exc}", file=sys.stderr)
        return 2

    from hawt_common.runtime import run_nodes

    holder: list[Recorder] = []

    def make(ctx: Any) -> list[Recorder]:
        holder.append(
            Recorder(
                topics,
                ns.bag,
                compression=None if ns.compression == "none" else ns.compression,
                resume=ns.resume,
                diagnostics_of=ns.diagnostics_of,
                qos_events=not ns.no_qos_events,
                context=ctx,
            )
        )
        return holder

    def on_stop() -> None:
        counts = holder[0].close()
        print(f"recorder: wrote {sum(counts.values())} messages to {ns.bag}", file=sys.stderr)

    try:
        return run_nodes(
            make, args=["recorder", *argv], on_stop=on_stop, allow_events=False
        )  # raw subscriptions
    except BagError as exc:
        print(f"recorder: {exc}", file=sys.stderr)
        return 2
    finally:
        if holder:
            holder[0].close()


if __name__ == "__main__":
    sys.exit(main())
