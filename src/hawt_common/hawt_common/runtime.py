"""Running rclpy nodes: clean start, Ctrl-C/SIGTERM handling and draining before exit.

Every node main of the project calls :func:`run_nodes`. SIGINT and SIGTERM do not kill the
process mid-callback: they set a flag, the executor then drains what is already queued (so no
sample that reached the process is lost), publishers wait for their subscribers' acks, and the
nodes and the context are shut down. :class:`RetryingPublisher` keeps a node alive through
transient RMW publish errors (count, back off, retry).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from hawt_common.stop_signals import StopFlag, install_signal_handlers


class Activity:
    """Counts callbacks so that a drain loop knows when the queues are empty."""

    def __init__(self) -> None:
        self.count = 0

    def tick(self) -> None:
        """Record that one callback ran."""
        self.count += 1


ACTIVITY = Activity()

# printed to stderr by the recorder once its subscriptions matched: the launcher resumes the
# plant it paused while the recorder restarted (hawt_bringup.launch)
READY_LINE = "hawt: node ready"


def announce_ready() -> None:
    """Print :data:`READY_LINE` to stderr."""
    import sys

    print(READY_LINE, file=sys.stderr, flush=True)


class PublishStats:
    """Publish failures of one node: transient (retried and delivered) and dropped messages."""

    def __init__(self) -> None:
        self.retried = 0  # publish calls that failed at first and succeeded on a retry
        self.dropped = 0  # messages given up after every retry
        self.last_error = ""

    @property
    def failures(self) -> int:
        """Publish calls that failed at least once."""
        return self.retried + self.dropped


class RetryingPublisher:
    """A publisher that survives transient RMW errors (``RCLError: Failed to publish``, e.g. a
    full KEEP_ALL history under a burst): a failed publish is retried after a back-off that
    doubles from ``backoff_s`` for ``retries`` attempts, then dropped and counted; the node never
    crashes. Every other attribute is the wrapped rclpy publisher's."""

    def __init__(
        self,
        pub: Any,
        stats: PublishStats,
        retries: int = 5,
        backoff_s: float = 0.001,
        on_failure: Callable[[str], None] | None = None,
    ) -> None:
        self._pub = pub
        self.stats = stats
        self.retries = retries
        self.backoff_s = backoff_s
        self.on_failure = on_failure

    def publish(self, msg: Any) -> bool:
        """Publish ``msg``; True if it was delivered to the RMW (at once or after retries)."""
        from rclpy._rclpy_pybind11 import RCLError

        delay = self.backoff_s
        for attempt in range(self.retries + 1):
            try:
                self._pub.publish(msg)
            except RCLError as exc:
                self.stats.last_error = str(exc).splitlines()[0][:200]
                if attempt < self.retries:
                    time.sleep(delay)
                    delay *= 2.0
                continue
            if attempt:
                self.stats.retried += 1
                self._report(f"publish on {self._pub.topic_name} succeeded after {attempt} retries")
            return True
        self.stats.dropped += 1
        self._report(f"publish on {self._pub.topic_name} failed: {self.stats.last_error}")
        return False

    def _report(self, text: str) -> None:
        if self.on_failure is not None:
            self.on_failure(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._pub, name)


def init_context(args: list[str] | None = None) -> Context:
    """A fresh rclpy context initialised with ``args`` and without rclpy's own signal handlers."""
    ctx = Context()
    rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    return ctx


def make_executor(ctx: Context, allow_events: bool = True) -> Executor:
    """The nodes' executor: rclpy's SingleThreadedExecutor; with ``HAWT_EXECUTOR=events`` (and
    ``allow_events``) rclpy's experimental EventsExecutor (C++), which cuts the real-time latency of
    the loop by half (docs/benchmarks.md) but is experimental in Jazzy: its open issues include
    crashes on publisher/subscription destruction, and rclpy 7.1.6's fails on raw subscriptions
    (the recorder) and with several nodes in one executor ("SystemError: null argument to
    internal routine"), so those always take the SingleThreadedExecutor."""
    if allow_events and os.environ.get("HAWT_EXECUTOR") == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=ctx)
    return SingleThreadedExecutor(context=ctx)


def drain(executor: Executor, quiet_s: float = 0.3, limit_s: float = 10.0) -> None:
    """Spin until no callback ran for ``quiet_s`` seconds (bounded by ``limit_s``)."""
    t_end = time.monotonic() + limit_s
    last = ACTIVITY.count
    quiet_since = time.monotonic()
    while time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.02)
        if ACTIVITY.count != last:
            last = ACTIVITY.count
            quiet_since = time.monotonic()
        elif time.monotonic() - quiet_since > quiet_s:
            return


def wait_acked(nodes: Iterable[Node], timeout_s: float = 2.0) -> None:
    """Wait (best effort, ``timeout_s`` in all) until subscribers acked every node's samples."""
    wait_all_acked([pub for node in nodes for pub in node.publishers], timeout_s)


def wait_all_acked(publishers: Iterable[Any], timeout_s: float = 2.0) -> None:
    """Wait (best effort) until the matched subscribers acked every sample of ``publishers``:
    ``timeout_s`` in all, not per publisher, so a node whose peers died (still matched until
    their lease ends) stops within it; publishers with no subscriber are skipped."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    for pub in publishers:
        left = deadline - time.monotonic()
        if left <= 0.0:
            return
        try:
            if pub.get_subscription_count() > 0:
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # noqa: BLE001 - best effort at shutdown
            pass


@contextlib.contextmanager
def _profiled() -> Iterator[None]:
    """With ``HAWT_PROFILE=DIR`` (hawt bench farm), the cProfile of the spin loop written to
    ``DIR/<module>-<pid>.prof``; otherwise nothing."""
    out_dir = os.environ.get("HAWT_PROFILE")
    if not out_dir:
        yield
        return
    import cProfile
    import sys

    prof = cProfile.Profile()
    prof.enable()
    try:
        yield
    finally:
        prof.disable()
        module = (sys.argv[0].rpartition("/")[2] or "node").removesuffix(".py")
        prof.dump_stats(os.path.join(out_dir, f"{module}-{os.getpid()}.prof"))


def run_nodes(
    make_nodes: Callable[[Context], list[Node]],
    args: list[str] | None = None,
    done: Callable[[], bool] | None = None,
    on_stop: Callable[[], None] | None = None,
    allow_events: bool = True,
) -> int:
    """Create the nodes, spin until ``done()`` or a signal, drain, and shut down cleanly
    (``allow_events``: see :func:`make_executor`)."""
    flag = StopFlag()
    install_signal_handlers(flag)
    ctx = init_context(args)
    executor: Executor | None = None
    nodes: list[Node] = []
    try:
        nodes = make_nodes(ctx)
        # rclpy 7.1.6's EventsExecutor fails with several nodes (make_executor)
        executor = make_executor(ctx, allow_events and len(nodes) == 1)
        for n in nodes:
            executor.add_node(n)
        with _profiled():
            while not flag and not (done is not None and done()):
                executor.spin_once(timeout_sec=0.1)
        drain(executor)
        wait_acked(nodes)
        if on_stop is not None:
            on_stop()
        return 0
    finally:
        shutdown(executor, nodes, ctx)


def run_until_done(
    make_nodes: Callable[[Context], list[Any]], args: list[str] | None = None
) -> int:
    """:func:`run_nodes` for nodes that say when their work is over (their ``done`` attribute:
    the plants and the farm clock once the scenario is simulated): it ends when all are."""
    holder: list[Any] = []  # the nodes, once made

    def make(ctx: Context) -> list[Node]:
        holder.extend(make_nodes(ctx))
        return holder

    return run_nodes(make, args, done=lambda: bool(holder) and all(n.done for n in holder))


def shutdown(executor: Executor | None, nodes: Iterable[Node], ctx: Context) -> None:
    """Remove and destroy the nodes, stop the executor and shut the context down."""
    for n in nodes:
        if executor is not None:
            executor.remove_node(n)
        n.destroy_node()
    if executor is not None:
        executor.shutdown(timeout_sec=1.0)
    if ctx.ok():
        rclpy.shutdown(context=ctx)
