"""``hawt bench scada``: many turbines' FDI topics through one bridge (bench/results/scada.json).

Publisher processes (:mod:`bench_scada_publisher`, 50 turbines each) publish, for each of
``turbines`` namespaces, the rotor speed, the KF's wind, sigma and its standard deviation, and
the KF alarm at ``rate`` Hz (the alarm on the latched topic, its level flipping once per
``change_period`` s, turbines staggered). The bridge runs in its own process
(``python -m hawt_scada.node``, discovery of the namespaces), so that its CPU share and memory
are its own. An asyncua client (this process) subscribes to every turbine's ``Level``. Each
alarm is stamped with the publisher's ``CLOCK_MONOTONIC`` at its publication (one host, one
clock) and the publishers list every level change they published; each change is matched to its
first data-change notification (same turbine and level, the latest change at or before the
notification's source timestamp), the latency being the notification's arrival minus the
change's publication, and unmatched changes are counted as missed. Chattering suppression is
off for the run (the changes are deliberate).
"""

from __future__ import annotations

import asyncio
import bisect
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
import traceback
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from hawt_scada.users import hash_password

PER_PUBLISHER = 50  # turbines per publisher process
PUBLISHER = Path(__file__).with_name("bench_scada_publisher.py")  # run as a script
EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _proc_cpu_s(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _proc_rss_mib(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return math.nan


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def _progress(text: str) -> None:
    print(f"hawt bench scada: {text}", file=sys.stderr, flush=True)


class _Latencies:
    """The asyncua subscription handler: (turbine, source timestamp [µs], arrival [s]) of every
    Level notification; matched to the published changes after the run."""

    def __init__(self) -> None:
        self.window = (math.inf, math.inf)  # monotonic [s]: changes published inside count
        self.by_node: dict[Any, str] = {}
        self.seen: list[tuple[str, float, int, float]] = []  # turbine, stamp, level, arrival

    def status_change_notification(self, status: Any) -> None:
        _progress(f"subscription status {status}")

    def datachange_notification(self, node: Any, val: int, data: Any) -> None:
        now = time.monotonic()
        src = data.monitored_item.Value.SourceTimestamp
        if src is None:
            return
        if src.tzinfo is None:
            src = src.replace(tzinfo=UTC)
        name = self.by_node.get(node.nodeid)
        if name is not None:
            self.seen.append((name, (src - EPOCH).total_seconds(), int(val), now))

    def match(self, changes: list[tuple[str, int, int]]) -> tuple[list[float], int]:
        """Latencies [s] of the published changes (turbine, stamp [ns], level) inside the
        window, and how many never reached the client. A notification belongs to the turbine's
        latest change at or before its source timestamp (the bridge may show a change with the
        stamp of a later repeat): the latency runs from that change's publication to the
        first notification of it."""
        by_turbine: dict[str, list[tuple[float, int]]] = {}
        for name, ns, level in sorted(changes, key=lambda c: c[1]):
            by_turbine.setdefault(name, []).append((ns / 1e9, level))
        first: dict[tuple[str, int], float] = {}
        for name, stamp, level, arrival in self.seen:
            times = [t for t, _ in by_turbine.get(name, [])]
            i = bisect.bisect_right(times, stamp + 1e-6) - 1
            if i >= 0 and by_turbine[name][i][1] == level:
                first.setdefault((name, i), arrival)
        out, missed = [], 0
        for name, items in by_turbine.items():
            for i, (t, _level) in enumerate(items):
                if self.window[0] <= t < self.window[1]:
                    if (name, i) in first:
                        out.append(first[(name, i)] - t)
                    else:
                        missed += 1
        return out, missed


def _start(
    work: Path, port: int, turbines: int, rate: float, duration: float, change_period: float
) -> tuple[subprocess.Popen, list[subprocess.Popen], list[Any]]:
    """Start the bridge and the publisher processes (their logs in ``work``)."""
    (work / "users.yaml").write_text(yaml.safe_dump(
        {"users": [{"name": "bench", "password": hash_password("bench"), "role": "viewer"}]}
    ))  # fmt: skip
    scenario = work / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"scada": {
        "endpoint": f"opc.tcp://127.0.0.1:{port}/hawt", "security": ["none"],
        "users": str(work / "users.yaml"), "certificate_dir": str(work / "pki"),
        "state_file": None, "chatter_max_changes": 1000, "discovery_period": 0.5,
    }}))  # fmt: skip
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    logs = [(work / "bridge.log").open("wb")]  # files: an unread pipe would block a process
    bridge = subprocess.Popen(
        [sys.executable, "-m", "hawt_scada.node", "--scenario", str(scenario)],
        env=env, stdout=logs[0], stderr=subprocess.STDOUT,
    )  # fmt: skip
    publishers = []
    budget = 240.0 + duration  # discovery, connection and the run
    for first in range(1, turbines + 1, PER_PUBLISHER):
        count = min(PER_PUBLISHER, turbines + 1 - first)
        logs.append((work / f"publisher{first}.log").open("wb"))
        publishers.append(subprocess.Popen(
            [sys.executable, str(PUBLISHER), "--first", str(first),
             "--count", str(count), "--total", str(turbines), "--rate", str(rate),
             "--change-period", str(change_period), "--duration", str(budget),
             "--changes", str(work / f"changes{first}.txt")],
            env=env, stdout=logs[-1], stderr=subprocess.STDOUT,
        ))  # fmt: skip
    return bridge, publishers, logs


async def _connect(port: int, bridge: subprocess.Popen, t_end: float) -> Any:
    """A client session with the bridge, retried until ``t_end`` or the bridge's exit."""
    from asyncua import Client

    # a 10 s liveness probe (asyncua: 1 s), so that a stall shows in the latencies instead of
    # ending the session
    c = Client(f"opc.tcp://127.0.0.1:{port}/hawt", timeout=30, watchdog_intervall=10.0)
    c.set_user("bench")
    c.set_password("bench")
    while True:
        try:
            await c.connect()
            return c
        except (TimeoutError, OSError, ConnectionError):
            if time.monotonic() > t_end or bridge.poll() is not None:
                raise
            await asyncio.sleep(1.0)


async def _levels(c: Any, idx: int, names: list[str], h: _Latencies, t_end: float) -> list[Any]:
    """The kf alarm Level node of every turbine, once the bridge has it (until ``t_end``)."""
    plant = await c.nodes.objects.get_child([f"{idx}:WindPowerPlant"])
    pending = set(names)
    nodes = []
    while pending and time.monotonic() < t_end:
        for n in sorted(pending):
            try:
                lv = await plant.get_child([f"{idx}:{n}", f"{idx}:WALM", f"{idx}:kf",
                                            f"{idx}:Level"])  # fmt: skip
            except Exception:  # noqa: BLE001 - not bridged yet
                continue
            h.by_node[lv.nodeid] = n
            nodes.append(lv)
            pending.discard(n)
        await asyncio.sleep(0.5)
    return nodes


async def _client_side(
    port: int,
    bridge: subprocess.Popen,
    publishers: list[subprocess.Popen],
    names: list[str],
    h: _Latencies,
    duration: float,
) -> dict[str, float]:
    """Subscribe to every turbine's level, measure ``duration`` s; the client-side figures."""
    t_start = time.monotonic()
    t_end = t_start + 180
    c = await _connect(port, bridge, t_end)
    try:
        idx = await c.get_namespace_index("urn:hawt:fdi")
        sub = await c.create_subscription(10, h)
        nodes = await _levels(c, idx, names, h, t_end)
        discovered_s = time.monotonic() - t_start
        _progress(f"{len(nodes)} turbines bridged after {discovered_s:.1f} s")
        for j in range(0, len(nodes), 20):
            await sub.subscribe_data_change(nodes[j : j + 20])
        _progress("subscribed")
        await asyncio.sleep(3.0)  # steady state
        pids = [bridge.pid] + [p.pid for p in publishers]
        cpu0, w0 = [_proc_cpu_s(p) for p in pids], time.monotonic()
        h.window = (w0, w0 + duration)
        await asyncio.sleep(duration)
        cpu1, w1 = [_proc_cpu_s(p) for p in pids], time.monotonic()
        await asyncio.sleep(2.0)  # the last changes' notifications
        share = [100 * (b - a) / (w1 - w0) for a, b in zip(cpu0, cpu1, strict=True)]
        return {
            "bridged": float(len(nodes)),
            "discovered_s": discovered_s,
            "cpu_percent": share[0],
            "publishers_cpu_percent": sum(share[1:]),
            "rss_mib": _proc_rss_mib(bridge.pid),
            "alive": float(all(p.poll() is None for p in publishers)),
        }
    finally:
        await c.disconnect()


def _figures(
    turbines: int, rate: float, duration: float, publishers: int, res: dict[str, float],
    latencies: list[float], missed: int,
) -> dict[str, Any]:  # fmt: skip
    """The results of one run."""
    lat = np.array(latencies) * 1e3
    return {
        "turbines": turbines,
        "rate_hz": rate,
        "topics_per_turbine": 5,
        "messages_per_s": turbines * 5 * rate,
        "publisher_processes": publishers,
        "publishers_kept_up": bool(res["alive"]),
        "duration_s": duration,
        "turbines_bridged": int(res["bridged"]),
        "discovery_s": res["discovered_s"],
        "level_changes_measured": int(lat.size),
        "level_changes_published": int(lat.size) + missed,
        "level_changes_missed": missed,
        "latency_p50_ms": float(np.percentile(lat, 50)) if lat.size else None,
        "latency_p99_ms": float(np.percentile(lat, 99)) if lat.size else None,
        "latency_max_ms": float(lat.max()) if lat.size else None,
        "bridge_cpu_percent_of_one_core": res["cpu_percent"],
        "publishers_cpu_percent_of_one_core": res["publishers_cpu_percent"],
        "bridge_rss_mib": res["rss_mib"],
        "note": "ROS alarm publication (its stamp, CLOCK_MONOTONIC) -> OPC UA data-change "
        "notification (publishing interval 10 ms), one host; bridge, publishers and client in "
        "their own processes",
    }


def bench_scada(
    turbines: int = 100, rate: float = 10.0, duration: float = 30.0, change_period: float = 2.0
) -> dict[str, Any]:
    """Run the benchmark; the figures as a dict (latencies in ms, CPU in % of one core)."""
    port = _free_port()
    work = Path(tempfile.mkdtemp(prefix="hawt-bench-scada-"))
    bridge, publishers, logs = _start(work, port, turbines, rate, duration, change_period)
    names = [f"wt{i:03d}" for i in range(1, turbines + 1)]
    h = _Latencies()
    error = None
    try:
        res = asyncio.run(_client_side(port, bridge, publishers, names, h, duration))
    except (TimeoutError, OSError, ConnectionError) as exc:  # the bridge did not keep up
        error = f"{type(exc).__name__}: {exc}" or type(exc).__name__
        traceback.print_exc()
    finally:
        for proc in [*publishers, bridge]:
            _stop(proc)
        for log in logs:
            log.close()
    if error is not None:
        return {"turbines": turbines, "rate_hz": rate, "messages_per_s": turbines * 5 * rate,
                "error": f"the client's session did not survive ({error})"}  # fmt: skip
    changes = []  # every level change published: (turbine, stamp [ns], level)
    for f in work.glob("changes*.txt"):
        for line in f.read_text(encoding="utf-8").splitlines():
            name, ns, level = line.split()
            changes.append((name, int(ns), int(level)))
    latencies, missed = h.match(changes)
    return _figures(turbines, rate, duration, len(publishers), res, latencies, missed)


def bench_all(sizes: tuple[int, ...] = (10, 30, 100), duration: float = 30.0) -> dict[str, Any]:
    """The benchmark at each farm size (``turbines_<n>``), with the host's 1-min load average
    before and after each run (the machine is shared)."""
    out: dict[str, Any] = {}
    for n in sizes:
        before = os.getloadavg()[0]
        res = bench_scada(n, duration=duration)
        res["load_average_1min"] = [round(before, 2), round(os.getloadavg()[0], 2)]
        out[f"turbines_{n}"] = res
    return out


def main(argv: list[str] | None = None) -> int:
    """``python bench/bench_scada.py [TURBINES] [DURATION]``: one run, its figures printed."""
    import json

    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 100
    d = float(argv[1]) if len(argv) > 1 else 30.0
    print(json.dumps(bench_scada(n, duration=d), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
