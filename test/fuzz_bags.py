"""Shared material of the bag fuzz tests (test_fuzz_bag.py, test_fuzz_replay.py): small real
bags, their record layout, mutation strategies (as short tuples, so a failing case prints in a
line) and the checks of the properties."""

from __future__ import annotations

import atexit
import contextlib
import shutil
import signal
import struct
import tempfile
import warnings
import zlib
from collections import Counter
from pathlib import Path

from hawt_bag.cdr import encode_clock, encode_imu, encode_joint_state
from hawt_bag.mcap import OP_CHUNK, OP_FOOTER, REC
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from hawt_bag import BagError, BagReader, BagWarning, BagWriter

NS = "/wt01"
INPUTS = [
    (f"{NS}/measurements/rotor_speed", "sensor_msgs/msg/JointState"),
    (f"{NS}/measurements/tower_acceleration", "sensor_msgs/msg/Imu"),
    (f"{NS}/control/pitch_command", "sensor_msgs/msg/JointState"),
]
INPUT_NAMES = [name for name, _ in INPUTS]
N_SAMPLES = 40
DT_NS = 100_000_000
CASE_SECONDS = 20  # a case that takes longer hangs (a real case takes milliseconds)

FUZZ = settings(suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# every case writes into one directory (tmpfs if there is one: the writer fsyncs)
TMP = Path(tempfile.mkdtemp(prefix="hawt_fuzz_bag_", dir="/dev/shm" if Path("/dev/shm").is_dir()
                             else None))  # fmt: skip
atexit.register(shutil.rmtree, TMP, True)
# replay costs ~50 ms a case: its tests run a fifth of the profile's cases (at least 25)
REPLAY = settings(FUZZ, max_examples=max(25, settings.default.max_examples // 5))


def _payloads(k: int) -> list[bytes]:
    t = k * DT_NS
    return [
        encode_joint_state(t, "", ["rotor"], (), (1.2 + 0.001 * k,), ()),
        encode_imu(t, "tower_top", (0.01 * (k % 7), 0.0, 0.0)),
        encode_joint_state(t, "", ["blade_pitch"], (0.05,), (), ()),
    ]


def _messages() -> list[tuple[str, str, int, bytes]]:
    out = []
    for k in range(N_SAMPLES):
        t = k * DT_NS
        out.append(("/clock", "rosgraph_msgs/msg/Clock", t, encode_clock(t)))
        for (name, typ), data in zip(INPUTS, _payloads(k)):
            out.append((name, typ, t, data))
    return out


MESSAGES = _messages()


def _write_hawt(path: Path, compression: str | None, messages=MESSAGES) -> None:
    with BagWriter(path, compression=compression, chunk_size=700) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", "clock")
        for name, typ in INPUTS:
            w.add_topic(name, typ, "stream")
        for name, _typ, t, data in messages:
            w.write(name, t, data)


def _write_mcap_lib(path: Path) -> None:
    """A bag file written by the ``mcap`` library (zstd chunks, CRCs, full summary)."""
    from hawt_bag.definitions import message_definition
    from mcap.writer import CompressionType, Writer

    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=700, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="mcap fuzz")
        ids = {}
        for name, typ in [("/clock", "rosgraph_msgs/msg/Clock"), *INPUTS]:
            text, rihs = message_definition(typ)
            sid = w.register_schema(typ, "ros2msg", text.encode())
            ids[name] = w.register_channel(name, "cdr", sid, {"topic_type_hash": rihs})
        for seq, (name, _typ, t, data) in enumerate(MESSAGES):
            w.add_message(ids[name], t, data, t, sequence=seq)
        w.finish()


def _bases() -> dict[str, bytes]:
    out = {}
    for comp in ("zstd", "lz4", None):
        d = TMP / f"base_{comp}"
        _write_hawt(d, comp)
        out[str(comp)] = (d / f"{d.name}_0.mcap").read_bytes()
    f = TMP / "base_mcap_lib.mcap"
    _write_mcap_lib(f)
    out["mcap_lib"] = f.read_bytes()
    return out


BASES = _bases()
BASE_NAMES = sorted(BASES)
META_TEXT = (TMP / "base_zstd" / "metadata.yaml").read_text()


def _records(buf: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, total length) of the top-level records of an MCAP file."""
    out, pos = [], 8
    while pos + 9 <= len(buf) - 8:
        op, ln = REC.unpack_from(buf, pos)
        out.append((pos, op, 9 + ln))
        if op == OP_FOOTER:
            break
        pos += 9 + ln
    return out


RECORDS = {name: _records(b) for name, b in BASES.items()}


@contextlib.contextmanager
def watchdog(seconds: int = CASE_SECONDS):
    """Fail (TimeoutError) a case that runs longer than ``seconds``: a hang, not a slow case."""

    def on_alarm(*_args):
        raise TimeoutError(f"case took over {seconds} s: a hang")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def clear_error(exc: BaseException) -> None:
    text = str(exc)
    assert "expected" in text and "found" in text, f"unclear error: {text!r}"


def read_all(path: Path) -> tuple[list[tuple[str, int, bytes]], bool]:
    """Every message of the bag by :meth:`messages`, checked against :meth:`column_batches`,
    and whether the summary was used; :class:`BagError` (with a clear message) else."""
    with watchdog(), warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)
        with BagReader(path) as r:
            topics = r.topics()
            msgs = [(topic, t, data) for topic, _typ, t, data in r.messages()]
            names = [n for n in INPUT_NAMES if n in topics]
            cols_msgs = []
            for cols, order in r.column_batches(names):
                flat = [(names[c], int(t), d) for c, (ts, ds) in enumerate(cols) for t, d in
                        zip(ts, ds)]  # fmt: skip
                cols_msgs.extend(flat[i] for i in order)
            for name in topics:
                r.qos(name)
            r.counts()
            complete = r.complete
    wanted = set(names)
    assert cols_msgs == [m for m in msgs if m[0] in wanted], "column and message paths differ"
    times = [t for _, t, _ in msgs]
    assert times == sorted(times), "messages out of log-time order"
    return msgs, complete


def _original() -> Counter:
    return Counter((topic, t, data) for topic, _typ, t, data in MESSAGES)


ORIGINAL = _original()
ORIGINAL_NO_TOPIC = Counter((t, data) for _topic, _typ, t, data in MESSAGES)


def check_file(data: bytes, single_flip: bool = False) -> None:
    """The properties of a (mutated) MCAP file read directly."""
    path = TMP / "case.mcap"
    path.write_bytes(data)
    try:
        msgs, complete = read_all(path)
    except BagError as exc:
        clear_error(exc)
        return
    if single_flip:  # what was read is in the original bag
        got = Counter((t, d) for _, t, d in msgs)
        assert not got - ORIGINAL_NO_TOPIC, "a flipped bit gave a message the bag does not hold"
        if complete:
            assert not Counter(msgs) - ORIGINAL, "a flipped bit moved a message to another topic"


# --- mutations of the file bytes ----------------------------------------------------------------

INTERESTING = st.sampled_from(
    [0, 1, 8, 9, 21, 22, 31, 2**16, 2**31 - 1, 2**32 - 1, 2**32, 2**62, 2**63 - 1, 2**64 - 1]
)


@st.composite
def byte_mutations(draw) -> tuple:
    """A mutation of a base file as a short tuple (base, kind, parameters): see :func:`mutate`."""
    name = draw(st.sampled_from(BASE_NAMES))
    n = len(BASES[name])
    kind = draw(
        st.sampled_from(["truncate", "bit", "byte", "bytes", "length", "opcode", "dup", "drop"])
    )
    if kind == "truncate":
        return name, kind, draw(st.integers(0, n - 1))
    if kind == "bit":
        return name, kind, draw(st.integers(0, n - 1)), draw(st.integers(0, 7))
    if kind == "byte":
        return name, kind, draw(st.integers(0, n - 1)), draw(st.integers(1, 255))
    if kind == "bytes":
        return (
            name,
            kind,
            tuple(
                (draw(st.integers(0, n - 1)), draw(st.binary(min_size=1, max_size=8)))
                for _ in range(draw(st.integers(1, 4)))
            ),
        )
    k = draw(st.integers(0, len(RECORDS[name]) - 1))
    if kind == "length":
        ln = RECORDS[name][k][2]
        value = draw(st.one_of(INTERESTING, st.integers(0, 2**64 - 1), st.just(ln - 9)))
        return name, kind, k, (value + draw(st.sampled_from([0, -1, 1, -8, 8]))) % 2**64
    if kind == "opcode":
        return name, kind, k, draw(st.integers(0, 255))
    if kind == "dup":
        return name, kind, k, draw(st.integers(0, len(RECORDS[name])))
    return name, kind, k  # drop


def mutate(case: tuple) -> tuple[bytes, bool]:
    """(the mutated file, whether it differs from the base by one flipped bit or byte)."""
    name, kind, *args = case
    buf = bytearray(BASES[name])
    recs = RECORDS[name]
    if kind == "truncate":
        return bytes(buf[: args[0]]), False
    if kind == "bit":
        buf[args[0]] ^= 1 << args[1]
        return bytes(buf), True
    if kind == "byte":
        buf[args[0]] ^= args[1]
        return bytes(buf), True
    if kind == "bytes":
        for pos, new in args[0]:
            buf[pos : pos + len(new)] = new
        return bytes(buf), False
    off, _op, ln = recs[args[0]]
    if kind == "length":
        buf[off + 1 : off + 9] = struct.pack("<Q", args[1])
    elif kind == "opcode":
        buf[off] = args[1]
    elif kind == "dup":
        at = recs[args[1]][0] if args[1] < len(recs) else len(buf) - 8
        buf = buf[:at] + buf[off : off + ln] + buf[at:]
    else:
        buf = buf[:off] + buf[off + ln :]
    return bytes(buf), False


# --- chunk payloads: compressed bytes, and chunk contents rewritten with a valid CRC -----------


def _chunk_fields(buf: bytes, off: int) -> tuple[int, int, int, str, int]:
    """(start, end, CRC offset, compression, offset of the compressed data) of a chunk record."""
    body = off + 9
    (n,) = struct.unpack_from("<I", buf, body + 28)
    comp = buf[body + 32 : body + 32 + n].decode()
    start, end = struct.unpack_from("<QQ", buf, body)
    return start, end, body + 24, comp, body + 32 + n + 8


def _compress(raw: bytes, comp: str) -> bytes:
    if comp == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=1).compress(raw)
    if comp == "lz4":
        import lz4.frame

        return lz4.frame.compress(raw)
    return raw


def _decompress(data: bytes, comp: str) -> bytes:
    if comp == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if comp == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    return data


def _inner_records(raw: bytes) -> list[tuple[int, int]]:
    out, pos = [], 0
    while pos + 9 <= len(raw):
        _op, ln = REC.unpack_from(raw, pos)
        out.append((pos, 9 + ln))
        pos += 9 + ln
    return out


CHUNKS = {name: [(o, ln) for o, op, ln in RECORDS[name] if op == OP_CHUNK] for name in BASES}
CHUNK_RAW = {
    name: [_decompress(BASES[name][_chunk_fields(BASES[name], o)[4] : o + ln],
                       _chunk_fields(BASES[name], o)[3]) for o, ln in CHUNKS[name]]
    for name in BASES
}  # fmt: skip


@st.composite
def chunk_mutations(draw) -> tuple:
    """A chunk's compressed bytes flipped (CRC kept: must be caught), or its decompressed records
    mutated, recompressed and given a valid CRC and sizes (the structure checks must hold):
    (base, chunk, kind, parameters, cut the summary); see :func:`mutate_chunk`."""
    name = draw(st.sampled_from(BASE_NAMES))
    c = draw(st.integers(0, len(CHUNKS[name]) - 1))
    off, ln = CHUNKS[name][c]
    data_at = _chunk_fields(BASES[name], off)[4]
    raw = CHUNK_RAW[name][c]
    n_inner = len(_inner_records(raw))
    kind = draw(
        st.sampled_from(["flip", "crc", "bytes", "length", "opcode", "truncate", "dup", "drop"])
    )
    if kind == "flip":
        args = (draw(st.integers(0, off + ln - 1 - data_at)), draw(st.integers(0, 7)))
    elif kind == "crc":  # the CRC field (0: no CRC, valid)
        args = (draw(st.one_of(st.just(0), st.integers(0, 2**32 - 1))),)
    elif kind == "bytes":
        args = (draw(st.integers(0, len(raw) - 1)), draw(st.binary(min_size=1, max_size=8)))
    elif kind == "truncate":
        args = (draw(st.integers(0, len(raw) - 1)),)
    elif kind == "length":
        args = (draw(st.integers(0, n_inner - 1)),
                draw(st.one_of(INTERESTING, st.integers(0, 2**64 - 1))))  # fmt: skip
    elif kind == "opcode":
        args = (draw(st.integers(0, n_inner - 1)), draw(st.integers(0, 255)))
    else:
        args = (draw(st.integers(0, n_inner - 1)),)
    return name, c, kind, args, kind not in ("flip", "crc") and draw(st.booleans())


def mutate_chunk(case: tuple) -> tuple[bytes, bool]:
    """(the mutated file, whether it differs from the base by one flipped bit)."""
    name, c, kind, args, cut = case
    buf = bytearray(BASES[name])
    off, ln = CHUNKS[name][c]
    *_, crc_at, comp, data_at = _chunk_fields(buf, off)
    if kind == "flip":
        buf[data_at + args[0]] ^= 1 << args[1]
        return bytes(buf), True
    if kind == "crc":  # the records are unchanged: what is read must be in the bag
        struct.pack_into("<I", buf, crc_at, args[0])
        return bytes(buf), True
    raw = bytearray(CHUNK_RAW[name][c])
    inner = _inner_records(bytes(raw))
    if kind == "bytes":
        raw[args[0] : args[0] + len(args[1])] = args[1]
    elif kind == "truncate":
        raw = raw[: args[0]]
    else:
        r_off, r_ln = inner[args[0]]
        if kind == "length":
            raw[r_off + 1 : r_off + 9] = struct.pack("<Q", args[1])
        elif kind == "opcode":
            raw[r_off] = args[1]
        elif kind == "dup":
            raw = raw[: r_off + r_ln] + raw[r_off : r_off + r_ln] + raw[r_off + r_ln :]
        else:
            raw = raw[:r_off] + raw[r_off + r_ln :]
    comp_data = _compress(bytes(raw), comp)
    head = bytearray(buf[off + 9 : data_at])
    struct.pack_into("<QI", head, 16, len(raw), zlib.crc32(raw))
    struct.pack_into("<Q", head, len(head) - 8, len(comp_data))
    rec = REC.pack(OP_CHUNK, len(head) + len(comp_data)) + head + comp_data
    out = bytes(buf[:off]) + rec + bytes(buf[off + ln :])
    if cut:  # without summary: the reader scans the chunks
        out = out[: off + len(rec)]
    return out, False


def bag_dir(meta: bytes | None, mcap: bytes | None = None) -> Path:
    d = TMP / "case_dir"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir()
    (d / "base_zstd_0.mcap").write_bytes(BASES["zstd"] if mcap is None else mcap)
    if meta is not None:
        (d / "metadata.yaml").write_bytes(meta)
    return d


# --- CDR payloads of the input topics ----------------------------------------------------------

INPUT_IDX = [i for i, m in enumerate(MESSAGES) if m[0] in INPUT_NAMES]


@st.composite
def payload_mutations(draw) -> tuple:
    """1-3 input messages mangled: ((message index, kind, parameters), ...); see
    :func:`mutate_payloads`."""
    out = []
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.sampled_from(INPUT_IDX))
        n = len(MESSAGES[i][3])
        kind = draw(st.sampled_from(["truncate", "bit", "bytes", "double", "random", "swap"]))
        if kind == "truncate":
            args = (draw(st.integers(0, n - 1)),)
        elif kind == "bit":
            args = (draw(st.integers(0, n - 1)), draw(st.integers(0, 7)))
        elif kind == "bytes":
            args = (draw(st.integers(0, n - 1)), draw(st.binary(min_size=1, max_size=8)))
        elif kind == "double":  # any float, 8-aligned after the encapsulation header
            args = (draw(st.integers(0, (n - 12) // 8)) * 8 + 4, draw(st.floats()))
        elif kind == "random":
            args = (draw(st.binary(max_size=64)),)
        else:  # a message of another input type
            args = (draw(st.sampled_from(INPUT_IDX)),)
        out.append((i, kind, args))
    return tuple(out)


def mutate_payloads(case: tuple) -> list[tuple[str, str, int, bytes]]:
    """MESSAGES with the payload mutations ``case`` applied (on the original payloads)."""
    msgs = list(MESSAGES)
    for i, kind, args in case:
        name, typ, t, orig = MESSAGES[i]
        data = bytearray(orig)
        if kind == "truncate":
            data = data[: args[0]]
        elif kind == "bit":
            data[args[0]] ^= 1 << args[1]
        elif kind == "bytes":
            data[args[0] : args[0] + len(args[1])] = args[1]
        elif kind == "double":
            data[args[0] : args[0] + 8] = struct.pack("<d", args[1])
        elif kind == "random":
            data = bytearray(args[0])
        else:
            data = bytearray(MESSAGES[args[0]][3])
        msgs[i] = (name, typ, t, bytes(data))
    return msgs


def payload_bag(case: tuple) -> tuple[Path, list]:
    msgs = mutate_payloads(case)
    d = TMP / "case_payload"
    shutil.rmtree(d, ignore_errors=True)
    _write_hawt(d, "zstd", msgs)
    return d, msgs
