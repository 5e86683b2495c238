"""Test isolation: every test process gets its own ROS domain, localhost-only discovery."""

from __future__ import annotations

import os

os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_SEVERITY", "ERROR")
# one OpenBLAS thread in the test process and the nodes it starts (before numpy is imported):
# on 2 cores shared with up to ~10 node processes its spinning worker threads only contend
# (test_window's dense solves: 8 s single-threaded, 23-77 s with 2 threads under load). The
# numerical tests pass with either (checked with OPENBLAS_NUM_THREADS=1 and 2 on five kernels);
# OPENBLAS_NUM_THREADS=2 make test runs them threaded.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

# fuzz tests (@pytest.mark.fuzz) run a few examples in `make test` and many in `make fuzz`
# (HYPOTHESIS_PROFILE=fuzz); `make fuzz` reports how many cases ran
settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True)
settings.register_profile(
    "fuzz", max_examples=2500, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def live_bag(tmp_path_factory):
    """One recorded live launch (a process per node) with every estimator enabled (kf, both
    IMMs, window, sls): 40 s, a gain fault at 20 s, seed 4. The replay-equals-live tests of
    test_replay, test_window_ros and test_sls compare their estimator's topics with it: one
    launch (~15-25 s) instead of one per file; the estimators do not feed the plant, so each
    one's inputs are those of a launch with it alone."""
    from hawt_common.config import load_scenario

    from hawt_bringup.launch import launch

    cfg = load_scenario(
        None,
        [
            "duration=40",
            "faults.gain.start=20",
            *(
                f"estimators.{k}.enabled=true"
                for k in ("kf", "imm_gain", "imm_delay", "window", "sls")
            ),
            "seed=4",
        ],
    )
    bag = tmp_path_factory.mktemp("live") / "bag"
    launch(cfg, record=bag, in_process=False)
    return cfg, bag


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
