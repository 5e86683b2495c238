"""Throughput of the bag writer, reader and CDR codecs (``python bench/bench_bag.py``)."""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

from hawt_bag import BagReader, BagWriter, cdr

JS = "sensor_msgs/msg/JointState"


def _rate(n: int, t0: float) -> float:
    return n / max(time.perf_counter() - t0, 1e-9)


def _bench_mcap_library(
    path: Path, topics: list[tuple[str, str]], payloads: list[tuple], compression: str | None
) -> dict[str, float]:
    """The same messages through the ``mcap`` library's own writer and reader (the alternative)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    from hawt_bag import message_definition

    comp = CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE
    t0 = time.perf_counter()
    with open(path, "wb") as fh:
        w = Writer(fh, compression=comp)
        w.start(profile="ros2", library="bench")
        ids = []
        for name, msgtype in topics:
            sid = w.register_schema(
                name=msgtype, encoding="ros2msg", data=message_definition(msgtype)[0].encode()
            )
            ids.append(w.register_channel(topic=name, message_encoding="cdr", schema_id=sid))
        for t, *datas in payloads:
            for cid, d in zip(ids, datas):
                w.add_message(channel_id=cid, log_time=t, data=d, publish_time=t)
        w.finish()
    out = {"mcap_library_write_msgs_per_s": _rate(3 * len(payloads), t0)}
    t0 = time.perf_counter()
    with open(path, "rb") as fh:
        count = sum(1 for _ in make_reader(fh).iter_messages())
    out["mcap_library_read_msgs_per_s"] = _rate(count, t0)
    return out


_TOPICS = [
    ("/clock", "rosgraph_msgs/msg/Clock"),
    ("/wt01/measurements/rotor_speed", JS),
    ("/wt01/truth/wind_speed", "std_msgs/msg/Float64"),
]


def bench_bag(n: int = 20000, compression: str | None = "zstd") -> dict[str, float]:
    """Messages/s: bag write and read (n samples x 3 topics), cdr.py vs rosbags encode/decode."""
    payloads = []
    for k in range(n):
        t = 1_000_000_000 + k * 10_000_000
        payloads.append(
            (
                t,
                cdr.encode_clock(t),
                cdr.encode_joint_state(t, "", ["rotor"], (), (1.0 + k * 1e-3,), ()),
                cdr.encode_float64(8.0),
            )
        )
    with tempfile.TemporaryDirectory() as tmp:
        out = _bench_write_read(Path(tmp) / "bench", payloads, compression)
        out.update(_bench_mcap_library(Path(tmp) / "lib.mcap", _TOPICS, payloads, compression))
    out.update(_bench_codecs(min(n, 20000)))
    return out


def _bench_write_read(
    bag: Path, payloads: list[tuple], compression: str | None
) -> dict[str, float]:
    out: dict[str, float] = {}
    t0 = time.perf_counter()
    with BagWriter(bag, compression=compression) as w:
        for name, msgtype in _TOPICS:
            w.add_topic(name, msgtype, "stream")
        write = w.write
        a, b, c = (x[0] for x in _TOPICS)
        for t, d1, d2, d3 in payloads:
            write(a, t, d1)
            write(b, t, d2)
            write(c, t, d3)
    out["bag_write_msgs_per_s"] = _rate(3 * len(payloads), t0)
    t0 = time.perf_counter()
    with BagReader(bag) as r:
        count = sum(1 for _ in r.messages())
    out["bag_read_msgs_per_s"] = _rate(count, t0)
    out["bag_bytes"] = float(sum(p.stat().st_size for p in bag.iterdir()))
    return out


def _bench_codecs(m: int) -> dict[str, float]:
    """cdr.py's JointState codecs against rosbags' generic (de)serializer."""
    out: dict[str, float] = {}
    t0 = time.perf_counter()
    for k in range(m):
        data = cdr.encode_joint_state(k, "", ["rotor"], (), (1.0,), ())
    out["cdr_encode_joint_state_per_s"] = _rate(m, t0)
    t0 = time.perf_counter()
    for _ in range(m):
        cdr.decode_joint_state(data)
    out["cdr_decode_joint_state_per_s"] = _rate(m, t0)
    try:
        import numpy as np
        from hawt_bag.definitions import typestore

        store = typestore()
    except ImportError:  # pragma: no cover
        return out
    T = store.types
    msg = T[JS](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=1), frame_id=""
        ),
        name=["rotor"],
        position=np.zeros(0),
        velocity=np.ones(1),
        effort=np.zeros(0),
    )
    t0 = time.perf_counter()
    for _ in range(m):
        raw = store.serialize_cdr(msg, JS)
    out["rosbags_serialize_joint_state_per_s"] = _rate(m, t0)
    t0 = time.perf_counter()
    for _ in range(m):
        store.deserialize_cdr(raw, JS)
    out["rosbags_deserialize_joint_state_per_s"] = _rate(m, t0)
    return out


def main(argv: list[str] | None = None) -> int:
    """Print :func:`bench_bag`'s figures (argument: the number of samples)."""
    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 20000
    print(json.dumps({k: round(v) for k, v in bench_bag(n).items()}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
