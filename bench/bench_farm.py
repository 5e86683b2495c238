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
LADDERS = {  # N tried per variant (layout, executor of the node processes) until a trial fails
    ("per_node", "single"): (1, 2, 3, 4, 6, 8),
    ("shared_fdi", "single"): (2, 3, 4, 6, 8, 12, 16, 24),
    ("shared", "single"): (2, 4, 6, 8, 12, 16, 24, 32, 50, 75, 100),
    ("shared", "events"): (4, 6, 8, 12, 16, 24, 32, 50, 75, 100),  # HAWT_EXECUTOR=events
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
        self.timeline: list[tuple[float, dict[str, float]]] = []  # (wall s, CPU s per kind)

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
        self.timeline.append((time.time(), self.per_kind()))

    def per_kind(self) -> dict[str, float]:
        """CPU seconds so far per process kind."""
        out: dict[str, float] = {}
        for kind, cpu in self.cpu.values():
            out[kind] = out.get(kind, 0.0) + cpu
        return out

    def rates(self, t0: float, t1: float) -> dict[str, float]:
        """CPU share [of one core] per kind between the samples nearest inside [t0, t1]."""
        inside = [(t, c) for t, c in self.timeline if t0 <= t <= t1]
        if len(inside) < 2:
            return {}
        (ta, a), (tb, b) = inside[0], inside[-1]
        return {k: (b.get(k, 0.0) - a.get(k, 0.0)) / (tb - ta) for k in b}

    def totals(self) -> dict[str, Any]:
        """CPU seconds per kind, total CPU seconds and summed peak memory [MiB]."""
        per_kind = self.per_kind()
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
    from bench_live import spin_until_set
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

    seen: list[float] = []  # wall times of the first and the latest rotor speed

    def on_measure(ns: str, msg: JointState, info: dict[str, Any]) -> None:
        got["measure"][(ns, stamp_ns(msg.header.stamp))] = int(info["source_timestamp"])
        seen[1:] = [time.time()] if seen else []
        if not seen:
            seen.append(time.time())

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
        spin_until_set(ex, node, stop)
    finally:
        rclpy.shutdown(context=ctx)
        meas = got["measure"]
        lat = [(recv - meas[key]) / 1e6 for name in ALARMS for key, recv in got[name].items()
               if key in meas]  # fmt: skip
        with open(out_file, "w") as fh:
            json.dump({"latency_ms": lat, "loop": seen}, fh)


# -- one trial and the search -----------------------------------------------------------------
def _trial_scenario(n: int, layout: str, duration: float) -> tuple[dict[str, Any], list[str]]:
    """The scenario of a trial (on a domain of its own) and the namespaces the probe watches."""
    from hawt_bringup.farm_config import farm_namespaces
    from hawt_common.config import load_scenario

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
    return cfg, probed


def _read_probe(lat_file: str) -> dict[str, Any]:
    """The probe's latencies and loop times (none if it wrote nothing)."""
    try:
        with open(lat_file) as fh:
            probe_out = json.load(fh)
        os.unlink(lat_file)
    except OSError:
        probe_out = {"latency_ms": [], "loop": []}
    return probe_out


def _trial_result(
    out: dict[str, Any], cfg: dict[str, Any], res: Any, error: str, probe_out: dict[str, Any],
    sampler: ProcessSampler, probed: list[str],
) -> dict[str, Any]:  # fmt: skip
    """``out`` (turbines, layout, executor, duration_s, wall_s) with the trial's measures."""
    n, duration = out["turbines"], out["duration_s"]
    lat = np.array(probe_out["latency_ms"])
    loop = probe_out["loop"]  # the wall time of the loop, as the probe saw the measurements
    rates = sampler.rates(loop[0] + 2.0, loop[-1] - 1.0) if len(loop) == 2 else {}
    steps = int(round(duration / cfg["sample_time"]))
    if res is not None:
        out.update(steps=res.steps, missed_steps=res.missed, loop_wall_s=round(res.loop_wall_s, 2))
    else:
        out.update(steps=0, missed_steps=None, error=error)
    out["latency_samples"] = int(lat.size)
    out["probed_turbines"] = len(probed)
    for q in (50, 99):
        out[f"alarm_latency_p{q}_ms"] = round(float(np.percentile(lat, q)), 2) if lat.size else None
    out.update(sampler.totals())  # (these include start-up and shutdown)
    # the loop's steady CPU, % of one core, per kind and per turbine
    out["loop_cpu_percent_per_kind"] = {k: round(100 * v, 1) for k, v in sorted(rates.items())}
    out["cpu_share_per_turbine"] = round(sum(rates.values()) / n, 4) if rates else None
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


def trial(
    n: int, layout: str, duration: float = 30.0, profile_dir: str = "", executor: str = "single"
) -> dict[str, Any]:
    """Run N turbines in ``layout`` in real time for ``duration`` s, the node processes on
    ``executor`` ('single' or 'events': ``HAWT_EXECUTOR``); the measures and a verdict."""
    from hawt_bringup.farm import launch_farm

    cfg, probed = _trial_scenario(n, layout, duration)
    mp = multiprocessing.get_context("spawn")
    stop = mp.Event()
    lat_file = tempfile.mktemp(prefix="hawt-bench-farm-", suffix=".json")
    probe = mp.Process(target=_probe, args=(probed, stop, lat_file), daemon=True)
    probe.start()
    time.sleep(3.0)  # the probe's imports and discovery
    sampler = ProcessSampler(exclude={probe.pid or 0})
    if profile_dir:
        os.environ["HAWT_PROFILE"] = profile_dir
    os.environ["HAWT_EXECUTOR"] = executor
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
        os.environ.pop("HAWT_EXECUTOR", None)
        wall = time.monotonic() - t0
        sampler.stop.set()
        sampler.join()
        time.sleep(0.5)
        stop.set()
        probe.join(timeout=30)
    out: dict[str, Any] = {"turbines": n, "layout": layout, "executor": executor}
    out.update(duration_s=duration, wall_s=round(wall, 1))
    return _trial_result(out, cfg, res, error, _read_probe(lat_file), sampler, probed)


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


def bench_farm(duration: float = 30.0) -> dict[str, Any]:
    """Per variant of :data:`LADDERS`, trials up its ladder until one fails; the largest N in
    real time per variant, and the profile of the shared KF process at the largest shared N."""
    out: dict[str, Any] = {"target_turbines": 100, "target_p99_ms": TARGET_P99_MS, "layouts": {}}
    for (layout, executor), ladder in LADDERS.items():
        trials, best = [], 0
        for n in ladder:
            t = trial(n, layout, duration, executor=executor)
            print(
                f"farm {layout}/{executor} N={n}: realtime={t['realtime']} "
                f"missed={t['missed_steps']} p99={t['alarm_latency_p99_ms']} ms "
                f"cpu/turbine={t['cpu_share_per_turbine']} load={t['load_average'][0]:.1f}",
                flush=True,
            )
            trials.append(t)
            if not t["realtime"]:
                break
            best = n
        key = layout if executor == "single" else f"{layout}+{executor}"
        out["layouts"][key] = {"max_realtime_turbines": best, "trials": trials}
    out["max_realtime_turbines"] = max(v["max_realtime_turbines"] for v in out["layouts"].values())
    best_shared = out["layouts"]["shared"]["max_realtime_turbines"]
    if best_shared:
        with tempfile.TemporaryDirectory(prefix="hawt-prof-") as prof:
            t = trial(best_shared, "shared", duration, profile_dir=prof)
            out["profile"] = {"trial": t, **profile_summary(prof)}
    return out
