"""Test isolation: every test process gets its own ROS domain, localhost-only discovery."""

from __future__ import annotations

import os
import zlib
from pathlib import Path


def _domain_id() -> int:
    """This test process's ROS domain (100-199). Under pytest-xdist every worker of a run gets
    its own (the run's slot plus the worker's index: two workers never share one, so their graphs
    and `hawt launch` children, which inherit it, cannot see each other); a run without xdist
    takes one from its pid. Separate runs on one machine pick their slot at random."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")  # gw0, gw1, ... (set before conftest)
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID", "")
    if worker.startswith("gw") and run:
        n = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
        slot = zlib.crc32(run.encode()) % max(1, 100 // n)
        return 100 + (slot * n + int(worker[2:])) % 100
    return 100 + os.getpid() % 100


if os.environ.get("PYTEST_XDIST_WORKER"):  # workers side by side: never one domain for two
    os.environ["ROS_DOMAIN_ID"] = str(_domain_id())
else:
    os.environ.setdefault("ROS_DOMAIN_ID", str(_domain_id()))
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

# The longest tests, with their duration [s] in a serial run on this 2-core machine (--durations):
# they are started first, so that `make test`'s workers (pytest-xdist) run them side by side and
# end together rather than one waiting on a long test picked up last. Only the order changes: a
# test missing here runs after them, in file order.
LONGEST = {
    "test_netns.py::test_turbine_and_fdi_in_two_network_namespaces_survive_link_cuts": 122,
    "test_farm.py::test_shared_processes_give_each_turbine_the_numbers_of_its_own_processes": 90,
    "test_farm.py::test_three_turbines_one_clock_every_stream_complete_and_stamped": 85,
    "test_supervision.py::test_killed_recorder_restarts_into_the_next_bag_file": 62,
    "test_supervision.py::test_killed_estimator_is_back_and_the_run_completes": 54,
    "test_scada_ros.py::test_the_farm_launch_with_scada_keeps_two_turbines_alarms_apart": 51,
    "test_registry.py::test_every_registered_kind_runs_live_and_replays_to_the_same_bytes": 48,
    "test_colcon.py::test_colcon_build_on_a_copy": 43,
    "live_bag": 40,  # the tests on the session's live launch (recorded once): ~35 s together
    "test_launch_cli.py::test_two_turbines_side_by_side": 38,
    "test_lab_imports.py::test_launch_and_replay_without_the_lab_libraries": 31,
    "test_supervision.py::test_kill_9_of_the_launcher_leaves_no_orphan_and_a_closed_bag": 25,
    "test_launch_cli.py::test_sigint_leaves_a_complete_indexed_bag": 25,
    "test_farm.py::test_a_bag_per_turbine_holds_that_turbine_only": 24,
    "test_scada_ros.py::test_a_fault_in_a_fast_run_reaches_the_client_as_level_2_and_stays": 22,
    "test_lab_imports.py::test_replay_of_an_offline_bag_without_the_lab_libraries": 21,
    "test_fuzz_estimators.py::test_any_input_no_crash_finite_honest_alarm_and_recovery": 19,
    "test_farm.py::test_hawt_launch_refuses_to_start_beside_a_foreign_publisher": 19,
    "test_supervision.py::test_loss_of_the_plant_ends_the_run_with_a_closed_bag": 18,
    "test_graph_ros.py::test_graph_reproduces_offline_simulation": 12,
    "test_scada_server.py::test_only_clients_in_the_trust_list_open_a_secured_session": 12,
    "test_guard.py::test_gate_rate_on_fault_free_noise": 10,
    "test_supervision.py::test_play_at_a_tiny_rate_stops_on_a_signal": 8,
}


def pytest_collection_modifyitems(config, items):
    """The longest tests go first (:data:`LONGEST`), the others keep their order; every worker
    computes the same order, as xdist requires. (No xdist_group marks: with pytest 9.2,
    pytest-xdist 3.8's --dist loadgroup does not group, it sets ``item._nodeid``, which pytest 9
    no longer reads; the live_bag fixture shares its launch across workers itself.)"""

    def weight(item) -> float:
        if "live_bag" in getattr(item, "fixturenames", ()):
            return LONGEST["live_bag"]
        return LONGEST.get(item.nodeid.rpartition("/")[2].partition("[")[0], 0)

    items.sort(key=lambda item: -weight(item))  # stable


@pytest.fixture(scope="session")
def live_bag(tmp_path_factory, worker_id):
    """One recorded live launch (a process per node) with every estimator enabled (kf, both
    IMMs, window, sls): 40 s, a gain fault at 20 s, seed 4. The replay-equals-live tests of
    test_replay, test_window_ros and test_sls compare their estimator's topics with it: one
    launch (~15-25 s) instead of one per file; the estimators do not feed the plant, so each
    one's inputs are those of a launch with it alone. Under pytest-xdist the first worker that
    needs it records it in the run's common temporary directory (under a lock) and the others
    read that bag: one launch per run, not one per worker."""
    import fcntl
    import json
    import tempfile

    from hawt_common.config import load_scenario

    from hawt_bringup.launch import launch

    sets = [
        "duration=40",
        "faults.gain.start=20",
        *(f"estimators.{k}.enabled=true" for k in ("kf", "imm_gain", "imm_delay", "window", "sls")),
        "seed=4",
    ]
    cfg = load_scenario(None, sets)
    if worker_id == "master":  # no xdist
        bag = tmp_path_factory.mktemp("live") / "bag"
        launch(cfg, record=bag, in_process=False)
        return cfg, bag
    root = tmp_path_factory.getbasetemp().parent  # common to the run's workers
    done = root / "live_bag.json"
    with open(root / "live_bag.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, also on an error
        if not done.exists():
            bag = Path(tempfile.mkdtemp(prefix="live", dir=root)) / "bag"
            launch(cfg, record=bag, in_process=False)
            done.write_text(json.dumps({"bag": str(bag), "sets": sets}))
    info = json.loads(done.read_text())
    assert info["sets"] == sets, info
    return cfg, Path(info["bag"])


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
