"""Play a bag back into a live graph: raw CDR publishing with each topic's recorded QoS.

``publisher.publish(bytes)`` in rclpy publishes serialized data as is (``publish_raw``), so no
message is deserialized. Latched (transient_local) topics are published latched. ``/clock`` is
published from the log times when the bag has none. ``rate`` scales time (2.0 = twice as fast),
``rate=0`` (``hawt play --fast``) plays as fast as possible (KEEP_ALL/RELIABLE publishers then
apply back-pressure). ``--rate`` must be a finite number > 0 (nan, inf, 0 and negative rates are
refused); waits are sliced so that even ``--rate 1e-9`` stops at once on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from hawt_bag.cdr import encode_clock
from hawt_common.qos import qos_profile_from_offered

from hawt_bag import BagError, BagReader
from hawt_bringup.recorder_node import CLOCK_TOPIC, CLOCK_TYPE, import_message


@dataclass
class PlayStats:
    """What a play did: messages (per topic, /clock), wall and bag seconds, loops."""

    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    clock_messages: int = 0
    wall_s: float = 0.0
    bag_s: float = 0.0
    loops: int = 0
    interrupted: bool = False

    @property
    def rate_msgs_per_s(self) -> float:
        """Messages published per wall second."""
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


@dataclass
class _Timeline:
    """Log time of the first and last message played, and the wall time of the first."""

    first_log: int | None = None
    last_log: int | None = None
    t_start: float = field(default_factory=time.monotonic)


def play(
    bag_dir: str,
    rate: float = 1.0,
    namespace_remap: dict[str, str] | str | None = None,
    loop: bool = False,
    topics: list[str] | None = None,
    *,
    context: Any = None,
    start_delay_s: float = 0.5,
    wait_for_subscribers_s: float = 0.0,
    hold_s: float = 0.0,
    publish_clock: bool | None = None,
    stop: Callable[[], bool] | None = None,
) -> PlayStats:
    """Publish the bag's messages; returns :class:`PlayStats`. Ctrl-C stops cleanly.

    ``context``: an initialized rclpy Context (else one is created and shut down here).
    ``start_delay_s``: time for discovery before the first message; ``wait_for_subscribers_s``:
    additionally wait up to this long until every publisher has a subscriber; ``hold_s``: keep
    the publishers (latched values) alive after the last message; ``stop``: truthy to stop."""
    import rclpy
    from hawt_common.runtime import wait_all_acked
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    check_rate(rate, allow_zero=True)
    remap = parse_remap(namespace_remap)
    stats = PlayStats()
    with BagReader(bag_dir) as reader:
        selected = _selected_topics(reader, topics, bag_dir)
        types = {t: import_message(reader.topics()[t]) for t in selected}
        if publish_clock is None:
            publish_clock = CLOCK_TOPIC not in reader.topics()
        own_ctx = context is None
        if own_ctx:
            context = Context()
            rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        node = None
        tl = _Timeline()
        try:
            node = rclpy.create_node("player", context=context)
            pubs, clock_pub = _publishers(node, reader, types, remap, publish_clock)
            _wait_for_subscribers(pubs, start_delay_s, wait_for_subscribers_s)
            tl.t_start = time.monotonic()
            _play_loop(reader, selected, pubs, clock_pub, rate, loop, stop, stats, tl)
            if hold_s > 0 and not stats.interrupted:
                time.sleep(hold_s)
            # (subscribers may still be draining a fast playback: 2 s per topic in all)
            wait_all_acked(pubs.values(), 2.0 * len(pubs))
        except KeyboardInterrupt:
            stats.interrupted = True
        finally:
            stats.wall_s = time.monotonic() - tl.t_start
            if tl.first_log is not None and tl.last_log is not None:
                stats.bag_s = (tl.last_log - tl.first_log) / 1e9
            if node is not None:
                node.destroy_node()
            if own_ctx and context.ok():
                rclpy.shutdown(context=context)
    return stats


def check_rate(rate: float, allow_zero: bool = False) -> float:
    """``rate`` if it is a finite number > 0 (or 0 with ``allow_zero``), else :class:`BagError`."""
    ok = (
        isinstance(rate, (int, float))
        and math.isfinite(rate)
        and (rate > 0 or (allow_zero and rate == 0))
    )
    if not ok:
        expected = (
            "a finite number >= 0 (0 = as fast as possible)"
            if allow_zero
            else ("a finite number > 0 (--fast plays as fast as possible)")
        )
        raise BagError(f"rate: expected {expected}, found {rate!r}")
    return float(rate)


def _sleep_until(deadline: float, stop: Callable[[], bool] | None) -> bool:
    """Sleep until the monotonic ``deadline`` in slices of <= 0.05 s; True if ``stop()`` said
    to stop meanwhile (so that a tiny rate still reacts to Ctrl-C/SIGTERM at once)."""
    while True:
        if stop is not None and stop():
            return True
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        time.sleep(min(left, 0.05))


def _selected_topics(reader: BagReader, topics: list[str] | None, bag_dir: str) -> list[str]:
    available = reader.topics()
    selected = list(available) if topics is None else list(topics)
    missing = [t for t in selected if t not in available]
    if missing:
        raise BagError(
            f"bag {bag_dir}: expected topics {', '.join(missing)}, "
            f"found only {', '.join(sorted(available)) or 'none'}"
        )
    return selected


def _publishers(
    node: Any,
    reader: BagReader,
    types: dict[str, Any],
    remap: dict[str, str] | None,
    publish_clock: bool,
) -> tuple[dict[str, Any], Any]:
    """A publisher per topic (``types``: their message classes) with its recorded QoS, and one
    for /clock (or None)."""
    pubs = {
        t: node.create_publisher(typ, _remap(t, remap), qos_profile_from_offered(reader.qos(t)))
        for t, typ in types.items()
    }
    clock_pub = None
    if publish_clock:
        clock_pub = node.create_publisher(
            import_message(CLOCK_TYPE), CLOCK_TOPIC, qos_profile_from_offered([])
        )
    return pubs, clock_pub


def _wait_for_subscribers(pubs: dict[str, Any], delay_s: float, wait_s: float) -> None:
    if delay_s > 0:
        time.sleep(delay_s)
    t_wait = time.monotonic() + wait_s
    while (
        wait_s > 0
        and time.monotonic() < t_wait
        and not all(p.get_subscription_count() for p in pubs.values())
    ):
        time.sleep(0.01)


def _play_loop(
    reader: BagReader,
    selected: list[str],
    pubs: dict[str, Any],
    clock_pub: Any,
    rate: float,
    loop: bool,
    stop: Callable[[], bool] | None,
    stats: PlayStats,
    tl: _Timeline,
) -> None:
    """Publish the messages at ``rate`` (0: as fast as possible), once or in a loop."""
    last_clock = None
    while True:
        for topic, _msgtype, t, data in reader.messages(topics=selected):
            if stop is not None and stop():
                stats.interrupted = True
                break
            if tl.first_log is None:
                tl.first_log = t
                tl.t_start = time.monotonic()
            if rate > 0 and _sleep_until(tl.t_start + (t - tl.first_log) / 1e9 / rate, stop):
                stats.interrupted = True
                break
            if clock_pub is not None and t != last_clock:
                clock_pub.publish(encode_clock(t))
                stats.clock_messages += 1
                last_clock = t
            pubs[topic].publish(data)
            stats.messages += 1
            stats.per_topic[topic] = stats.per_topic.get(topic, 0) + 1
            tl.last_log = t
        stats.loops += 1
        if not loop or stats.interrupted:
            break
        if tl.last_log is not None and tl.first_log is not None:
            # next loop continues the time line
            span = (tl.last_log - tl.first_log) / 1e9 / rate if rate > 0 else 0.0
            tl.t_start = time.monotonic() - span


def add_play_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add ``hawt play``'s arguments to ``parser``."""
    parser.add_argument("bag", help="bag directory (or .mcap file)")
    parser.add_argument(
        "--rate", type=float, default=1.0, help="time scale, a finite number > 0 (default 1)"
    )
    parser.add_argument("--fast", action="store_true", help="play as fast as possible")
    parser.add_argument(
        "--remap-namespace", default=None, metavar="FROM:TO", help="e.g. /wt01:/wt02"
    )
    parser.add_argument("--loop", action="store_true", help="play the bag in a loop")
    parser.add_argument(
        "--topics", nargs="+", default=None, help="only these topics (recorded names)"
    )
    parser.add_argument(
        "--discovery-wait",
        type=float,
        default=0.5,
        metavar="S",
        help="seconds for discovery before the first message (default 0.5)",
    )
    parser.add_argument(
        "--hold", type=float, default=0.0, help="seconds to keep latched topics alive at the end"
    )
    return parser


def run_play(args: argparse.Namespace) -> int:
    """``hawt play``: returns the exit code (0 ok, 2 bad bag/arguments, 130 interrupted)."""
    import sys

    from hawt_common.stop_signals import catch_stop_signals

    try:
        rate = 0.0 if args.fast else check_rate(args.rate)
    except BagError as exc:
        print(f"hawt play: --{exc}", file=sys.stderr)
        return 2
    stop_flag, restore_signals = catch_stop_signals()
    try:
        stats = play(
            args.bag,
            rate=rate,
            namespace_remap=args.remap_namespace,
            loop=args.loop,
            topics=args.topics,
            start_delay_s=args.discovery_wait,
            hold_s=args.hold,
            stop=lambda: bool(stop_flag),
        )
    except BagError as exc:
        print(f"hawt play: {exc}", file=sys.stderr)
        return 2
    finally:
        restore_signals()
    print(
        f"played {stats.messages} messages ({stats.bag_s:.2f} s of bag) in {stats.wall_s:.2f} s"
        + (" (interrupted)" if stats.interrupted else "")
    )
    return 130 if stats.interrupted else 0


def main(argv: list[str] | None = None) -> int:
    """The ``player`` entry point."""
    parser = add_play_arguments(
        argparse.ArgumentParser(prog="player", description="Play a rosbag2 MCAP bag.")
    )
    return run_play(parser.parse_args(argv))


if __name__ == "__main__":
    import sys

    sys.exit(main())
