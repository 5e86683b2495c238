"""Bag writer/reader (rosbag2 Jazzy MCAP) and the struct-based CDR codecs."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from hawt_bag.definitions import typestore as _typestore

from hawt_bag import (
    BagError,
    BagReader,
    BagWarning,
    BagWriter,
    cdr,
    offered_qos_profiles,
    offered_qos_yaml,
)

JS = "sensor_msgs/msg/JointState"
IMU = "sensor_msgs/msg/Imu"
F64 = "std_msgs/msg/Float64"
FMA = "std_msgs/msg/Float64MultiArray"
CLOCK = "rosgraph_msgs/msg/Clock"
DIAG = "diagnostic_msgs/msg/DiagnosticArray"

TOPICS = [
    ("/clock", CLOCK, "clock"),
    ("/wt01/measurements/rotor_speed", JS, "stream"),
    ("/wt01/measurements/tower_acceleration", IMU, "stream"),
    ("/wt01/truth/wind_speed", F64, "stream"),
    ("/wt01/fdi/kf/state", FMA, "stream"),
    ("/wt01/fdi/alarm", F64, "state"),
]
T0 = 1_000_000_000
DT = 10_000_000


def _write_bag(path: Path, n: int, compression="zstd", chunk_size=4096) -> None:
    with BagWriter(path, compression=compression, chunk_size=chunk_size) as w:
        for name, msgtype, qos in TOPICS:
            w.add_topic(name, msgtype, qos)
        for k in range(n):
            t = T0 + k * DT
            w.write("/clock", t, cdr.encode_clock(t))
            w.write(
                "/wt01/measurements/rotor_speed",
                t,
                cdr.encode_joint_state(t, "", ["rotor"], (), (1.0 + k,), ()),
            )
            w.write(
                "/wt01/measurements/tower_acceleration",
                t,
                cdr.encode_imu(t, "tower_top", (0.1 * k, 0.2, 0.0)),
            )
            w.write("/wt01/truth/wind_speed", t, cdr.encode_float64(8.0 + k))
            w.write(
                "/wt01/fdi/kf/state",
                t,
                cdr.encode_float64_multi_array([k, 2.0, 3.0], [("state", 3, 3)]),
            )
            w.write("/wt01/fdi/alarm", t, cdr.encode_float64(float(k % 2)))


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bags") / "run1"
    _write_bag(path, 500)
    return path


N = 500


def test_metadata_v9(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["ros_distro"] == "jazzy"
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""
    assert meta["relative_file_paths"] == ["run1_0.mcap"]
    assert meta["message_count"] == N * len(TOPICS)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == T0
    assert meta["duration"]["nanoseconds"] == (N - 1) * DT
    assert meta["files"][0]["path"] == "run1_0.mcap" and meta["files"][0][
        "message_count"
    ] == N * len(TOPICS)
    assert "custom_data" in meta
    by_name = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(by_name) == {t[0] for t in TOPICS}
    for name, msgtype, qos in TOPICS:
        tm = by_name[name]["topic_metadata"]
        assert by_name[name]["message_count"] == N
        assert tm["type"] == msgtype and tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"] == _typestore().hash_rihs01(msgtype)
        assert tm["offered_qos_profiles"] == offered_qos_profiles(qos)
    latched = by_name["/wt01/fdi/alarm"]["topic_metadata"]["offered_qos_profiles"][0]
    assert (
        latched["durability"] == "transient_local"
        and latched["history"] == "keep_last"
        and latched["depth"] == 1
    )
    assert latched["reliability"] == "reliable"
    assert (
        by_name["/clock"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "volatile"
    )


def test_qos_yaml_string_for_latched_topic():
    text = offered_qos_yaml("state")
    assert (
        "durability: transient_local" in text
        and "history: keep_last" in text
        and "depth: 1" in text
    )
    assert yaml.safe_load(text) == offered_qos_profiles("state")
    with pytest.raises(BagError, match="unknown QoS class"):
        offered_qos_profiles("fast")


def test_anyreader_roundtrip(bag):
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {c.topic: c.msgtype for c in reader.connections} == {t[0]: t[1] for t in TOPICS}
        assert (
            conns["/wt01/fdi/alarm"].ext.offered_qos_profiles[0].durability.name
            == "TRANSIENT_LOCAL"
        )
        assert all(c.msgcount == N for c in reader.connections)
        last: dict[str, int] = {}
        count: dict[str, int] = {}
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            assert t >= last.get(conn.topic, 0)
            k = count.get(conn.topic, 0)
            assert t == T0 + k * DT  # one message per step, no gaps
            if conn.topic == "/clock":
                assert msg.clock.sec * 10**9 + msg.clock.nanosec == t
            elif conn.topic == "/wt01/measurements/rotor_speed":
                assert list(msg.name) == ["rotor"] and msg.velocity[0] == 1.0 + k
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
            elif conn.topic == "/wt01/fdi/kf/state":
                assert msg.layout.dim[0].label == "state" and list(msg.data) == [k, 2.0, 3.0]
            last[conn.topic] = t
            count[conn.topic] = k + 1
        assert count == {t[0]: N for t in TOPICS}


def test_mcap_reader_roundtrip_and_chunk_compression(bag):
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader

    with open(bag / "run1_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == N * len(TOPICS)
        assert len(summary.chunk_indexes) > 1
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        js_schema = next(s for s in summary.schemas.values() if s.name == JS)
        assert b"MSG: std_msgs/Header" in js_schema.data
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert "offered_qos_profiles" in ch.metadata and ch.metadata[
                "topic_type_hash"
            ].startswith("RIHS01_")
        alarm = next(ch for ch in summary.channels.values() if ch.topic == "/wt01/fdi/alarm")
        assert (
            yaml.safe_load(alarm.metadata["offered_qos_profiles"])[0]["durability"]
            == "transient_local"
        )
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        assert len(times) == N * len(TOPICS) and times == sorted(times)
        meta = list(reader.iter_metadata())
        assert meta[0].name == "rosbag2" and "serialized_metadata" in meta[0].metadata
    with open(bag / "run1_0.mcap", "rb") as fh:  # every record and CRC, incl. footer and summary
        records = list(StreamReader(fh, validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"


def test_bag_reader_roundtrip(bag):
    with BagReader(bag) as r:
        assert r.complete and not r.warnings
        assert r.topics() == {t[0]: t[1] for t in TOPICS}
        assert r.counts() == {t[0]: N for t in TOPICS}
        assert r.qos("/wt01/fdi/alarm")[0]["durability"] == "transient_local"
        msgs = list(r.messages())
        assert len(msgs) == N * len(TOPICS)
        times = [m[2] for m in msgs]
        assert times == sorted(times)
        js = [m for m in msgs if m[0] == "/wt01/measurements/rotor_speed"]
        assert [cdr.decode_joint_state(m[3])[3] for m in js[:3]] == [(1.0,), (2.0,), (3.0,)]
        assert all(cdr.stamp_ns_of(m[3]) == m[2] for m in js)
        only = list(r.messages(topics=["/clock"]))
        assert [cdr.decode_clock(m[3]) for m in only] == [T0 + k * DT for k in range(N)]
        with pytest.raises(BagError, match="expected topics /nope"):
            list(r.messages(topics=["/nope"]))
        with pytest.raises(BagError, match="expected topic /nope"):
            r.qos("/nope")


def test_uncompressed_and_lz4(tmp_path):
    for comp in (None, "lz4"):
        path = tmp_path / f"b_{comp}"
        _write_bag(path, 50, compression=comp)
        with BagReader(path) as r:
            assert len(list(r.messages())) == 50 * len(TOPICS)
    with pytest.raises(BagError, match="unsupported compression"):
        BagWriter(tmp_path / "bad", compression="gzip")


def test_out_of_order_writes_are_read_in_time_order(tmp_path):
    path = tmp_path / "ooo"
    with BagWriter(path, chunk_size=200) as w:
        w.add_topic("/a", F64, "stream")
        for t in [5, 1, 9, 3, 7, 2, 8, 4, 6, 0] * 3:
            w.write("/a", t, cdr.encode_float64(t))
    with BagReader(path) as r:
        assert [m[2] for m in r.messages()] == sorted([5, 1, 9, 3, 7, 2, 8, 4, 6, 0] * 3)


def test_writer_errors(tmp_path):
    with BagWriter(tmp_path / "w") as w:
        w.add_topic("/a", F64, "stream")
        with pytest.raises(BagError, match="unknown topic"):
            w.write("/b", 1, b"")
        with pytest.raises(BagError, match="unknown message type"):
            w.add_topic("/c", "nope_msgs/msg/Nope", "stream")
        with pytest.raises(BagError, match="second type"):
            w.add_topic("/a", JS, "stream")
    with pytest.raises(BagError, match="expected a new or empty directory"):
        BagWriter(tmp_path / "w")


def test_writer_closes_on_exception(tmp_path):
    path = tmp_path / "exc"
    with pytest.raises(RuntimeError), BagWriter(path) as w:
        w.add_topic("/a", F64, "stream")
        w.write("/a", 1, cdr.encode_float64(1.0))
        raise RuntimeError("boom")
    with BagReader(path) as r:
        assert r.complete and len(list(r.messages())) == 1


def test_missing_dir_and_not_a_bag(tmp_path):
    with pytest.raises(BagError, match="found nothing at that path"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="expected an .mcap file"):
        BagReader(tmp_path / "empty")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x.mcap").write_bytes(b"hello world, not mcap")
    with pytest.raises(BagError, match="expected the MCAP magic"):
        BagReader(tmp_path / "junk")


def _killed_copy(bag: Path, dst: Path, keep_fraction: float) -> Path:
    """A bag as a killed recorder leaves it: no metadata.yaml, the MCAP file cut short."""
    dst.mkdir()
    data = (bag / "run1_0.mcap").read_bytes()
    (dst / "run1_0.mcap").write_bytes(data[: int(len(data) * keep_fraction)])
    return dst


def test_truncated_bag_reads_complete_chunks(bag, tmp_path):
    cut = _killed_copy(bag, tmp_path / "cut", 0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with BagReader(cut) as r:
            assert not r.complete
            assert r.topics() == {t[0]: t[1] for t in TOPICS}
            msgs = list(r.messages())
    assert any(issubclass(w.category, BagWarning) for w in caught)
    assert any("metadata.yaml missing" in str(w.message) for w in caught)
    assert 0 < len(msgs) < N * len(TOPICS)
    # the complete chunks give a gap-free prefix of every topic
    per_topic: dict[str, list[int]] = {}
    for topic, _, t, _ in msgs:
        per_topic.setdefault(topic, []).append(t)
    for times in per_topic.values():
        assert times == [T0 + k * DT for k in range(len(times))]
    # the chunks are still readable by the mcap library without a summary (non-seeking)
    from mcap.stream_reader import StreamReader

    n = 0
    with open(cut / "run1_0.mcap", "rb") as fh, pytest.raises(Exception):  # noqa: B017 - the library's EndOfFile
        for rec in StreamReader(fh).records:
            n += type(rec).__name__ == "Message"
    assert n == len(msgs)


def test_footer_only_missing(bag, tmp_path):
    """metadata.yaml present but the summary cut off."""
    cut = tmp_path / "cut2"
    shutil.copytree(bag, cut)
    data = (cut / "run1_0.mcap").read_bytes()
    (cut / "run1_0.mcap").write_bytes(data[:-50])
    with pytest.warns(BagWarning, match="no footer"), BagReader(cut) as r:
        assert len(list(r.messages())) == N * len(TOPICS)


def test_truncated_header_only(tmp_path):
    (tmp_path / "h").mkdir()
    (tmp_path / "h" / "h_0.mcap").write_bytes(b"\x89MCAP0\r\n\x01")
    with pytest.warns(BagWarning), BagReader(tmp_path / "h") as r:
        assert r.topics() == {} and list(r.messages()) == []


def test_corrupt_chunk(bag, tmp_path):
    cut = tmp_path / "corrupt"
    cut.mkdir()
    data = bytearray((bag / "run1_0.mcap").read_bytes())
    data[len(data) // 3 : len(data) // 3 + 64] = b"\xff" * 64
    (cut / "run1_0.mcap").write_bytes(bytes(data[: len(data) // 2]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            with BagReader(cut) as r:
                msgs = list(r.messages())
            assert len(msgs) < N * len(TOPICS)
        except (
            BagError
        ) as exc:  # a clear error is acceptable too, never a traceback of another type
            assert str(exc)


def test_bad_metadata_yaml(bag, tmp_path):
    cp = tmp_path / "meta"
    shutil.copytree(bag, cp)
    (cp / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed")
    with pytest.warns(BagWarning, match="not valid YAML"), BagReader(cp) as r:
        assert (
            r.qos("/wt01/fdi/alarm")[0]["durability"] == "transient_local"
        )  # from the channel metadata
    (cp / "metadata.yaml").write_text(
        yaml.safe_dump({"rosbag2_bagfile_information": {"storage_identifier": "sqlite3"}})
    )
    with pytest.raises(BagError, match="expected storage_identifier 'mcap'"):
        BagReader(cp)


def test_bench_small():
    import lab_paths  # noqa: F401  (bench/ on sys.path)
    from bench_bag import bench_bag

    out = bench_bag(2000)
    assert out["bag_write_msgs_per_s"] > 0 and out["bag_read_msgs_per_s"] > 0


def test_known_message_definitions_equal_the_typestore():
    from hawt_bag.definitions import KNOWN_DEFINITIONS as _KNOWN_DEFINITIONS

    store = _typestore()
    for msgtype, (text, rihs) in _KNOWN_DEFINITIONS.items():
        assert (text, rihs) == (
            store.generate_msgdef(msgtype, ros_version=2)[0],
            store.hash_rihs01(msgtype),
        ), msgtype


def test_group_writer_and_write_many_equal_single_writes(tmp_path):
    """Same bytes (records, chunk splits, indexes) as one ``write`` per message."""
    names = ["/a", "/b", "/c"]

    def payload(k, j):
        return cdr.encode_float64_multi_array([float(k)] * (1 + (k + j) % 3), [("x", 1, 1)])

    def make(path, how):
        with BagWriter(path, chunk_size=700) as w:
            for n in names:
                w.add_topic(n, FMA, "stream")
            group = w.group_writer(names[:2])
            for k in range(300):
                t = T0 + (k // 2) * DT
                if how == "single":
                    w.write("/a", t, payload(k, 0))
                    w.write("/b", t, payload(k, 1))
                else:
                    group(t, [payload(k, 0), payload(k, 1)])
                if k % 7 == 0 and how == "single":
                    w.write("/c", t, payload(k, 2))
                elif k % 7 == 0:
                    w.write_many("/c", [t], [payload(k, 2)])
        return (path / f"{path.name}_0.mcap").read_bytes()

    a, b = make(tmp_path / "x1", "single"), make(tmp_path / "x2", "group")
    assert a.replace(b"x1_0.mcap", b"x2_0.mcap") == b
    with BagWriter(tmp_path / "y") as w:
        w.add_topic("/a", F64)
        with pytest.raises(BagError, match="expected 1 payloads"):
            w.group_writer(["/a"])(0, [])
        with pytest.raises(BagError, match="unknown topic"):
            w.group_writer(["/nope"])
        with pytest.raises(BagError, match="log time >= 0"):
            w.group_writer(["/a"])(-1, [cdr.encode_float64(1.0)])


def test_indexed_read_equals_full_scan(bag):
    """Reading a subset of topics through the message indexes gives what a scan of every record
    gives."""
    wanted = ["/wt01/measurements/rotor_speed", "/wt01/fdi/kf/state"]
    with BagReader(bag) as r:
        assert all(ck.index_offsets for ck in r._chunks)
        fast = list(r.messages(wanted))
        for ck in r._chunks:
            ck.index_offsets = {}
        slow = list(r.messages(wanted))
    assert fast == slow and len(fast) == 2 * N
    assert [m[2] for m in fast] == sorted(m[2] for m in fast)


def test_bad_message_index_falls_back_to_scan(bag, tmp_path):
    bad = tmp_path / "badidx"
    shutil.copytree(bag, bad)
    f = bad / "run1_0.mcap"
    with BagReader(bag) as r:
        ref = list(r.messages(["/wt01/truth/wind_speed"]))
        ck = r._chunks[1]
        off = ck.index_offsets[4]  # /wt01/truth/wind_speed
    data = bytearray(f.read_bytes())
    data[off + 15 + 8 : off + 15 + 16] = (10**9).to_bytes(
        8, "little"
    )  # first entry's offset: beyond the chunk
    f.write_bytes(bytes(data))
    with BagReader(bad) as r:
        assert list(r.messages(["/wt01/truth/wind_speed"])) == ref


@pytest.mark.parametrize("chunk_size", [1, 97, 700, 5000, 10**6])
def test_write_rows_equals_group_writes(tmp_path, chunk_size):
    """write_rows gives the same file as a group write per row plus the inserted records, for chunk
    limits that fall inside rows, on row ends and never, with non-monotonic log times."""
    rng = np.random.default_rng(chunk_size)
    n_rows = 400
    times = T0 + DT * np.arange(n_rows, dtype=np.int64)
    times[[5, 6]] = times[[6, 5]]  # out of order rows
    cols = [rng.integers(0, 256, (n_rows, size), dtype=np.uint8) for size in (12, 28, 3)]
    inserts = [
        (i, [("/c", bytes(rng.integers(0, 256, 1 + i % 50, dtype=np.uint8))), ("/d", b"xy")])
        for i in (0, 7, 8, 150, n_rows - 1)
    ]
    names = ["/a", "/b", "/e"]

    def make(path, how):
        with BagWriter(path, chunk_size=chunk_size) as w:
            for n in ["/a", "/b", "/c", "/d", "/e"]:
                w.add_topic(n, F64)
            w.write(
                "/a", T0, b"\x00" * 12
            )  # a record before: the rows continue its chunk and sequence
            if how == "rows":
                w.write_rows(
                    names, times[:100], [c[:100] for c in cols], [x for x in inserts if x[0] < 100]
                )
                w.write_rows(
                    names,
                    times[100:],
                    [c[100:] for c in cols],
                    [(i - 100, r) for i, r in inserts if i >= 100],
                )
            else:
                group, extra = w.group_writer(names), w.group_writer(["/c", "/d"])
                ins = dict(inserts)
                for i in range(n_rows):
                    group(int(times[i]), [c[i].tobytes() for c in cols])
                    if i in ins:
                        extra(int(times[i]), [d for _, d in ins[i]])
        return (path / f"{path.name}_0.mcap").read_bytes()

    a, b = make(tmp_path / "x1", "groups"), make(tmp_path / "x2", "rows")
    assert a.replace(b"x1_0.mcap", b"x2_0.mcap") == b
    with BagReader(tmp_path / "x2") as r:
        got = [(t, topic) for topic, _, t, _ in r.messages(["/a"])]
    assert len(got) == n_rows + 1


def test_write_rows_errors(tmp_path):
    with BagWriter(tmp_path / "y") as w:
        w.add_topic("/a", F64)
        w.add_topic("/b", F64)
        col = np.zeros((2, 12), np.uint8)
        with pytest.raises(BagError, match="expected 1 payload columns"):
            w.write_rows(["/a"], [0, 1], [])
        with pytest.raises(BagError, match=r"expected a \(2, size\) uint8 array"):
            w.write_rows(["/a"], [0, 1], [col.astype(float)])
        with pytest.raises(BagError, match="log time >= 0"):
            w.write_rows(["/a"], [0, -1], [col])
        with pytest.raises(BagError, match="insert rows increasing"):
            w.write_rows(["/a"], [0, 1], [col], [(1, [("/b", b"")]), (0, [("/b", b"")])])
        with pytest.raises(BagError, match="a topic of the rows"):
            w.write_rows(["/a"], [0, 1], [col], [(1, [("/a", b"")])])
        w.write_rows(["/a"], [0, 1], [col], [(1, [("/b", b"")])])
        with pytest.raises(BagError, match="unknown topic"):
            w.write_rows(["/nope"], [0, 1], [col])
    with BagReader(tmp_path / "y") as r:
        assert r.counts() == {"/a": 2, "/b": 1}  # the refused calls wrote nothing


def _columns_as_messages(reader, topics):
    """column_batches' output, back in message order: (log time, topic, data)."""
    out = []
    for cols, order in reader.column_batches(topics):
        flat = [
            (int(t), topics[c], d)
            for c, (times, datas) in enumerate(cols)
            for t, d in zip(times.tolist(), datas)
        ]
        assert len(flat) == len(order)
        out += [flat[k] for k in order.tolist()]
    return out


def test_column_batches_equal_message_batches(bag, tmp_path):
    """Same messages in the same order as message_batches: through sound indexes (numpy path),
    without indexes, with a corrupt index, and for overlapping out-of-order chunks."""
    wanted = ["/wt01/truth/wind_speed", "/wt01/measurements/rotor_speed", "/wt01/fdi/kf/state"]

    def ref(r, topics):
        return [(t, topic, d) for topic, _typ, t, d in r.messages(topics)]

    with BagReader(bag) as r:
        fast = _columns_as_messages(r, wanted)
        assert fast == ref(r, wanted) and len(fast) > 2 * N
        for ck in r._chunks:
            ck.index_offsets = {}
        assert _columns_as_messages(r, wanted) == fast
    bad = tmp_path / "badidx"
    shutil.copytree(bag, bad)
    with BagReader(bag) as r:
        off = r._chunks[1].index_offsets[4]
    data = bytearray((bad / "run1_0.mcap").read_bytes())
    data[off + 15 + 8 : off + 15 + 16] = (10**9).to_bytes(8, "little")
    (bad / "run1_0.mcap").write_bytes(bytes(data))
    with BagReader(bad) as r:
        assert _columns_as_messages(r, wanted) == fast
    ooo = tmp_path / "ooo"
    with BagWriter(ooo, chunk_size=200) as w:
        w.add_topic("/a", F64, "stream")
        w.add_topic("/b", F64, "stream")
        for k, t in enumerate([5, 1, 9, 3, 7, 2, 8, 4, 6, 0] * 3):
            w.write("/a" if k % 3 else "/b", t, cdr.encode_float64(k))
    with BagReader(ooo) as r:
        assert _columns_as_messages(r, ["/b", "/a"]) == ref(r, ["/b", "/a"])
        with pytest.raises(BagError, match="expected topics /nope"):
            list(r.column_batches(["/nope"]))


# -- split bags and recovery of a killed writer (issue 13) -----------------------------------
def _killed_writer(path: Path, n: int, torn: bool = True) -> int:
    """Write ``n`` steps of F64 and JointState like a recorder, flush, then 'die' (no close):
    with ``torn``, half a chunk more is left at the end of the file. Returns the messages
    flushed (complete chunks)."""
    w = BagWriter(path, chunk_size=2048)
    w.add_topic("/wt01/truth/wind_speed", F64, "stream")
    w.add_topic("/wt01/measurements/rotor_speed", JS, "stream")
    for k in range(n):
        t = T0 + k * DT
        w.write("/wt01/truth/wind_speed", t, cdr.encode_float64(8.0 + k))
        w.write(
            "/wt01/measurements/rotor_speed",
            t,
            cdr.encode_joint_state(t, "", ["rotor"], (), (1.0,), ()),
        )
    w.flush()
    flushed = 2 * n
    if torn:
        for k in range(n, n + 20):
            w.write("/wt01/truth/wind_speed", T0 + k * DT, cdr.encode_float64(0.0))
        w._fh.write(b"\x06" + bytes(40))  # a chunk record torn by the kill
    w._fh.flush()
    w._fh.close()  # the process is gone: no summary, no footer
    return flushed


def _rosbags_count(path: Path) -> int:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        return sum(1 for _ in r.messages())


def test_metadata_is_written_early_and_on_flush(tmp_path):
    path = tmp_path / "b"
    w = BagWriter(path)
    assert (path / "metadata.yaml").exists()  # a writer killed at once still leaves one
    w.add_topic("/wt01/truth/wind_speed", F64, "stream")
    w.write("/wt01/truth/wind_speed", T0, cdr.encode_float64(1.0))
    w.flush()
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 1 and info["relative_file_paths"] == ["b_0.mcap"]
    w.close()


def test_recover_a_killed_writers_bag_for_rosbags(tmp_path):
    from hawt_bag.recover import recover_bag
    from rosbags.highlevel import AnyReaderError

    path = tmp_path / "killed"
    flushed = _killed_writer(path, 300)
    with pytest.raises(
        AnyReaderError, match="magic"
    ):  # what a user of rosbags sees before the recovery
        _rosbags_count(path)
    assert recover_bag(path) == ["killed_0.mcap"]
    assert recover_bag(path) == []  # idempotent
    assert _rosbags_count(path) == flushed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)
        with BagReader(path) as r:
            assert r.complete
            assert r.counts() == {
                "/wt01/truth/wind_speed": 300,
                "/wt01/measurements/rotor_speed": 300,
            }
            times = [t for _, _, t, _ in r.messages(["/wt01/truth/wind_speed"])]
    assert times == [T0 + k * DT for k in range(300)]


def test_resumed_writer_continues_into_the_next_file(tmp_path):
    path = tmp_path / "split"
    flushed = _killed_writer(path, 200)
    with BagWriter(path, resume=True, chunk_size=2048) as w:  # the restarted recorder
        assert w.file_name == "split_1.mcap"
        w.add_topic("/wt01/truth/wind_speed", F64, "stream")
        w.add_topic("/clock", CLOCK, "clock")
        for k in range(250, 400):
            t = T0 + k * DT
            w.write("/wt01/truth/wind_speed", t, cdr.encode_float64(8.0 + k))
            w.write("/clock", t, cdr.encode_clock(t))
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["split_0.mcap", "split_1.mcap"]
    assert [f["message_count"] for f in info["files"]] == [flushed, 300]
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    assert counts == {
        "/wt01/truth/wind_speed": 350,
        "/wt01/measurements/rotor_speed": 200,
        "/clock": 150,
    }
    assert info["message_count"] == flushed + 300
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    assert info["duration"]["nanoseconds"] == 399 * DT
    assert _rosbags_count(path) == flushed + 300
    with BagReader(path) as r:
        assert r.complete  # the recovered file has a summary and a footer
        assert set(r.topics()) == set(counts)
        wind = [(t, cdr.decode_float64(d)) for _, _, t, d in r.messages(["/wt01/truth/wind_speed"])]
        all_times = [t for _, _, t, _ in r.messages()]
        cols = list(r.column_batches(["/wt01/truth/wind_speed", "/clock"]))
    ks = list(range(200)) + list(range(250, 400))
    assert wind == [(T0 + k * DT, 8.0 + k) for k in ks]
    assert all_times == sorted(all_times) and len(all_times) == flushed + 300
    assert sum(len(c[0][0][0]) for c in cols) == 350 and sum(len(c[0][1][0]) for c in cols) == 150


def test_resume_of_a_new_directory_is_a_new_bag(tmp_path):
    with BagWriter(tmp_path / "fresh", resume=True) as w:
        assert w.file_name == "fresh_0.mcap"
    with pytest.raises(BagError, match="expected a new or empty directory"):
        BagWriter(tmp_path / "fresh")  # without resume an existing bag is refused


def test_recover_refuses_a_directory_without_mcap(tmp_path):
    from hawt_bag.recover import recover_bag

    (tmp_path / "x").mkdir()
    with pytest.raises(BagError, match="expected .mcap files to recover"):
        recover_bag(tmp_path / "x")
