"""Across hosts on one machine: the turbine in one Linux network namespace, the FDI in another.

Two namespaces joined by a veth pair (10.231.x.0/24) stand for two hosts. In ``hawt_a``: the
control loop (plant in real-time pacing, controller, fault injector) and a probe of what comes
back over the link; in ``hawt_b``: the KF and the gain IMM, the recorder and a probe of the
measurements' arrival. One DDS domain, multicast discovery over the veth
(``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``), UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: the
namespaces share /dev/shm, so Fast DDS's shared-memory transport could bypass the link).

The link is cut twice (``ip link set down``):

1. 10 s, shorter than the DDS participant lease (Fast DDS: 20 s): the RELIABLE/KEEP_ALL writers
   keep every sample and deliver them once the link is back: nothing is lost, the samples come
   late in a burst (measured), the estimators see no gap and their alarms stay the detector's.
2. 25 s, longer than the lease: the participants drop each other, the samples sent meanwhile
   are lost; after re-discovery the estimators count the missing samples on /diagnostics
   (``input_gaps``, ``gap_samples``), show WARN ``input_gap`` with the gap's length, re-converge
   to OK, and still raise the gain fault injected later, an ERROR that crosses the link back.

Needs root and ``ip netns``; skipped with the reason otherwise. Namespaces and processes are
always removed (fixture finalizer). About 2 min.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hawt_bag.cdr import stamp_ns_of
from hawt_common.config import load_scenario

from hawt_bag import BagReader

pytestmark = pytest.mark.slow

HERE = Path(__file__).resolve().parent
NS = "/wt01"
TS = 0.1
DURATION = 100.0
CUT1 = (10.0, 10.0)  # (start [s of plant time], length [s]): shorter than the DDS lease
CUT2 = (30.0, 25.0)  # longer than the lease (Fast DDS default 20 s)
FAULT_T = 85.0  # sigma 1 -> 0.5
START_LOSS = 2.0  # s: samples the start-up may lose across the namespaces (docs/limitations.md)
REMATCH_LOSS = 6.0  # s after a lease-long cut's gap in which other topics may still lack samples
SUFFIX = str(os.getpid() % 100000)


def _skip_reason() -> str | None:
    """Why this machine cannot run the test (None: it can)."""
    if not sys.platform.startswith("linux"):
        return "Linux network namespaces only"
    if os.geteuid() != 0:
        return "needs root: creates network namespaces (ip netns) and a veth pair"
    for tool in ("ip", "nsenter"):
        if shutil.which(tool) is None:
            return f"needs the {tool} command"
    probe = f"hawt_probe{SUFFIX}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f"ip netns does not work here: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")


class Hosts:
    """Two network namespaces ``a`` and ``b`` joined by a veth pair; the processes started in
    them (always stopped, and the namespaces deleted, by :meth:`close`)."""

    def __init__(self, tmp: Path) -> None:
        self.a, self.b = f"hawt_a{SUFFIX}", f"hawt_b{SUFFIX}"
        self.veth_a, self.veth_b = f"hwa{SUFFIX}", f"hwb{SUFFIX}"
        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        for ns in (self.a, self.b):
            _ip("netns", "add", ns)
        _ip("link", "add", self.veth_a, "type", "veth", "peer", "name", self.veth_b)
        for ns, dev, addr in ((self.a, self.veth_a, "10.231.0.1/24"),
                              (self.b, self.veth_b, "10.231.0.2/24")):  # fmt: skip
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", addr, "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        self.env = dict(os.environ)
        self.env.update(
            ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",  # multicast discovery over the veth
            FASTDDS_BUILTIN_TRANSPORTS="UDPv4",  # not shared memory: /dev/shm is common
            HAWT_PARENT_PID=str(os.getpid()),  # nsenter execs: the node's parent is this process
            RCUTILS_LOGGING_SEVERITY=os.environ.get("HAWT_NETNS_LOG", "ERROR"),
        )

    def start(self, host: str, name: str, argv: list[str]) -> None:
        """``python argv`` in the namespace ``host`` (output to a log file)."""
        log = self.logs[name] = self.tmp / f"{name}.log"
        with open(log, "w") as fh:
            self.procs[name] = subprocess.Popen(
                ["nsenter", f"--net=/run/netns/{host}", sys.executable, *argv],
                env=self.env, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True,
            )  # fmt: skip

    def node(self, host: str, name: str, module: str, args: list[str]) -> None:
        """A node module through ``hawt_bringup.child`` (it dies with this process)."""
        self.start(host, name, ["-m", "hawt_bringup.child", module, *args])

    def link(self, up: bool) -> None:
        """Cut or restore the link (both ends go down with one)."""
        _ip("-n", self.a, "link", "set", self.veth_a, "up" if up else "down")

    def output(self, name: str) -> str:
        """The tail of a process's log."""
        return self.logs[name].read_text(errors="replace")[-3000:]

    def stop(self, names: list[str], timeout: float = 20.0) -> None:
        """SIGTERM (the nodes drain, the recorder closes its bag), SIGKILL after ``timeout``."""
        for n in names:
            if self.procs[n].poll() is None:
                self.procs[n].send_signal(signal.SIGTERM)
        for n in names:
            try:
                self.procs[n].wait(timeout)
            except subprocess.TimeoutExpired:
                self.procs[n].kill()
                self.procs[n].wait(5)

    def close(self) -> None:
        """Stop every process started here, kill any process still in either namespace (a
        node left behind would publish into later tests), and delete both namespaces (and the
        veth)."""
        try:
            self.stop(list(self.procs), timeout=10.0)
        finally:
            for ns in (self.a, self.b):
                pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
                for pid in pids.stdout.split():
                    try:
                        os.kill(int(pid), signal.SIGKILL)
                    except (ProcessLookupError, ValueError):
                        pass
                subprocess.run(["ip", "netns", "del", ns], capture_output=True)


@pytest.fixture
def hosts(tmp_path):
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    h = Hosts(tmp_path)
    try:
        yield h
    finally:
        h.close()
    assert not any(ns in subprocess.run(["ip", "netns", "list"], capture_output=True,
                                        text=True).stdout for ns in (h.a, h.b))  # fmt: skip


def _scenario(tmp: Path) -> tuple[dict, str]:
    cfg = load_scenario(
        None,
        [
            "pacing=realtime",
            f"duration={DURATION}",
            "estimators.kf.enabled=true",
            "estimators.imm_gain.enabled=true",
            f"faults.gain.start={FAULT_T}",
            "faults.gain.value=0.5",
            "seed=3",
        ],
    )
    from hawt_bringup.launch import write_scenario

    return cfg, write_scenario(cfg, str(tmp))


def _clock_count(bag: Path) -> int:
    """/clock messages the recorder wrote so far (metadata.yaml, rewritten every second)."""
    import yaml

    try:
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return 0
    for t in (meta or {}).get("rosbag2_bagfile_information", {}).get("topics_with_message_count",
                                                                      []):  # fmt: skip
        if t["topic_metadata"]["name"] == "/clock":
            return int(t["message_count"])
    return 0


def _wait(cond, timeout: float, what: str, hosts: Hosts) -> None:  # noqa: ANN001
    t0 = time.monotonic()
    while not cond():
        dead = [n for n, p in hosts.procs.items() if p.poll() is not None and n != "plant"]
        if dead:
            raise AssertionError(f"{dead[0]} exited: {hosts.output(dead[0])}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timeout waiting for {what}: plant: {hosts.output('plant')}")
        time.sleep(0.1)


def _diagnostics(data: bytes) -> tuple[int, int, dict[str, str]]:
    """(header stamp [ns], level, key values) of a one-status DiagnosticArray."""
    from diagnostic_msgs.msg import DiagnosticArray
    from hawt_common.messages import stamp_ns
    from rclpy.serialization import deserialize_message

    msg = deserialize_message(data, DiagnosticArray)
    st = msg.status[0]
    level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
    return stamp_ns(msg.header.stamp), level, {kv.key: kv.value for kv in st.values}


def _changes(seq: list) -> list[tuple[float, int, str]]:
    """(t [s], level, fault_type) of each change of an alarm sequence."""
    out = []
    for t, lv, kv in seq:
        if not out or (lv, kv["fault_type"]) != out[-1][1:]:
            out.append((round(t * 1e-9, 1), lv, kv["fault_type"]))
    return out


def test_turbine_and_fdi_in_two_network_namespaces_survive_link_cuts(hosts, tmp_path):
    from hawt_common.scenario_node import ros_args

    from hawt_bringup.launch import expected_subscribers, graph_specs, recorded_topics, sync_names

    cfg, scenario = _scenario(tmp_path)
    specs = {s.name: s for s in graph_specs(cfg)}
    assert set(specs) == {"controller", "fault_injector", "kf_estimator", "imm_gain"}
    expected = expected_subscribers(list(specs.values()), True, cfg)
    bag = tmp_path / "bag"
    a_json, b_json = tmp_path / "probe_a.json", tmp_path / "probe_b.json"

    # host b: the FDI and the recorder (and a probe of when the measurements arrive)
    topics = [f"{n}:{t}:{q}" for n, t, q in recorded_topics(cfg)]
    hosts.node(hosts.b, "recorder", "hawt_bringup.recorder_node",
               ["--bag", str(bag), "--topic", *topics])  # fmt: skip
    for name in ("kf_estimator", "imm_gain"):
        s = specs[name]
        args = ros_args(scenario, NS, {**s.extra, "expected_subscribers": expected})
        hosts.node(hosts.b, name, s.module, [*args, "-r", f"__node:={name}"])
    hosts.start(hosts.b, "probe_b", [str(HERE / "netns_monitor.py"), str(b_json),
                                     f"{NS}/measurements/rotor_speed:joint"])  # fmt: skip
    # host a: the control loop, and a probe of the FDI outputs that come back over the link
    hosts.start(hosts.a, "probe_a", [str(HERE / "netns_monitor.py"), str(a_json),
                                     f"{NS}/fdi/kf/alarm:alarm", f"{NS}/fdi/kf/pitch_gain:float",
                                     f"{NS}/fdi/imm/gain/alarm:alarm"])  # fmt: skip
    for name in ("controller", "fault_injector"):
        args = ros_args(scenario, NS, {"expected_subscribers": expected})
        hosts.node(hosts.a, name, specs[name].module, [*args, "-r", f"__node:={name}"])
    stats = tmp_path / "plant_stats.json"
    plant_args = ros_args(scenario, NS, {"expected_subscribers": expected,
                                          "stats_file": str(stats),
                                          "sync_topics": sync_names(cfg)})  # fmt: skip
    hosts.node(hosts.a, "plant", "hawt_plant_sim.plant_node", plant_args)

    # the plant starts once every subscriber across the link matched; then cut twice
    cuts = []
    for start, length in (CUT1, CUT2):
        _wait(lambda s=start: _clock_count(bag) >= s / TS, 90.0, f"plant time {start} s", hosts)
        hosts.link(False)
        t_down = time.time()
        time.sleep(length)
        hosts.link(True)
        cuts.append((t_down, time.time()))
    hosts.procs["plant"].wait(DURATION + 60.0)
    assert hosts.procs["plant"].returncode == 0, hosts.output("plant")
    time.sleep(3.0)  # the last samples and alarms in flight
    hosts.stop(["controller", "fault_injector", "probe_a"])
    hosts.stop(["kf_estimator", "imm_gain", "probe_b"])
    hosts.stop(["recorder"])
    assert hosts.procs["recorder"].returncode == 0, hosts.output("recorder")
    n = int(round(DURATION / TS))
    plant = json.loads(stats.read_text())
    print(f"plant: {plant}")

    with BagReader(bag) as r:

        def stamps(topic: str) -> np.ndarray:
            return np.array([stamp_ns_of(d) for _, _, _, d in r.messages([NS + topic])])

        def log_times(topic: str) -> np.ndarray:
            return np.array([t for _, _, t, _ in r.messages([NS + topic])])

        rotor = stamps("/measurements/rotor_speed")
        inputs = {t: stamps(t) for t in ("/measurements/tower_acceleration",
                                         "/control/pitch_command")}  # fmt: skip
        kf_gain = log_times("/fdi/kf/pitch_gain")
        alarms = [_diagnostics(d) for _, _, _, d in r.messages([f"{NS}/fdi/kf/alarm"])]
        imm = [_diagnostics(d) for _, _, _, d in r.messages([f"{NS}/fdi/imm/gain/alarm"])]
    k = np.round(rotor * 1e-9 / TS).astype(int)
    assert k[0] == 0 and np.all(np.diff(k) > 0)
    # cut 1, shorter than the lease: nothing lost (every stamp before cut 2, and every estimate)
    before2 = k[k < CUT2[0] / TS]
    assert np.array_equal(before2, np.arange(len(before2))), "samples lost in cut 1"
    assert np.count_nonzero(kf_gain < CUT2[0] * 1e9) >= len(before2) - 1
    # ... none was released incomplete by the estimators' pairers after the start (the burst of
    # one topic can lag another's by the whole cut). At the start the controller can miss the
    # first rotor speeds, its side of the DDS match lagging the plant's (docs/limitations.md:
    # 9 samples, 0.9 s, in 1 of 8 runs): their commands were never published, so every reader
    # lacks the same ones, within START_LOSS s.
    # After cut 2 the participants re-discover each other, and each topic's writer and reader
    # re-match on their own (endpoint discovery, its heartbeats): in one clean-clone run the
    # rotor speeds came back before the other inputs, which lacked stamps from 55.4 s on. So
    # holes are allowed within REMATCH_LOSS s after the rotor speeds' own gap, not elsewhere.
    holes = {t: sorted(set(rotor.tolist()) - set(v.tolist())) for t, v in inputs.items()}
    missing = sorted(set(range(n)) - set(k.tolist()))  # the rotor speeds' stamps lost
    gap_end = (missing[-1] + 1) * TS if missing else CUT2[0]
    late = [
        s * 1e-9
        for v in holes.values()
        for s in v
        if s >= START_LOSS * 1e9 and not CUT2[0] <= s * 1e-9 < gap_end + REMATCH_LOSS
    ]
    assert not late, ("input stamps missing in the bag after the start", late[:5])
    after_gap = [s * 1e-9 - gap_end for v in holes.values() for s in v if s * 1e-9 >= gap_end]
    if after_gap:
        print(f"cut 2: other inputs re-matched {max(after_gap) + TS:.1f} s after the rotor speeds")
    for seq in (alarms, imm):
        c = [kv for t, _, kv in seq if t * 1e-9 < CUT2[0]][-1]
        print({k: c[k] for k in ("released", "released_incomplete", "overflow", "dropped_old")})
        lost = {t: v[:5] for t, v in holes.items() if v}
        assert c["overflow"] == "0" and int(c["released_incomplete"]) <= START_LOSS / TS, (c, lost)
    # ... and the live estimates and alarms are those of an uncut run: replay of the bag's
    # inputs (the same core on the complete streams) gives the same payloads to the bit. (The
    # recorder logs a headerless estimate at the last /clock published before it: those computed
    # from the burst are logged up to the cut's length late, so they are compared as sets.)
    from hawt_analysis.replay import replay

    replay(bag, "kf", cfg, tmp_path / "replayed")
    with BagReader(bag) as live, BagReader(tmp_path / "replayed") as rep:
        topic = f"{NS}/fdi/kf/pitch_gain"
        a = [(t, d) for _, _, t, d in live.messages([topic])][: len(before2)]
        b = [(t, d) for _, _, t, d in rep.messages([topic])][: len(before2)]
        replayed = [_diagnostics(d) for _, _, _, d in rep.messages([f"{NS}/fdi/kf/alarm"])]
    late = [(x[0] - y[0]) * 1e-9 for x, y in zip(sorted(a), b)]
    print(f"cut 1: {sum(d > 0.05 for d in late)} estimates logged late, up to {max(late):.1f} s")
    assert len(a) == len(before2) and sorted(x[1] for x in a) == sorted(y[1] for y in b)
    pre = [(t, lv, kv["fault_type"]) for t, lv, kv in alarms if t * 1e-9 < CUT2[0]]
    ref = [(t, lv, kv["fault_type"]) for t, lv, kv in replayed if t * 1e-9 < CUT2[0]]
    # (the latched alarm topic keeps the last message only: the burst's publishes at 1 Hz of
    # sample time may overwrite each other before the recorder takes them; none before the cut)
    print(f"cut 1: {len(ref) - len(pre)} of {len(ref)} alarm messages overwritten")
    assert set(pre) <= set(ref) and pre[-1] == ref[-1]
    # (after a start-up hole the estimator releases the incomplete samples in one burst when the
    # first command arrives: under a CPU hog, commands from 1.3 s on, so input_invalid at 0 s and
    # OK at 1.3 s were published at once, and the latched topic kept the last. The sequences are
    # compared from the first alarm recorded live on.)
    first = pre[0][0]
    assert first * 1e-9 < START_LOSS, pre[:3]
    in_cut1 = [a for a in ref if first <= a[0] and a[0] * 1e-9 < CUT1[0]]
    assert in_cut1 == [a for a in pre if a[0] * 1e-9 < CUT1[0]], (ref[:3], pre[:3])
    # (the start-up holes above lack their commands: input_invalid within START_LOSS s)
    health = {ft for t, _, ft in pre if t * 1e-9 >= START_LOSS or ft != "input_invalid"}
    assert not health & {"input_gap", "input_invalid", "estimator_reset"}, pre[:5]
    # ... they came late, in a burst after the link was back (probe b's arrival times)
    arrivals = np.array([[w, s] for w, s, _ in json.loads(b_json.read_text())[
        f"{NS}/measurements/rotor_speed"]])  # fmt: skip
    lag = arrivals[:, 0] - arrivals[:, 1] * 1e-9
    lag -= np.percentile(lag, 5)  # relative to the usual transport delay
    in_cut1 = (arrivals[:, 1] * 1e-9 > CUT1[0]) & (arrivals[:, 1] * 1e-9 < CUT1[0] + CUT1[1])
    max_lag = float(lag[in_cut1].max())
    print(f"cut 1: {np.count_nonzero(in_cut1)} samples held, max lag {max_lag:.2f} s")
    assert CUT1[1] - 2.0 <= max_lag <= CUT1[1] + 5.0  # the link really was cut, then delivered
    # cut 2, longer than the lease: one gap in the stamps, counted by the estimators
    lost_s = len(missing) * TS
    print(f"cut 2: {len(missing)} samples lost ({lost_s:.1f} s) from {missing[0] * TS:.1f} s"
          if missing else "cut 2: nothing lost")  # fmt: skip
    assert missing and missing[-1] - missing[0] + 1 == len(missing)  # one gap
    assert CUT2[1] - CUT2[1] / 2 <= lost_s <= CUT2[1] + 15.0
    for name, seq in (("kf", alarms), ("imm_gain", imm)):
        print(f"{name} alarm changes: {_changes(seq)}")
        last = seq[-1][2]
        assert last["input_gaps"] == "1", (name, last)
        # (each reader loses its own samples: its lease expiry and re-discovery differ from
        # the recorder's by up to a discovery period, measured 253-276 samples for 253 lost)
        assert abs(int(last["gap_samples"]) - len(missing)) <= 30, (name, last, len(missing))
        shown = [(t, lv, kv) for t, lv, kv in seq if kv["fault_type"] == "input_gap"]
        assert shown and shown[0][1] == 1, name  # WARN, not silent
        assert float(shown[0][2]["estimate"]) == pytest.approx(lost_s, abs=3.0), name
        assert all(t * 1e-9 >= CUT2[0] for t, _, _ in shown), name  # none in cut 1
        print(f"{name}: input_gap WARN at {shown[0][0] * 1e-9:.1f} s, "
              f"estimate {shown[0][2]['estimate']} s")  # fmt: skip
    # KF: OK again after re-converging, no false alarm (an ERROR) before the fault; then the
    # fault's ERROR. (A detector WARN in between is possible: one clean-clone run showed a
    # pitch_gain WARN 13.6 s after the KF's gap, for 4.1 s, the detectors 30 s into their
    # prior; offline, after 0 of 16 gaps for the KF, 1 of 16 for the gain IMM:
    # docs/across_hosts.md.)
    # (the gap as the KF saw it: its first sample after it, the input_gap WARN; a reader's gap
    # can end seconds after the recorder's)
    seen = next(t * 1e-9 for t, _, kv in alarms if kv["fault_type"] == "input_gap")
    ok_again = [t * 1e-9 for t, lv, _ in alarms if t * 1e-9 > seen and lv == 0]
    reconverge = cfg["guard"]["reconverge_time"]
    assert ok_again and ok_again[0] - seen <= reconverge + 1.5, _changes(alarms)
    before = [lv for t, lv, _ in alarms if ok_again[0] <= t * 1e-9 < FAULT_T]
    assert before and max(before) < 2, _changes(alarms)
    print(f"kf: OK again {ok_again[0] - seen:.1f} s after its gap, "
          f"{ok_again[0] - gap_end:.1f} s after the recorder's")  # fmt: skip
    hit = [t * 1e-9 for t, lv, kv in alarms if lv == 2 and kv["fault_type"] == "pitch_gain"]
    assert hit and FAULT_T <= hit[0] <= FAULT_T + 10.0, _changes(alarms)
    print(f"kf: fault ERROR {hit[0] - FAULT_T:.1f} s after the fault")
    # the alarms and estimates crossed the link back to host a
    back = json.loads(a_json.read_text())
    assert len(back[f"{NS}/fdi/kf/pitch_gain"]) >= n - len(missing) - 50
    levels = [v[0] for _, _, v in back[f"{NS}/fdi/kf/alarm"]]
    assert 1 in levels and levels[-1] == 2  # the gap's WARN and the fault's ERROR
