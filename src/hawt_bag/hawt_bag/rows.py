"""The record stream of :meth:`hawt_bag.writer.BagWriter.write_rows`, built with numpy.

Rows of fixed-size messages (one per topic and log time) become one structured array whose bytes
are the MCAP message records in row-major order; the records inserted after some rows (alarms)
are spliced in. :class:`RowStream` holds the bytes and, per record in stream order, its start,
end, channel and log time: what the writer needs to cut chunks and write message indexes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hawt_bag.mcap import MSG, OP_MESSAGE

__all__ = ["Inserts", "RowStream", "insert_records", "row_blob", "row_stream"]


@dataclass
class Inserts:
    """The inserted records: their rows, channels, log times, bytes and stream positions, and
    per insert group its row and the inserted bytes up to its end."""

    rows: list[int] = field(default_factory=list)
    cids: list[int] = field(default_factory=list)
    times: list[int] = field(default_factory=list)
    records: list[bytes] = field(default_factory=list)
    positions: list[int] = field(default_factory=list)
    group_rows: list[int] = field(default_factory=list)
    group_end: list[int] = field(default_factory=list)


@dataclass
class RowStream:
    """Records in stream order: the bytes, and per record its start, end, channel, log time."""

    data: bytes
    start: np.ndarray
    end: np.ndarray
    cid: np.ndarray
    t: np.ndarray


def row_blob(
    cids: Sequence[int], counts: list[int], times: np.ndarray, payloads: Sequence[np.ndarray]
) -> bytes:
    """The row records (opcode, length, channel, sequence, log and publish time, data) of every
    row, row-major; advances the per-channel message ``counts`` (the sequence numbers)."""
    n_rows = len(times)
    fields: list[tuple] = []
    for k, col in enumerate(payloads):
        fields += [
            (f"o{k}", "u1"),
            (f"l{k}", "<u8"),
            (f"c{k}", "<u2"),
            (f"s{k}", "<u4"),
            (f"t{k}", "<u8"),
            (f"p{k}", "<u8"),
            (f"d{k}", "u1", (col.shape[1],)),
        ]
    rows = np.empty(n_rows, np.dtype(fields))
    ar = np.arange(1, n_rows + 1, dtype=np.int64)
    for k, (cid, col) in enumerate(zip(cids, payloads)):
        rows[f"o{k}"] = OP_MESSAGE
        rows[f"l{k}"] = 22 + col.shape[1]
        rows[f"c{k}"] = cid
        rows[f"s{k}"] = (counts[cid] + ar) & 0xFFFFFFFF
        rows[f"t{k}"] = times
        rows[f"p{k}"] = times
        rows[f"d{k}"] = col
        counts[cid] += n_rows
    return rows.tobytes()


def insert_records(
    checked: Sequence[tuple[int, Sequence[tuple[int, bytes]]]],
    times: np.ndarray,
    row_size: int,
    counts: list[int],
) -> Inserts:
    """The inserted records at their stream positions (after their row and what was inserted
    before); advances ``counts``."""
    ins = Inserts()
    acc = 0
    for i, recs in checked:
        t = int(times[i])
        for cid, data in recs:
            seq = counts[cid] = counts[cid] + 1
            rec = MSG.pack(OP_MESSAGE, 22 + len(data), cid, seq & 0xFFFFFFFF, t, t) + data
            ins.rows.append(i)
            ins.cids.append(cid)
            ins.times.append(t)
            ins.records.append(rec)
            ins.positions.append((i + 1) * row_size + acc)
            acc += len(rec)
        ins.group_rows.append(i)
        ins.group_end.append(acc)
    return ins


def row_stream(
    blob: bytes, rec_sizes: np.ndarray, cids: Sequence[int], times: np.ndarray, ins: Inserts
) -> RowStream:
    """The row records of ``blob`` with the inserts spliced in, and where every record lies."""
    n_rows, K = len(times), len(cids)
    row_size = int(rec_sizes.sum())
    starts = np.concatenate([[0], np.cumsum(rec_sizes)[:-1]])  # record offsets within a row
    # stream position of a row record: its row-major place plus the bytes inserted before its row
    before = np.concatenate([[0], np.array(ins.group_end, np.int64)])[
        np.searchsorted(np.array(ins.group_rows, np.int64), np.arange(n_rows), side="left")
    ]
    row_pos = (np.arange(n_rows, dtype=np.int64) * row_size + before)[:, None] + starts[None, :]
    start = np.concatenate([row_pos.ravel(), np.array(ins.positions, np.int64)])
    ins_size = np.array([len(r) for r in ins.records], np.int64)
    end = start + np.concatenate([np.broadcast_to(rec_sizes, (n_rows, K)).ravel(), ins_size])
    cid = np.concatenate(
        [
            np.broadcast_to(np.array(cids, np.int64), (n_rows, K)).ravel(),
            np.array(ins.cids, np.int64),
        ]
    ).astype(np.int64)
    t = np.concatenate([np.repeat(times, K), np.array(ins.times, np.int64)])
    order = np.argsort(start, kind="stable")
    pieces, at = [], 0
    for i, rec in zip(ins.rows, ins.records):
        cut = (i + 1) * row_size
        if cut > at:
            pieces.append(blob[at:cut])
            at = cut
        pieces.append(rec)
    pieces.append(blob[at:])
    return RowStream(b"".join(pieces), start[order], end[order], cid[order], t[order])
