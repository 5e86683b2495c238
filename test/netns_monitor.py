"""A probe node for test_netns: records when each message of some topics arrives (wall clock).

``python netns_monitor.py OUT.json TOPIC:KIND ...`` with KIND ``joint`` (a stream JointState:
its stamp), ``alarm`` (a latched DiagnosticArray: stamp, level, fault_type) or ``float`` (a
stream Float64: its value). On SIGTERM or SIGINT it writes ``{topic: [[wall_s, stamp_ns,
value], ...]}`` to OUT.json and exits 0.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from typing import Any


def main(argv: list[str]) -> int:
    """Subscribe, spin until a stop signal, write the arrivals."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from hawt_common.messages import stamp_ns
    from hawt_common.qos import profile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    out, specs = argv[0], [a.rsplit(":", 1) for a in argv[1:]]
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(1))
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("netns_monitor")
    got: dict[str, list[list[Any]]] = {topic: [] for topic, _ in specs}

    def joint(topic: str):  # noqa: ANN202
        return lambda m: got[topic].append([time.time(), stamp_ns(m.header.stamp), None])

    def alarm(topic: str):  # noqa: ANN202
        def cb(m: DiagnosticArray) -> None:
            st = m.status[0]
            kv = {k.key: k.value for k in st.values}
            level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
            row = [time.time(), stamp_ns(m.header.stamp), [level, kv.get("fault_type")]]
            got[topic].append(row)

        return cb

    def flt(topic: str):  # noqa: ANN202
        return lambda m: got[topic].append([time.time(), None, m.data])

    kinds = {"joint": (JointState, "stream", joint), "alarm": (DiagnosticArray, "state", alarm),
             "float": (Float64, "stream", flt)}  # fmt: skip
    for topic, kind in specs:
        msgtype, qos, make = kinds[kind]
        node.create_subscription(msgtype, topic, make(topic), profile(qos))
    print("hawt: node ready", file=sys.stderr, flush=True)
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
    with open(out, "w") as fh:
        json.dump(got, fh)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
