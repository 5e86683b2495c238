"""Fuzzing bag bytes through BagReader and replay (issue 13, part 7).

Small real bags (hawt_bag's writer with zstd, lz4 and no compression, and one written by the
``mcap`` library) are truncated, bit- and byte-flipped, their records duplicated, dropped or given
absurd lengths and opcodes, their chunks' contents rewritten (with a valid CRC), their
metadata.yaml replaced, and the CDR payloads of the three input topics mangled. Properties:

- :class:`BagReader` (message and column paths) reads the data or raises :class:`BagError` whose
  message says what was expected and what was found; never another exception, never a hang (a
  watchdog fails a case that takes over ``CASE_SECONDS``);
- a single flipped bit or byte never yields a message that is not in the original bag: every
  message lies inside a CRC-checked chunk (a wrong summary is caught by the footer's CRC);
- :func:`replay` finishes or raises :class:`ReplayError`, and writes only finite outputs.

``make test`` runs 25 cases per test (profile "ci"), ``make fuzz`` 2500 (profile "fuzz").
"""

from __future__ import annotations

import struct
from collections import Counter

import pytest
import yaml
from fuzz_bags import (
    BASES,
    FUZZ,
    MESSAGES,
    META_TEXT,
    ORIGINAL,
    TMP,
    bag_dir,
    byte_mutations,
    check_file,
    chunk_mutations,
    clear_error,
    mutate,
    mutate_chunk,
    payload_bag,
    payload_mutations,
    read_all,
)
from hypothesis import example, given
from hypothesis import strategies as st

from hawt_bag import BagError, BagReader, BagWarning, cdr

pytestmark = pytest.mark.fuzz


@FUZZ
@given(byte_mutations())
@example(("zstd", "truncate", 8))  # only the magic
@example(("zstd", "truncate", len(BASES["zstd"]) - 1))  # the footer's magic cut
@example(("None", "drop", 0))  # finding 1: summary offsets shifted (the summary CRC catches it)
@example(("zstd", "dup", 3, 5))  # finding 1: a record duplicated before the summary
@example(("mcap_lib", "bit", 8695, 0))  # finding 2: the compression name flipped ('{std')
def test_fuzz_file_bytes(case):
    check_file(*mutate(case))


@FUZZ
@given(chunk_mutations())
@example(("lz4", 0, "flip", (20, 3), False))  # finding 2: "chunk CRC mismatch" said no more
@example(("lz4", 0, "bytes", (507, b"\x80"), False))  # finding 4: a log time >= 2**63
@example(("None", 0, "bytes", (507, b"\x80"), False))  # finding 4 (numpy path: wrapped < 0)
@example(("None", 0, "bytes", (504, b"\x01"), False))  # finding 5: outside the chunk's range
def test_fuzz_chunks(case):
    check_file(*mutate_chunk(case))


# --- metadata.yaml ------------------------------------------------------------------------------

META = yaml.safe_load(META_TEXT)
INFO = META["rosbag2_bagfile_information"]
YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),  # fmt: skip
    max_leaves=8,
)


def _with_path(doc, path: list, value, delete: bool):
    """``doc`` with the entry at ``path`` replaced by ``value`` (or deleted)."""
    import copy

    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


def _paths(node, prefix=()) -> list[list]:
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(
        node, list) else []  # fmt: skip
    for k, v in items:
        out.append([*prefix, k])
        out.extend(_paths(v, (*prefix, k)))
    return out


META_PATHS = _paths(META)


@st.composite
def metadata_texts(draw) -> bytes:
    kind = draw(st.sampled_from(["garbage", "yaml", "field", "text"]))
    if kind == "garbage":
        return draw(st.binary(max_size=200))
    if kind == "text":
        return draw(st.text(max_size=200)).encode()
    if kind == "yaml":
        return yaml.safe_dump(draw(YAML_VALUES)).encode()
    path = draw(st.sampled_from(META_PATHS))
    delete = draw(st.booleans())
    doc = _with_path(META, path, None if delete else draw(YAML_VALUES), delete)
    return yaml.safe_dump(doc, sort_keys=False).encode()


@FUZZ
@given(metadata_texts())
@example(b"\xff\xfe\x00garbage")
@example(b"rosbag2_bagfile_information: {relative_file_paths: 5}")
@example(b"rosbag2_bagfile_information: {starting_time: 2020-99-99}")
@example(b"rosbag2_bagfile_information: {topics_with_message_count: [{a: 1}]}")
def test_fuzz_metadata(meta):
    try:
        msgs, _ = read_all(bag_dir(meta))
    except BagError as exc:
        clear_error(exc)
        return
    assert Counter(msgs) == ORIGINAL  # the MCAP file is sound: metadata.yaml only adds counts


# --- CDR payloads of the input topics through BagReader and replay -----------------------------

DECODERS = {
    "sensor_msgs/msg/JointState": (cdr.decode_joint_state, cdr.joint_state_spans),
    "sensor_msgs/msg/Imu": (cdr.decode_imu, cdr.imu_doubles_offset),
}


@FUZZ
@given(payload_mutations())
@example(((1, "bytes", (24, b"\xff")),))  # finding 2: "string at offset 24 is not UTF-8"
def test_fuzz_input_payloads(case):
    """The reader returns the mangled payloads as written; the CDR decoders decode them or raise
    CdrError with a clear message."""
    d, msgs = payload_bag(case)
    got, _ = read_all(d)  # a BagError fails the test: the MCAP structure is sound
    assert Counter(got) == Counter((n, t, data) for n, _typ, t, data in msgs)
    for i, _kind, _args in case:
        _name, typ, _t, data = msgs[i]
        for decode in DECODERS[typ]:
            try:
                decode(data)
            except cdr.CdrError as exc:
                clear_error(exc)


# --- regressions beyond the pinned examples -----------------------------------------------------


def test_summary_crc_mismatch_reads_every_chunk_by_a_scan():
    """Finding 1: a flipped chunk time in the summary was trusted (the footer's CRC was not
    checked); now the reader warns and scans the chunks, and reads every message."""
    buf = bytearray(BASES["zstd"])
    (summary_start,) = struct.unpack_from("<Q", buf, len(buf) - 37 + 9)
    at = buf.index(bytes([0x08]), summary_start)  # the first chunk index record: its start time
    buf[at + 9 + 7] ^= 0x40
    path = TMP / "summary_crc.mcap"
    path.write_bytes(bytes(buf))
    with pytest.warns(BagWarning, match="summary CRC expected"), BagReader(path) as r:
        assert not r.complete
        got = [(topic, t, data) for topic, _typ, t, data in r.messages()]
    assert got == [(topic, t, data) for topic, _typ, t, data in MESSAGES]


def test_zstd_frame_claiming_gigabytes_is_not_allocated():
    """Finding 6: a zstd frame (and chunk) claiming 4 GiB made the reader allocate them up
    front (ZstdDecompressor.decompress); now it decompresses a piece at a time."""
    import tracemalloc

    import zstandard

    frame = bytearray(zstandard.ZstdCompressor(write_content_size=True).compress(bytes(10**5)))
    assert frame[4] >> 6 == 2  # a 4-byte content size at offset 5 (single segment)
    struct.pack_into("<I", frame, 5, 0xFFFFFFF0)
    body = struct.pack("<QQQI", 0, 0, 0xFFFFFFF0, 1) + struct.pack("<I", 4) + b"zstd"
    body += struct.pack("<Q", len(frame)) + bytes(frame)
    from hawt_bag.chunks import chunk_records

    tracemalloc.start()
    try:
        with pytest.raises(BagError, match="expected zstd-compressed records, found"):
            chunk_records(body)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20, f"{peak / 2**30:.1f} GiB allocated"
