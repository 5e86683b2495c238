"""``hawt bench scada``: many turbines' FDI topics through one bridge (bench/results/scada.json).

One process publishes, for each of ``turbines`` namespaces, the rotor speed, the KF's wind,
sigma and its standard deviation, and the KF alarm at ``rate`` Hz (the alarm on the latched
topic, its level changing once per ``change_period`` s, turbines staggered). The bridge runs in
its own process (``python -m hawt_scada.node``, discovery of the namespaces), so that its CPU
share and memory are its own. An asyncua client subscribes to every turbine's ``Level`` and
measures the latency from the ROS publication of a level change to the data-change
notification (wall clock, one host). Chattering suppression is off for the run (the changes are
deliberate).
"""

from __future__ import annotations

import asyncio
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hawt_scada.users import hash_password


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _proc_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def bench_scada(
    turbines: int = 100, rate: float = 10.0, duration: float = 30.0, change_period: float = 2.0
) -> dict[str, Any]:
    """Run the benchmark; the figures as a dict (latencies in ms, CPU in % of one core)."""
    from asyncua import Client
    from diagnostic_msgs.msg import DiagnosticArray
    from hawt_common.messages import diagnostic_array, joint_state
    from hawt_common.qos import profile
    from hawt_common.runtime import init_context, shutdown
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    port = _free_port()
    work = Path(tempfile.mkdtemp(prefix="hawt-bench-scada-"))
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
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    log = (work / "bridge.log").open("wb")  # a file: an unread pipe would block the bridge
    bridge = subprocess.Popen(
        [sys.executable, "-m", "hawt_scada.node", "--scenario", str(scenario)],
        env=env, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    names = [f"wt{i:03d}" for i in range(1, turbines + 1)]
    ctx = init_context()
    ex = SingleThreadedExecutor(context=ctx)
    node = Node("bench_fdi", context=ctx)
    ex.add_node(node)
    pubs = {}
    for n in names:
        pubs[n] = (
            node.create_publisher(JointState, f"/{n}/measurements/rotor_speed", 10),
            [node.create_publisher(Float64, f"/{n}/fdi/kf/{t}", 10)
             for t in ("wind_speed", "pitch_gain", "pitch_gain_std")],
            node.create_publisher(DiagnosticArray, f"/{n}/fdi/kf/alarm", profile("state")),
        )  # fmt: skip
    changes: dict[str, list[tuple[float, int]]] = {n: [] for n in names}
    levels = dict.fromkeys(names, 0)
    latencies: list[float] = []
    lock = threading.Lock()
    stop = threading.Event()
    measuring = threading.Event()
    k = 0
    t_start = time.monotonic()

    def tick() -> None:
        nonlocal k
        k += 1
        stamp = int(k / rate * 1e9)
        for i, n in enumerate(names):
            rot, floats, alarm = pubs[n]
            rot.publish(joint_state(stamp, "rotor", velocity=1.2 + 0.01 * (k % 7)))
            for pub, v in zip(floats, (14.0, 0.99, 0.01)):
                pub.publish(Float64(data=v))
            phase = (k + i * int(rate * change_period) // turbines) % int(rate * change_period)
            if measuring.is_set() and phase == 0:
                levels[n] = 2 - levels[n]  # OK <-> ERROR
                with lock:
                    changes[n].append((time.monotonic(), levels[n]))
            lv = levels[n]
            values = {
                "fault_type": "pitch_gain" if lv else "none",
                "estimate": "0.6",
                "onset_time": "1.000" if lv else "",
                "level": ["OK", "WARN", "ERROR"][lv],
            }
            alarm.publish(diagnostic_array(stamp, f"{n}/kf", lv, "bench", values))

    node.create_timer(1.0 / rate, tick)

    def spin() -> None:
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.01)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()

    class Handler:
        def __init__(self) -> None:
            self.by_node: dict[Any, str] = {}

        def datachange_notification(self, n: Any, val: int, data: Any) -> None:
            now = time.monotonic()
            name = self.by_node.get(n.nodeid)
            if name is None or not measuring.is_set():
                return
            with lock:
                match = [t for t, lv in changes[name] if lv == val]
            if match and now - match[-1] < change_period / 2:
                latencies.append(now - match[-1])

    async def client_side() -> dict[str, float]:
        c = Client(f"opc.tcp://127.0.0.1:{port}/hawt", timeout=30)
        c.set_user("bench")
        c.set_password("bench")
        t_end = time.monotonic() + 180
        while True:
            try:
                await c.connect()
                break
            except (TimeoutError, OSError, ConnectionError):
                if time.monotonic() > t_end or bridge.poll() is not None:
                    raise
                await asyncio.sleep(1.0)
        try:
            idx = await c.get_namespace_index("urn:hawt:fdi")
            h = Handler()
            sub = await c.create_subscription(10, h)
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
            discovered_s = time.monotonic() - t_start
            for j in range(0, len(nodes), 20):
                await sub.subscribe_data_change(nodes[j : j + 20])
            await asyncio.sleep(2.0)
            cpu0, w0 = _proc_cpu_s(bridge.pid), time.monotonic()
            measuring.set()
            await asyncio.sleep(duration)
            measuring.clear()
            cpu1, w1 = _proc_cpu_s(bridge.pid), time.monotonic()
            await asyncio.sleep(1.0)
            return {
                "bridged": float(len(nodes)),
                "discovered_s": discovered_s,
                "cpu_percent": 100 * (cpu1 - cpu0) / (w1 - w0),
                "rss_mib": _proc_rss_mib(bridge.pid),
            }
        finally:
            await c.disconnect()

    error = None
    try:
        res = asyncio.run(client_side())
    except (TimeoutError, OSError, ConnectionError) as exc:  # the bridge did not keep up
        error = f"{type(exc).__name__}: {exc}" or type(exc).__name__
        res = {"bridged": 0.0, "discovered_s": math.nan, "cpu_percent": math.nan,
               "rss_mib": math.nan}  # fmt: skip
    finally:
        stop.set()
        spinner.join(5)
        bridge.terminate()
        try:
            bridge.wait(20)
        except subprocess.TimeoutExpired:
            bridge.kill()
        shutdown(ex, [node], ctx)
        log.close()
    lat = np.array(latencies) * 1e3
    expected = turbines * duration / change_period
    if error is not None:
        return {"turbines": turbines, "rate_hz": rate, "messages_per_s": turbines * 5 * rate,
                "error": f"the client's session did not survive ({error}): the bridge's ROS "
                "side did not keep up"}  # fmt: skip
    return {
        "turbines": turbines,
        "rate_hz": rate,
        "topics_per_turbine": 5,
        "messages_per_s": turbines * 5 * rate,
        "duration_s": duration,
        "turbines_bridged": int(res["bridged"]),
        "discovery_s": res["discovered_s"],
        "level_changes_measured": int(lat.size),
        "level_changes_published": int(expected),
        "latency_p50_ms": float(np.percentile(lat, 50)) if lat.size else None,
        "latency_p99_ms": float(np.percentile(lat, 99)) if lat.size else None,
        "latency_max_ms": float(lat.max()) if lat.size else None,
        "bridge_cpu_percent_of_one_core": res["cpu_percent"],
        "bridge_rss_mib": res["rss_mib"],
        "note": "ROS alarm publication -> OPC UA data-change notification (publishing interval "
        "10 ms), one host; bridge in its own process",
    }
