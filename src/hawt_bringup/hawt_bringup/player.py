"""Play a bag back into a live graph: raw CDR publishing with each topic's recorded QoS.

``publisher.publish(bytes)`` in rclpy publishes serialized data as is (``publish_raw``), so no
message is deserialized. Latched (transient_local) topics are published latched. ``/clock`` is
published from the log times when the bag has none. ``rate`` scales time (2.0 = twice as fast),
``rate=0`` plays as fast as possible (KEEP_ALL/RELIABLE publishers then apply back-pressure).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

from hawt_bag import BagError, BagReader
from hawt_common.qos import qos_profile_from_offered
from hawt_bag.cdr import encode_clock

from hawt_bringup.recorder_node import CLOCK_TOPIC, CLOCK_TYPE, import_message


@dataclass
class PlayStats:
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    clock_messages: int = 0
    wall_s: float = 0.0
    bag_s: float = 0.0
    loops: int = 0
    interrupted: bool = False

    @property
    def rate_msgs_per_s(self) -> float:
        return self.messages / self.wall_s if self.wall_s > 0 else 0.0


def _remap(name: str, remap: dict[str, str] | None) -> str:
    for old, new in (remap or {}).items():
        old_ns = old.rstrip("/")
        if name == old_ns or name.startswith(old_ns + "/"):
            return new.rstrip("/") + name[len(old_ns) :]
    return name


def parse_remap(text: str | dict | None) -> dict[str, str] | None:
    """'/wt01:/wt02' (or a dict) -> {'/wt01': '/wt02'}."""
    if text is None or isinstance(text, dict):
        return text
    if text.count(":") != 1 or not all(text.split(":")):
        raise BagError(f"namespace remap {text!r}: expected FROM:TO, e.g. /wt01:/wt02")
    old, new = text.split(":")
    return {old: new}


def play(
    bag_dir: str,
    rate: float = 1.0,
    namespace_remap: dict[str, str] | str | None = None,
    loop: bool = False,
    topics: list[str] | None = None,
    *,
    context=None,
    start_delay_s: float = 0.5,
    wait_for_subscribers_s: float = 0.0,
    hold_s: float = 0.0,
    publish_clock: bool | None = None,
    stop=None,
) -> PlayStats:
    """Publish the bag's messages; returns :class:`PlayStats`. Ctrl-C stops cleanly.

    ``context``: an initialized rclpy Context (else one is created and shut down here).
    ``start_delay_s``: time for discovery before the first message; ``wait_for_subscribers_s``:
    additionally wait up to this long until every publisher has a subscriber; ``hold_s``: keep
    the publishers (latched values) alive after the last message; ``stop``: a callable, truthy
    to stop early.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    if rate < 0:
        raise BagError(f"rate: expected >= 0 (0 = as fast as possible), found {rate}")
    remap = parse_remap(namespace_remap)
    stats = PlayStats()
    with BagReader(bag_dir) as reader:
        available = reader.topics()
        selected = list(available) if topics is None else list(topics)
        missing = [t for t in selected if t not in available]
        if missing:
            raise BagError(
                f"bag {bag_dir}: expected topics {', '.join(missing)}, found only {', '.join(sorted(available)) or 'none'}"
            )
        types = {t: import_message(available[t]) for t in selected}
        if publish_clock is None:
            publish_clock = CLOCK_TOPIC not in available
        own_ctx = context is None
        if own_ctx:
            context = Context()
            rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        node = None
        first_log = last_log = None
        t_start = time.monotonic()
        try:
            node = rclpy.create_node("player", context=context)
            pubs = {
                t: node.create_publisher(
                    types[t], _remap(t, remap), qos_profile_from_offered(reader.qos(t))
                )
                for t in selected
            }
            clock_pub = None
            if publish_clock:
                clock_pub = node.create_publisher(
                    import_message(CLOCK_TYPE), CLOCK_TOPIC, qos_profile_from_offered([])
                )
            if start_delay_s > 0:
                time.sleep(start_delay_s)
            t_wait = time.monotonic() + wait_for_subscribers_s
            while (
                wait_for_subscribers_s > 0
                and time.monotonic() < t_wait
                and not all(p.get_subscription_count() for p in pubs.values())
            ):
                time.sleep(0.01)
            t_start = time.monotonic()
            last_clock = None
            while True:
                for topic, _msgtype, t, data in reader.messages(topics=selected):
                    if stop is not None and stop():
                        stats.interrupted = True
                        break
                    if first_log is None:
                        first_log = t
                        t_start = time.monotonic()
                    if rate > 0:
                        delay = t_start + (t - first_log) / 1e9 / rate - time.monotonic()
                        if delay > 0:
                            time.sleep(delay)
                    if clock_pub is not None and t != last_clock:
                        clock_pub.publish(encode_clock(t))
                        stats.clock_messages += 1
                        last_clock = t
                    pubs[topic].publish(data)
                    stats.messages += 1
                    stats.per_topic[topic] = stats.per_topic.get(topic, 0) + 1
                    last_log = t
                stats.loops += 1
                if not loop or stats.interrupted:
                    break
                if last_log is not None and first_log is not None:
                    # next loop continues the time line
                    t_start = time.monotonic() - (
                        (last_log - first_log) / 1e9 / rate if rate > 0 else 0.0
                    )
            if hold_s > 0 and not stats.interrupted:
                time.sleep(hold_s)
            for p in pubs.values():
                try:
                    from rclpy.duration import Duration

                    p.wait_for_all_acked(Duration(seconds=2.0))
                except Exception:  # noqa: BLE001 - best effort
                    pass
        except KeyboardInterrupt:
            stats.interrupted = True
        finally:
            stats.wall_s = time.monotonic() - t_start
            if first_log is not None and last_log is not None:
                stats.bag_s = (last_log - first_log) / 1e9
            if node is not None:
                node.destroy_node()
            if own_ctx and context.ok():
                rclpy.shutdown(context=context)
    return stats


def add_play_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("bag", help="bag directory (or .mcap file)")
    parser.add_argument(
        "--rate", type=float, default=1.0, help="time scale, 0 = as fast as possible (default 1)"
    )
    parser.add_argument(
        "--remap-namespace", default=None, metavar="FROM:TO", help="e.g. /wt01:/wt02"
    )
    parser.add_argument("--loop", action="store_true", help="play the bag in a loop")
    parser.add_argument(
        "--topics", nargs="+", default=None, help="only these topics (recorded names)"
    )
    parser.add_argument(
        "--delay", type=float, default=0.5, help="seconds for discovery before the first message"
    )
    parser.add_argument(
        "--hold", type=float, default=0.0, help="seconds to keep latched topics alive at the end"
    )
    return parser


def run_play(args: argparse.Namespace) -> int:
    """``hawt play``: returns the exit code (0 ok, 2 bad bag/arguments, 130 interrupted)."""
    import signal
    import sys

    stop_flag = {"stop": False}

    def handler(signum, _frame):
        stop_flag["stop"] = True

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stats = play(
            args.bag,
            rate=args.rate,
            namespace_remap=args.remap_namespace,
            loop=args.loop,
            topics=args.topics,
            start_delay_s=args.delay,
            hold_s=args.hold,
            stop=lambda: stop_flag["stop"],
        )
    except BagError as exc:
        print(f"hawt play: {exc}", file=sys.stderr)
        return 2
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(
        f"played {stats.messages} messages ({stats.bag_s:.2f} s of bag) in {stats.wall_s:.2f} s"
        + (" (interrupted)" if stats.interrupted else "")
    )
    return 130 if stats.interrupted else 0


def main(argv: list[str] | None = None) -> int:
    parser = add_play_arguments(
        argparse.ArgumentParser(prog="player", description="Play a rosbag2 MCAP bag.")
    )
    return run_play(parser.parse_args(argv))


if __name__ == "__main__":
    import sys

    sys.exit(main())
