"""Test isolation: every test process gets its own ROS domain, localhost-only discovery."""

from __future__ import annotations

import os

os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_SEVERITY", "ERROR")


import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

# fuzz tests (@pytest.mark.fuzz) run a few examples in `make test` and many in `make fuzz`
# (HYPOTHESIS_PROFILE=fuzz); `make fuzz` reports how many cases ran
settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True)
settings.register_profile(
    "fuzz", max_examples=2500, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def ros_graph():
    """An rclpy context and executor for nodes created in the test; always shut down."""
    from hawt_common.runtime import init_context, shutdown
    from rclpy.executors import SingleThreadedExecutor

    ctx = init_context()
    ex = SingleThreadedExecutor(context=ctx)
    nodes: list = []

    class Graph:
        context = ctx
        executor = ex

        @staticmethod
        def add(node):
            nodes.append(node)
            ex.add_node(node)
            return node

        @staticmethod
        def spin_until(cond, timeout: float = 30.0) -> bool:
            import time

            t0 = time.monotonic()
            while not cond() and time.monotonic() - t0 < timeout:
                ex.spin_once(timeout_sec=0.05)
            return cond()

    try:
        yield Graph
    finally:
        shutdown(ex, nodes, ctx)
