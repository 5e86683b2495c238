"""``hawt bench farm``: the largest farm that runs in real time on this machine, per layout.

A trial launches N turbines (``hawt launch --turbines N``, real-time pacing, the KF and both IMM
banks, one recorder for the farm) in one of the layouts of ``farm.layout`` and passes when:

- every step ran (the clock master published all of them, at 10 Hz: its loop took no more than
  2 % longer than the scenario);
- no plant missed a step (a pitch command late for its tick);
- the p99 latency from a measurement to the alarm of its sample is at most 50 ms.

Latency: a probe node (own process context, in a thread) subscribes to the rotor speed and the
three alarms of up to :data:`PROBED` turbines spread over the farm; an alarm (published on every
change and once per second of sample time) is matched to the rotor speed with the same stamp,
latency = its reception time minus that message's DDS source timestamp (one machine clock).

CPU and memory: every descendant process is sampled from ``/proc`` twice a second; the CPU time
per process kind over the trial and the peak resident memory are summed. With
``HAWT_PROFILE=DIR`` a node process writes its cProfile to DIR (:mod:`hawt_common.runtime`):
the bench profiles the shared KF process of the largest passing shared trial, and reports the
share of its time spent in the estimator core versus in rclpy.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import pstats
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

PROBED = 10  # turbines whose latency is probed (spread over the farm)
TARGET_P99_MS = 50.0
LADDERS = {  # N tried per layout, in order, until a trial fails
    "per_node": (1, 2, 3, 4, 6, 8),
    "shared_fdi": (2, 4, 6, 8, 12, 16, 24),
    "shared": (4, 8, 12, 16, 24, 32, 50, 75, 100),
}
ALARMS = ("fdi/kf/alarm", "fdi/imm/gain/alarm", "fdi/imm/delay/alarm")
CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")


# -- CPU and memory of the launcher's descendants -------------------------------------------
def _kind(cmdline: list[str]) -> str:
    """The node kind of a process from its command line ('kf_node', 'imm_node:gain', ...)."""
    module = cmdline[cmdline.index("-m") + 1] if "-m" in cmdline else Path(cmdline[0]).name
    if module == "hawt_bringup.child":  # the supervisor's wrapper: the node module follows
        module = cmdline[cmdline.index("-m") + 2]
    kind = module.rpartition(".")[2]
    for a in cmdline:
        if a.startswith("kind:="):
            kind += ":" + a.partition(":=")[2]
    return kind


class ProcessSampler(threading.Thread):
    """Samples the CPU time and resident memory of every descendant of this process."""

    def __init__(self, period_s: float = 0.5, exclude: set[int] | None = None) -> None:
        super().__init__(daemon=True)
        self.period_s = period_s
        self.exclude = exclude or set()
        self.stop = threading.Event()
        self.cpu: dict[int, tuple[str, float]] = {}  # pid -> (kind, CPU s)
        self.rss: dict[int, int] = {}  # pid -> peak resident bytes

    def run(self) -> None:
        """Sample until stopped."""
        while not self.stop.wait(self.period_s):
            self.sample()

    def sample(self) -> None:
        """One pass over /proc."""
        parents: dict[int, int] = {}
        stats: dict[int, list[str]] = {}
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rpartition(")")[2].split()
            except OSError:
                continue
            parents[int(entry)] = int(fields[1])
            stats[int(entry)] = fields
        me = os.getpid()
        for pid, fields in stats.items():
            p, depth = parents.get(pid), 0
            while p not in (None, 0, 1, me) and depth < 20:
                p, depth = parents.get(p), depth + 1
            if p != me or pid in self.exclude:
                continue
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as fh:
                    cmd = [a.decode(errors="replace") for a in fh.read().split(b"\0") if a]
            except OSError:
                continue
            cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime
            kind = self.cpu[pid][0] if pid in self.cpu else (_kind(cmd) if cmd else "?")
            self.cpu[pid] = (kind, cpu)  # (an exiting process has no command line any more)
            self.rss[pid] = max(self.rss.get(pid, 0), int(fields[21]) * PAGE)

    def totals(self) -> dict[str, Any]:
        """CPU seconds per kind, total CPU seconds and summed peak memory [MiB]."""
        per_kind: dict[str, float] = {}
        for kind, cpu in self.cpu.values():
            per_kind[kind] = per_kind.get(kind, 0.0) + cpu
        return {
            "cpu_s_per_kind": {k: round(v, 2) for k, v in sorted(per_kind.items())},
            "cpu_s": round(sum(per_kind.values()), 2),
            "rss_mib": round(sum(self.rss.values()) / 2**20, 1),
            "processes": len(self.cpu),
        }


# -- latency probe ----------------------------------------------------------------------------
def _probe(namespaces: list[str], stop: Any, out_file: str) -> None:
    """A process that spins a probe node until ``stop`` is set, then writes to ``out_file`` the
    latencies [ms] of every alarm matched to its sample's rotor speed (its own process, so that
    the launcher and the sampler do not delay its callbacks)."""
    import json

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from hawt_common.messages import stamp_ns
    from hawt_common.qos import no_event_handlers, profile
    from hawt_common.runtime import init_context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from hawt_common import topics as T

    got: dict[str, dict[tuple[str, int], int]] = {"measure": {}, **{a: {} for a in ALARMS}}
    ctx = init_context()
    node = rclpy.create_node("farm_latency_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def on_measure(ns: str, msg: JointState, info: dict[str, Any]) -> None:
        got["measure"][(ns, stamp_ns(msg.header.stamp))] = int(info["source_timestamp"])

    def on_alarm(ns: str, name: str, msg: DiagnosticArray) -> None:
        got[name].setdefault((ns, stamp_ns(msg.header.stamp)), time.time_ns())

    for ns in namespaces:
        node.create_subscription(
            JointState,
            T.resolve(ns, T.ROTOR_SPEED),
            lambda m, i, ns=ns: on_measure(ns, m, i),
            profile("stream"),
            **no_event_handlers("subscription"),
        )
        for name in ALARMS:
            node.create_subscription(
                DiagnosticArray,
                f"{ns}/{name}",
                lambda m, ns=ns, name=name: on_alarm(ns, name, m),
                profile("state"),
                **no_event_handlers("subscription"),
            )
    try:
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
        meas = got["measure"]
        lat = [(recv - meas[key]) / 1e6 for name in ALARMS for key, recv in got[name].items()
               if key in meas]  # fmt: skip
        with open(out_file, "w") as fh:
            json.dump(lat, fh)


# -- one trial and the search -----------------------------------------------------------------
def trial(n: int, layout: str, duration: float = 30.0, profile_dir: str = "") -> dict[str, Any]:
    """Run N turbines in ``layout`` in real time for ``duration`` s; the measures and a verdict."""
    from hawt_common.config import farm_namespaces, load_scenario

    from hawt_bringup.farm import launch_farm

    # a domain of its own, localhost discovery: no other graph on this machine joins the trial
    domain = 200 + os.getpid() % 30
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    sets = [f"duration={duration}", "pacing=realtime", f"farm.turbines={n}"]
    sets.append(f"ros.domain_id={domain}")
    sets += [f"farm.layout={layout}", "farm.overrides=null"]
    sets += [f"estimators.{k}.enabled=true" for k in ("kf", "imm_gain", "imm_delay")]
    cfg = load_scenario(None, sets)
    spaces = farm_namespaces(cfg)
    m = min(PROBED, n)
    probed = [spaces[round(j * (n - 1) / max(m - 1, 1))] for j in range(m)]  # spread over the farm
    mp = multiprocessing.get_context("spawn")
    stop = mp.Event()
    lat_file = tempfile.mktemp(prefix="hawt-bench-farm-", suffix=".json")
    probe = mp.Process(target=_probe, args=(probed, stop, lat_file), daemon=True)
    probe.start()
    time.sleep(3.0)  # the probe's imports and discovery
    sampler = ProcessSampler(exclude={probe.pid or 0})
    if profile_dir:
        os.environ["HAWT_PROFILE"] = profile_dir
    sampler.start()
    t0 = time.monotonic()
    error = ""
    try:
        with tempfile.TemporaryDirectory(prefix="hawt-bench-farm-") as tmp:
            res = launch_farm(cfg, record=Path(tmp) / "bag")
    except Exception as exc:  # noqa: BLE001 - a failed trial is a result
        res, error = None, str(exc)[:500]
    finally:
        os.environ.pop("HAWT_PROFILE", None)
        wall = time.monotonic() - t0
        sampler.stop.set()
        sampler.join()
        time.sleep(0.5)
        stop.set()
        probe.join(timeout=30)
    try:
        with open(lat_file) as fh:
            lat = np.array(json.load(fh))
        os.unlink(lat_file)
    except OSError:
        lat = np.array([])
    steps = int(round(duration / cfg["sample_time"]))
    out: dict[str, Any] = {"turbines": n, "layout": layout, "duration_s": duration}
    out["wall_s"] = round(wall, 1)
    if res is not None:
        out.update(steps=res.steps, missed_steps=res.missed, loop_wall_s=round(res.loop_wall_s, 2))
    else:
        out.update(steps=0, missed_steps=None, error=error)
    out["latency_samples"] = int(lat.size)
    out["probed_turbines"] = len(probed)
    for q in (50, 99):
        out[f"alarm_latency_p{q}_ms"] = round(float(np.percentile(lat, q)), 2) if lat.size else None
    out.update(sampler.totals())
    out["cpu_share_per_turbine"] = round(out["cpu_s"] / wall / n, 4)  # of one core
    out["rss_mib_per_turbine"] = round(out["rss_mib"] / n, 1)
    out["load_average"] = os.getloadavg()
    paced = res is not None and res.loop_wall_s <= 1.02 * (steps - 1) * cfg["sample_time"] + 0.2
    out["realtime"] = bool(
        res is not None
        and res.steps == steps
        and res.missed == 0
        and paced
        and lat.size > 0
        and out["alarm_latency_p99_ms"] <= TARGET_P99_MS
    )
    return out


def profile_summary(profile_dir: str, kind: str = "kf_node") -> dict[str, Any]:
    """Share of the profiled ``kind`` process's time in the estimator core and in rclpy."""
    files = [p for p in Path(profile_dir).glob(f"*{kind}*.prof")]
    if not files:
        return {}
    st = pstats.Stats(str(files[0]))
    stats: dict = st.stats  # type: ignore[attr-defined]
    total = st.total_tt  # type: ignore[attr-defined]
    waiting = core = publish = take = 0.0
    for (path, _line, func), (_cc, _nc, tt, ct, _callers) in stats.items():
        if func.endswith("_rclpy_pybind11.wait>"):
            waiting += tt  # blocked in rcl_wait: idle
        elif func == "step" and path.endswith("estimator.py"):
            core = max(core, ct)  # the estimator core, sample by sample
        elif func == "publish" and path.endswith("publisher.py"):
            publish += ct
        elif "take_message" in func:
            take += tt  # deserialisation of the inputs
    busy = max(total - waiting, 1e-9)
    return {
        "process": kind,
        "busy_s": round(busy, 2),
        "idle_s": round(waiting, 2),
        "estimator_core_share": round(core / busy, 3),
        "rclpy_publish_share": round(publish / busy, 3),
        "rclpy_take_share": round(take / busy, 3),
        "executor_and_other_share": round(1 - (core + publish + take) / busy, 3),
    }


def bench_farm(duration: float = 30.0, layouts: tuple[str, ...] = tuple(LADDERS)) -> dict[str, Any]:
    """Per layout, trials up its ladder until one fails; ``max_realtime_turbines`` per layout."""
    out: dict[str, Any] = {"target_turbines": 100, "target_p99_ms": TARGET_P99_MS, "layouts": {}}
    for layout in layouts:
        trials, best = [], 0
        for n in LADDERS[layout]:
            t = trial(n, layout, duration)
            print(
                f"farm {layout} N={n}: realtime={t['realtime']} missed={t['missed_steps']} "
                f"p99={t['alarm_latency_p99_ms']} ms cpu/turbine={t['cpu_share_per_turbine']}",
                flush=True,
            )
            trials.append(t)
            if not t["realtime"]:
                break
            best = n
        out["layouts"][layout] = {"max_realtime_turbines": best, "trials": trials}
    out["max_realtime_turbines"] = max(v["max_realtime_turbines"] for v in out["layouts"].values())
    shared = out["layouts"].get("shared")
    if shared and shared["max_realtime_turbines"]:
        with tempfile.TemporaryDirectory(prefix="hawt-prof-") as prof:
            t = trial(shared["max_realtime_turbines"], "shared", duration, profile_dir=prof)
            out["profile"] = {"trial": t, **profile_summary(prof)}
    return out
