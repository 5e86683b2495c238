"""Reading the messages of MCAP chunks: through their message indexes when they are sound (with
numpy for :meth:`~hawt_bag.reader.BagReader.column_batches`), else by a scan of the records.

``wanted`` maps channel ids to (topic, msgtype). A message is ``(log_time_ns, offset, topic,
msgtype, data)``, ``offset`` that of its record in the decompressed chunk; (log time, offset)
order is the reader's order (file order for equal times).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from hawt_bag.errors import BagError
from hawt_bag.mcap import (
    CHUNK_HEAD,
    HIQQ,
    MSG_HEAD,
    MSG_INDEX_HEAD,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    U64,
    decompress,
    parse_str,
    records,
)

__all__ = ["Chunk", "Columns", "Message", "Wanted"]

Wanted = dict[int, tuple[str, str]]
Message = tuple[int, int, str, str, bytes]
# per topic (log times int64, payloads), and the order of their concatenation by log time
Columns = tuple[list[tuple[np.ndarray, list[bytes]]], np.ndarray]


@dataclass(slots=True)
class Chunk:
    """A chunk record: time range, file offset and length, file order, and (from the summary)
    the file offsets of its message index records by channel id and their total length."""

    start: int
    end: int
    offset: int
    length: int
    order: int
    index_offsets: dict[int, int] = field(default_factory=dict)
    index_length: int = 0


def chunk_records(body: bytes) -> bytes:
    """The records of a chunk record body, decompressed and checked (size, CRC)."""
    try:
        _, _, usize, crc = CHUNK_HEAD.unpack_from(body, 0)
        comp, p = parse_str(body, 28)
        (csize,) = U64.unpack_from(body, p)
    except (struct.error, UnicodeDecodeError) as exc:
        raise BagError(
            f"chunk header: expected times, sizes, CRC and compression ({len(body)} bytes), "
            f"found a truncated or undecodable header ({exc})"
        ) from None
    data = body[p + 8 : p + 8 + csize]
    if len(data) != csize:
        raise BagError(f"chunk data: expected {csize} bytes, found {len(data)}")
    try:
        raw = decompress(data, comp, usize)
    except BagError:
        raise
    except Exception as exc:  # zstd/lz4 errors have library-specific types
        raise BagError(
            f"chunk: expected {comp}-compressed records, found data that does not decompress "
            f"({exc})"
        ) from None
    if len(raw) != usize:
        found = f"{len(raw)}" if len(raw) <= usize else "more"
        raise BagError(f"chunk: expected {usize} uncompressed bytes, found {found}")
    if crc and zlib.crc32(raw) != crc:
        raise BagError(
            f"chunk: expected the CRC {crc:#010x} of its records, found {zlib.crc32(raw):#010x}"
        )
    return raw


MAX_TIME = 2**63 - 1  # rosbag2 log times are int64 nanoseconds


def check_times(ck: Chunk, lo: int, hi: int) -> None:
    """:class:`BagError` unless the log times ``lo``..``hi`` of messages of chunk ``ck`` lie in
    its time range (and in int64): a message outside it would break the log-time order."""
    if lo < ck.start or hi > ck.end or hi > MAX_TIME:
        raise BagError(
            f"chunk at offset {ck.offset}: expected log times in {ck.start}.."
            f"{min(ck.end, MAX_TIME)} ns (its time range), found {lo}..{hi}"
        )


def clusters(chunks: list[Chunk]) -> Iterator[list[Chunk]]:
    """The chunks in time order: a cluster of chunks whose time ranges overlap together (they
    are merged), the others one by one (they stream)."""
    chunks = sorted(chunks, key=lambda c: (c.start, c.order))
    i = 0
    while i < len(chunks):
        j, end = i + 1, chunks[i].end
        while j < len(chunks) and chunks[j].start < end:
            end = max(end, chunks[j].end)
            j += 1
        yield chunks[i:j]
        i = j


def has_index(ck: Chunk) -> bool:
    """The chunk's message index records (from the summary) lie right after it."""
    lo = ck.offset + ck.length
    return bool(ck.index_offsets) and all(
        lo <= o < lo + ck.index_length for o in ck.index_offsets.values()
    )


def index_spans(
    ck: Chunk, rec: bytes, wanted: Wanted
) -> list[tuple[int, str, str, int, int]] | None:
    """Where the wanted channels' message index entries lie in ``rec`` (a chunk record followed by
    its message indexes): (channel, topic, msgtype, start, length in bytes) for each channel the
    chunk indexes; None if an index record does not match (the caller then scans the chunk)."""
    out = []
    for cid, (topic, msgtype) in wanted.items():
        off = ck.index_offsets.get(cid)
        if off is None:
            continue
        p = off - ck.offset
        if p + 15 > len(rec):
            return None
        op, ln, icid, rlen = MSG_INDEX_HEAD.unpack_from(rec, p)
        if (
            op != OP_MESSAGE_INDEX
            or icid != cid
            or rlen % 16
            or p + 15 + rlen > len(rec)
            or ln != 6 + rlen
        ):
            return None
        out.append((cid, topic, msgtype, p + 15, rlen))
    return out


def scan_messages(buf: bytes, wanted: Wanted) -> tuple[list[Message], int]:
    """The wanted messages of the records ``buf``, visiting every record, in log-time order;
    and the number of bytes the last record overruns ``buf`` by (0 for a sound chunk).
    :class:`BagError` for a record header cut short or a message record too short for its
    fields."""
    out: list[Message] = []
    append = out.append
    unpack = HIQQ.unpack_from
    n, end = len(buf), 0
    for op, body, ln in records(buf):
        end = body + ln
        if op == OP_MESSAGE:
            pos = body - 9
            if ln < 22 or body + 22 > n:
                raise BagError(
                    f"message record at offset {pos} of its chunk: expected at least 22 bytes "
                    f"of channel, sequence and times, found {min(ln, n - body)}"
                )
            cid, _seq, t, _pub = unpack(buf, body)
            w = wanted.get(cid)
            if w is not None:
                append((t, pos, w[0], w[1], buf[body + 22 : end]))
    out.sort()  # (log time, offset) are unique: the sort never compares further
    return out, max(0, end - n)


def indexed_messages(ck: Chunk, rec: bytes, buf: bytes, wanted: Wanted) -> list[Message] | None:
    """Messages of the wanted channels read through their message indexes; None if an index
    does not match the chunk (then the caller scans the chunk)."""
    out: list[Message] = []
    append = out.append
    head = MSG_HEAD.unpack_from
    n = len(buf)
    spans = index_spans(ck, rec, wanted)
    if spans is None:
        return None
    for cid, topic, msgtype, start, rlen in spans:
        flat = struct.unpack_from(f"<{rlen // 8}Q", rec, start)
        if len(set(flat[1::2])) != len(flat) // 2:
            return None  # an index that lists a record twice
        for pos in flat[1::2]:
            if pos + 31 > n:
                return None
            op, ln, mcid, _seq, t = head(buf, pos)
            end = pos + 9 + ln
            if op != OP_MESSAGE or mcid != cid or end > n or ln < 22:
                return None
            append((t, pos, topic, msgtype, buf[pos + 31 : end]))
    out.sort()  # (log time, offset) are unique: the sort never compares further
    return out


def empty_columns(n_cols: int) -> Columns:
    """Columns without messages."""
    return [(np.zeros(0, np.int64), []) for _ in range(n_cols)], np.zeros(0, np.int64)


def indexed_columns(
    ck: Chunk, rec: bytes, buf: bytes, wanted: Wanted, col_of: dict[str, int]
) -> Columns | None:
    """The columns of one chunk through its message indexes with numpy (a record header check
    per message as :func:`indexed_messages` does); None when an index does not match."""
    raw = np.frombuffer(buf, np.uint8)
    n = len(buf)
    cols, _ = empty_columns(len(col_of))
    positions = [np.zeros(0, np.int64) for _ in col_of]
    spans = index_spans(ck, rec, wanted)
    if spans is None:
        return None
    for cid, topic, _msgtype, start, rlen in spans:
        pos = np.frombuffer(rec, "<u8", rlen // 8, start).astype(np.int64).reshape(-1, 2)[:, 1]
        if len(pos) and (pos.min() < 0 or pos.max() + 31 > n or len(np.unique(pos)) < len(pos)):
            return None
        # record heads: opcode, length, channel, sequence, log time
        head = raw[pos[:, None] + np.arange(31)]
        length = head[:, 1:9].copy().view("<u8")[:, 0].astype(np.int64)
        ends = pos + 9 + length
        if len(pos) and (
            np.any(head[:, 0] != OP_MESSAGE)
            or np.any(head[:, 9:11].copy().view("<u2")[:, 0] != cid)
            or ends.max() > n
            or length.min() < 22
        ):
            return None
        t_u = head[:, 15:23].copy().view("<u8")[:, 0]
        if len(t_u):
            check_times(ck, int(t_u.min()), int(t_u.max()))
        t = t_u.astype(np.int64)
        k = np.lexsort((pos, t))  # log time, then offset (as message_batches)
        pos, ends, t = pos[k], ends[k], t[k]
        c = col_of[topic]
        cols[c] = (t, [buf[a + 31 : b] for a, b in zip(pos.tolist(), ends.tolist())])
        positions[c] = pos
    t_all = np.concatenate([t for t, _ in cols])
    return cols, np.lexsort((np.concatenate(positions), t_all))


def regroup(msgs: list[Message], col_of: dict[str, int]) -> Columns:
    """Messages, in their order, as columns and their order."""
    n_cols = len(col_of)
    times: list[list[int]] = [[] for _ in range(n_cols)]
    datas: list[list[bytes]] = [[] for _ in range(n_cols)]
    which = []
    for t, _pos, topic, _typ, data in msgs:
        c = col_of[topic]
        times[c].append(t)
        datas[c].append(data)
        which.append(c)
    sizes = [len(x) for x in times]
    base = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    w = np.array(which, np.int64)
    order = np.empty(len(w), np.int64)
    for c in range(n_cols):  # the k-th message of column c is entry base[c] + k
        sel = np.flatnonzero(w == c)
        order[sel] = base[c] + np.arange(len(sel))
    return [(np.array(times[c], np.int64), datas[c]) for c in range(n_cols)], order
