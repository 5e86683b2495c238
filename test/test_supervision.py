"""The supervisor of hawt launch (no ROS): children die with the launcher, restart on failure
with backoff and a maximum, drained output; publishers that survive RMW errors; play's rate."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import pytest
from hawt_bringup.player import check_rate
from hawt_bringup.supervisor import RestartPolicy, SupervisionError, Supervisor
from hawt_common.config import load_scenario
from hawt_common.runtime import PublishStats, RetryingPublisher, wait_all_acked
from rclpy._rclpy_pybind11 import RCLError

from hawt_bag import BagError
from hawt_bringup.launch import child_environment


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait(cond, limit: float = 20.0) -> bool:
    t_end = time.monotonic() + limit
    while not cond() and time.monotonic() < t_end:
        time.sleep(0.05)
    return cond()


@pytest.fixture
def modules(tmp_path):
    """Child modules: exit with a code, sleep, or flood the pipe."""
    (tmp_path / "exit_with.py").write_text("import sys\nsys.exit(int(sys.argv[1]))\n")
    (tmp_path / "sleeper.py").write_text("import time\nwhile True:\n    time.sleep(1)\n")
    (tmp_path / "flood.py").write_text(
        "import sys\nfor i in range(20000):\n    print('x' * 100, i, file=sys.stderr)\n"
        "print('last line', flush=True)\n"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{tmp_path}:{env.get('PYTHONPATH', '')}"
    return env


def test_restart_on_failure_doubles_the_backoff_up_to_the_maximum(modules):
    sup = Supervisor(modules)
    policy = RestartPolicy("on-failure", max_restarts=3, backoff=0.5, backoff_max=1.5)
    child = sup.start("node", "exit_with", ["3"], policy)
    now = 1000.0
    delays = []
    try:
        for _ in range(3):
            child.proc.wait(timeout=30)
            assert sup.poll(now) == []
            delays.append(child.restart_at - now)
            now = child.restart_at
            sup.poll(now)  # respawns
            assert child.restart_at is None
        child.proc.wait(timeout=30)
        with pytest.raises(SupervisionError, match="'node' exited with code 3 after 3 restarts"):
            sup.poll(now + 1)
    finally:
        sup.stop_all(5)
    assert delays == [0.5, 1.0, 1.5]
    assert child.restarts == 3
    assert [code for _, code in child.exits] == [3, 3, 3, 3]
    assert [r["code"] for r in sup.restart_report()["node"]] == [3, 3, 3]


def test_policy_no_reports_the_loss_once(modules):
    sup = Supervisor(modules)
    child = sup.start("plant", "exit_with", ["9"], RestartPolicy("no"))
    child.proc.wait(timeout=30)
    assert sup.poll() == ["plant"]
    assert sup.poll() == []
    assert child.restarts == 0
    assert sup.returncodes() == {"plant": 9}


def test_stopping_children_are_not_restarted(modules):
    sup = Supervisor(modules)
    child = sup.start("node", "sleeper", [], RestartPolicy())
    sup.stop(["node"], timeout=10)
    assert not child.alive
    assert sup.poll() == []
    assert child.restart_at is None


def test_output_is_drained_so_a_chatty_child_never_blocks(modules):
    sup = Supervisor(modules, quiet=True)
    child = sup.start("chatty", "flood", [], RestartPolicy("no"))
    assert child.proc.wait(timeout=60) == 0  # 2 MB through a 64 kB pipe: blocks if not read
    assert _wait(lambda: "last line" in child.output())


def test_children_die_with_a_killed_launcher(modules, tmp_path):
    launcher = tmp_path / "launcher.py"
    launcher.write_text(
        textwrap.dedent(
            """
            import sys, time
            from hawt_bringup.supervisor import RestartPolicy, Supervisor
            sup = Supervisor()
            pids = [sup.start(f"n{i}", "sleeper", [], RestartPolicy()).proc.pid for i in range(3)]
            print(*pids, flush=True)
            while True:
                sup.poll()
                time.sleep(0.05)
            """
        )
    )
    p = subprocess.Popen(
        [sys.executable, str(launcher)], env=modules, stdout=subprocess.PIPE, text=True
    )
    pids = [int(x) for x in p.stdout.readline().split()]
    assert len(pids) == 3 and all(_alive(pid) for pid in pids)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert _wait(lambda: not any(_alive(pid) for pid in pids)), "orphans left"


def test_child_environment_is_localhost_and_domain_from_the_scenario():
    cfg = load_scenario(None, ["ros.domain_id=42"])
    env = child_environment(cfg, {"PATH": "/bin"})
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    user = {"ROS_DOMAIN_ID": "5", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    env = child_environment(load_scenario(None), user)
    assert env["ROS_DOMAIN_ID"] == "5"  # no domain in the scenario: the environment's
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"  # the user's choice wins


class FlakyPublisher:
    topic_name = "/wt01/control/pitch_command"

    def __init__(self, failures: int) -> None:
        self.failures = failures
        self.sent: list = []

    def publish(self, msg) -> None:
        if self.failures > 0:
            self.failures -= 1
            raise RCLError("Failed to publish: timeout")
        self.sent.append(msg)


def test_publisher_retries_transient_rmw_errors_and_counts_them():
    stats = PublishStats()
    reports: list[str] = []
    pub = RetryingPublisher(
        FlakyPublisher(2), stats, retries=3, backoff_s=0.0, on_failure=reports.append
    )
    assert pub.publish("m1") is True
    assert pub._pub.sent == ["m1"] and stats.retried == 1 and stats.dropped == 0
    pub._pub.failures = 10
    assert pub.publish("m2") is False  # given up, counted, no exception
    assert stats.dropped == 1 and "Failed to publish" in stats.last_error
    assert len(reports) == 2 and "after 2 retries" in reports[0]
    assert pub.topic_name == "/wt01/control/pitch_command"


class UnackedPublisher:
    """A publisher whose matched subscribers never ack (their process died, lease not over)."""

    def __init__(self, subscribers: int) -> None:
        self.subscribers = subscribers
        self.waited: list[float] = []

    def get_subscription_count(self) -> int:
        return self.subscribers

    def wait_for_all_acked(self, timeout) -> bool:  # noqa: ANN001 - an rclpy Duration
        s = timeout.nanoseconds * 1e-9
        self.waited.append(s)
        time.sleep(s)
        return False


def test_shutdown_waits_for_acks_at_most_its_timeout_in_all():
    pubs = [UnackedPublisher(n) for n in (1, 0, 2, 1, 1, 3)]
    t0 = time.monotonic()
    wait_all_acked(pubs, 0.3)
    took = time.monotonic() - t0
    assert 0.29 <= took < 0.6  # not 0.3 s per publisher (1.5 s): peers that died never ack
    assert pubs[1].waited == []  # nothing to wait for without a subscriber
    assert pubs[0].waited[0] == pytest.approx(0.3, abs=0.01)


@pytest.mark.parametrize("rate", [float("nan"), float("inf"), 0.0, -1.0, -0.0])
def test_play_refuses_a_bad_rate(rate):
    with pytest.raises(BagError, match="rate: expected a finite number > 0"):
        check_rate(rate)


@pytest.mark.parametrize("rate", ["nan", "inf", "0", "-2"])
def test_hawt_play_bad_rate_is_one_line(rate, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "hawt_bringup.cli", "play", str(tmp_path), "--rate", rate],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    assert p.stderr.startswith("hawt play: --rate: expected a finite number > 0"), p.stderr
    assert "Traceback" not in p.stderr


def test_supervision_block_is_validated():
    from hawt_common.config import ConfigError

    with pytest.raises(ConfigError, match="supervision.max_restarts: expected an integer"):
        load_scenario(None, ["supervision.max_restarts=-1"])
    with pytest.raises(ConfigError, match="ros.domain_id: expected an integer in"):
        load_scenario(None, ["ros.domain_id=1000"])


# -- hawt launch under process faults (ROS, slow) --------------------------------------------
HAWT = [sys.executable, "-m", "hawt_bringup.cli", "launch"]
ONLY_KF = [
    "--set",
    "estimators.imm_gain.enabled=false",
    "--set",
    "estimators.imm_delay.enabled=false",
    "--set",
    "estimators.diagnosis.enabled=false",
]


def _children(ppid: int) -> dict[int, str]:
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                if int(fh.read().rsplit(")", 1)[1].split()[1]) != ppid:
                    continue
            with open(f"/proc/{d}/cmdline") as fh:
                out[int(d)] = fh.read().replace("\0", " ")
        except OSError:
            pass
    return out


def _wait_for_bag_data(bag, p, size=30_000) -> None:
    mcap = bag / f"{bag.name}_0.mcap"
    assert _wait(lambda: mcap.exists() and mcap.stat().st_size > size, 120), p.poll()


def _times(bag, topic: str) -> list[int]:
    from hawt_bag import BagReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with BagReader(bag) as r:
            return [t for _, _, t, _ in r.messages([topic])]


@pytest.mark.slow
def test_kill_9_of_the_launcher_leaves_no_orphan_and_a_closed_bag(tmp_path):
    bag = tmp_path / "bag"
    p = subprocess.Popen(
        [*HAWT, "--duration", "3000", "--record", str(bag), *ONLY_KF],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_for_bag_data(bag, p)
        kids = _children(p.pid)
        assert len(kids) == 5, kids  # recorder, controller, injector, kf, plant
    finally:  # (a failed check must not leave a 3000 s graph on the domain for later tests)
        p.send_signal(signal.SIGKILL)
        p.wait()
    assert _wait(lambda: not any(_alive(pid) for pid in kids), 30), [
        c for pid, c in kids.items() if _alive(pid)
    ]
    assert _rosbags_count(bag) > 100  # the recorder got SIGTERM and closed the bag


def _rosbags_count(bag) -> int:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        return sum(1 for _ in r.messages())


@pytest.mark.slow
def test_killed_recorder_restarts_into_the_next_bag_file(tmp_path):
    bag = tmp_path / "bag"
    p = subprocess.Popen(
        [*HAWT, "--duration", "200", "--record", str(bag), *ONLY_KF],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for_bag_data(bag, p)
    rec = [pid for pid, c in _children(p.pid).items() if "recorder_node" in c]
    os.kill(rec[0], signal.SIGKILL)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err[-2000:]
    assert "restarted recorder 1x" in out
    import yaml

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap"]
    assert _rosbags_count(bag) == info["message_count"]
    rotor = _times(bag, "/wt01/measurements/rotor_speed")
    assert rotor == sorted(rotor) and rotor[-1] == 1999 * 100_000_000
    steps = sorted(set(rotor))
    gaps = [b - a for a, b in zip(steps, steps[1:]) if b - a > 100_000_000]
    print(
        f"recorder restart: {len(gaps)} gap(s) of {[g / 1e9 for g in gaps]} s sim, "
        f"{2000 - len(steps)} rotor-speed samples lost"
    )
    assert len(gaps) <= 1  # only what was in flight or published while the recorder was down


@pytest.mark.slow
def test_killed_estimator_is_back_and_the_run_completes(tmp_path):
    bag = tmp_path / "bag"
    p = subprocess.Popen(
        [*HAWT, "--duration", "40", "--realtime", "--record", str(bag), *ONLY_KF],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for_bag_data(bag, p)
    time.sleep(3)
    kf = [pid for pid, c in _children(p.pid).items() if "kf_node" in c]
    os.kill(kf[0], signal.SIGKILL)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err[-2000:]
    assert "restarted kf_estimator 1x (exit -9" in out, out
    print([line for line in out.splitlines() if "restarted" in line])
    kf_t = _times(bag, "/wt01/fdi/kf/wind_speed")
    # In real-time pacing a headerless output published after the next /clock (an estimator
    # running a sample late, as at start-up under load) is logged at that /clock: short gaps
    # with a duplicate next to them. The restart is the one gap longer than a second.
    gaps = [(a, b - a) for a, b in zip(kf_t, kf_t[1:]) if b - a > 1_000_000_000]
    assert len(gaps) == 1, gaps
    down_s = gaps[0][1] / 1e9  # real-time pacing: sim time ~ wall time
    lost = 400 - len(kf_t)  # outputs not in the bag: those of the samples it was down for
    assert 0 < lost <= round(down_s / 0.1) + 1, (lost, down_s)
    print(f"kf_estimator back {down_s:.2f} s after kill -9 (sim time of the gap in its outputs)")
    # target 5 s: measured 2.3-3.4 s; 11.6 s once at load average 12 on 2 cores
    assert down_s <= 15.0
    assert kf_t[-1] == 399 * 100_000_000  # its outputs are in the bag up to the end


@pytest.mark.slow
def test_loss_of_the_plant_ends_the_run_with_a_closed_bag(tmp_path):
    bag = tmp_path / "bag"
    p = subprocess.Popen(
        [*HAWT, "--duration", "3000", "--record", str(bag), *ONLY_KF],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for_bag_data(bag, p)
    plant = [pid for pid, c in _children(p.pid).items() if "plant_node" in c]
    os.kill(plant[0], signal.SIGKILL)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2
    assert "plant (the clock master) exited with code -9; the run ended" in err
    assert _rosbags_count(bag) > 100


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_play_at_a_tiny_rate_stops_on_a_signal(tmp_path, sig):
    from hawt_bag import BagWriter, cdr

    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/wt01/truth/wind_speed", "std_msgs/msg/Float64", "stream")
        for k in range(10):
            w.write("/wt01/truth/wind_speed", k * 100_000_000, cdr.encode_float64(k))
    p = subprocess.Popen(
        [sys.executable, "-m", "hawt_bringup.cli", "play", str(tmp_path / "b"), "--rate", "1e-9"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(8)  # past the imports (the first message is published, the second is 1e8 s away)
    p.send_signal(sig)
    out, err = p.communicate(timeout=30)  # hung before: the wait was one long sleep
    assert p.returncode == 130, err
    assert "(interrupted)" in out


def _orphan_under_a_parent(modules, tmp_path, name: str, source: str):
    """Start module ``name`` (``source``, given the path of an 'up' file it writes when up)
    through hawt_bringup.child under a parent with a 1 s orphan grace; the node's pid and the
    parent process, once the node is up."""
    up = tmp_path / "up"
    (tmp_path / f"{name}.py").write_text(source)
    env = {**modules, "HAWT_ORPHAN_GRACE": "1"}
    env.pop("HAWT_PARENT_PID", None)
    code = (
        "import subprocess, sys, time\n"
        f"p = subprocess.Popen([sys.executable, '-m', 'hawt_bringup.child', '{name}', '{up}'],\n"
        "                     stderr=subprocess.PIPE)\n"  # never read: broken once it dies
        "print(p.pid, flush=True)\ntime.sleep(120)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              text=True)  # fmt: skip
    try:
        pid = int(parent.stdout.readline())
        assert _wait(up.exists, 30) and _alive(pid)
    except BaseException:
        parent.kill()
        parent.wait()
        raise
    return pid, parent


def test_an_orphan_whose_shutdown_hangs_is_ended(modules, tmp_path):
    # a node that ignores the parent-death SIGTERM (a shutdown that hangs) under a parent that is
    # killed: the child's sentinel ends it HAWT_ORPHAN_GRACE s after (here 1 s)
    source = (
        "import pathlib, signal, sys, time\nsignal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
        "pathlib.Path(sys.argv[1]).write_text('up')\ntime.sleep(120)\n"
    )
    pid, parent = _orphan_under_a_parent(modules, tmp_path, "deaf", source)
    parent.kill()
    parent.wait()
    t0 = time.monotonic()
    assert _wait(lambda: not _alive(pid), 15)
    assert time.monotonic() - t0 >= 0.5  # the grace, not at once: it ignored the SIGTERM


def test_an_orphan_hung_while_holding_the_gil_is_ended(modules, tmp_path):
    # issue 22: a node stuck in C with the GIL held (as in Fast DDS's shared-memory port
    # recovery) runs no Python thread ever again, nor its SIGTERM handler; the sentinel is a
    # process of its own, so it still ends the node after the grace
    source = (
        "import ctypes, pathlib, signal, sys\n"
        "signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))  # never runs: GIL held below\n"
        "pathlib.Path(sys.argv[1]).write_text('up')\n"
        "libc = ctypes.PyDLL(None)  # PyDLL keeps the GIL during its calls\n"
        "mutex = ctypes.create_string_buffer(64)  # zeros: PTHREAD_MUTEX_INITIALIZER\n"
        "libc.pthread_mutex_lock(mutex)\n"
        "libc.pthread_mutex_lock(mutex)  # a futex wait for good, as in the DDS hang\n"
    )
    pid, parent = _orphan_under_a_parent(modules, tmp_path, "stuck", source)
    try:
        time.sleep(1.5)  # longer than the grace: a launcher that lives keeps its node
        assert _alive(pid)
    finally:
        parent.kill()
        parent.wait()
    t0 = time.monotonic()
    assert _wait(lambda: not _alive(pid), 15), "the hung orphan is still alive"
    assert time.monotonic() - t0 >= 0.5  # after the grace, not at once
    # and its sentinel died with it (an exited one may linger as a zombie of the dead orphan)
    assert _wait(lambda: not [c for c in _children(pid) if _alive(c)], 5), _children(pid)


def _descendants(pid: int) -> dict[int, str]:
    """Every process below ``pid`` (children, their sentinels, ...)."""
    out, todo = {}, [pid]
    while todo:
        kids = _children(todo.pop())
        out.update(kids)
        todo += list(kids)
    return out


@pytest.mark.soak
@pytest.mark.parametrize("run", range(5))
def test_kill_9_of_a_20_turbine_farm_under_a_hog_leaves_nothing(tmp_path, run):
    # issue 22: SIGKILL of a farm's launcher with the CPU taken by a hog; after the grace of
    # the sentinels (15 s) no process of the farm may be left, however its shutdown went
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    p = subprocess.Popen(
        [*HAWT, "--turbines", "20", "--layout", "shared", "--realtime", "--duration", "3000",
         "--domain", str(150 + run), *ONLY_KF],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        assert _wait(lambda: len(_descendants(p.pid)) >= 8, 240), _descendants(p.pid)
        time.sleep(20)  # every node up and stepping
        procs = _descendants(p.pid)
        p.send_signal(signal.SIGKILL)
        p.wait()
        t0 = time.monotonic()
        gone = _wait(lambda: not any(_alive(pid) for pid in procs), 60)
        left = {pid: c for pid, c in procs.items() if _alive(pid)}
        for pid in left:
            os.kill(pid, signal.SIGKILL)
        assert gone, left
        print(f"{len(procs)} processes gone {time.monotonic() - t0:.1f} s after SIGKILL")
    finally:
        hog.kill()
        hog.wait()


def test_stale_shared_memory_is_removed_and_live_segments_kept(tmp_path):
    import mmap

    from hawt_bringup.shm_cleanup import stale_segments

    shm = tmp_path / "shm"
    shm.mkdir()
    stale, live, other = shm / "fastrtps_dead", shm / "fastrtps_live", shm / "not_fastdds"
    for f in (stale, live, other):
        f.write_bytes(b"\0" * 4096)
    (shm / "fastrtps_dead_el").write_bytes(b"")
    (shm / "fastrtps_live_el").write_bytes(b"")
    old = time.time() - 3600
    for f in shm.iterdir():
        os.utime(f, (old, old))
    fresh = shm / "fastrtps_being_created"
    fresh.write_bytes(b"")
    proc = tmp_path / "proc"
    (proc / "42").mkdir(parents=True)  # a live process mapping the live segment
    with open(live, "r+b") as fh, mmap.mmap(fh.fileno(), 4096):
        (proc / "42" / "maps").write_text(f"7f00-7f01 rw-s 0 00:1 1 /dev/shm/{live.name}\n")
        got = {p.name for p in stale_segments(shm, proc)}
    assert got == {"fastrtps_dead", "fastrtps_dead_el"}  # not the live, fresh or foreign ones
