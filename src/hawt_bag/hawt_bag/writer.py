"""rosbag2 (Jazzy, metadata version 9) MCAP bag writer.

A bag is a directory holding ``metadata.yaml`` and ``<dirname>_0.mcap`` (and, for a bag split by
a restarted recorder, ``<dirname>_1.mcap``, ...: ``BagWriter(dir, resume=True)`` closes the files
a killed writer left open and continues into the next file; metadata.yaml lists them all, as
``ros2 bag record --max-bag-size`` writes it). metadata.yaml is written at the start and on every
:meth:`BagWriter.flush`, so a killed writer leaves one. The MCAP file uses
profile ``ros2``, CDR message encoding, ``ros2msg`` schemas (the full message definitions),
channel metadata ``offered_qos_profiles`` (the YAML Jazzy's rosbag2 writes) and
``topic_type_hash``, chunk compression only (zstd or lz4), message indexes, a summary section
(schemas, channels, statistics, chunk indexes, the ``rosbag2``/``serialized_metadata``
metadata record) and summary offsets, i.e. what ``ros2 bag record -s mcap`` writes.

Written against the MCAP record format directly (with :mod:`struct`): the ``mcap`` package
writes ~110 k messages/s, the replay needs several hundred thousand. Every complete chunk is
flushed to the OS when written, so a recorder killed with SIGKILL leaves a file whose complete
chunks :class:`~hawt_bag.reader.BagReader` reads.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hawt_bag import rows as R
from hawt_bag.definitions import message_definition
from hawt_bag.errors import BagError
from hawt_bag.mcap import (
    CHUNK_HEAD,
    DEFAULT_CHUNK_SIZE,
    MAGIC,
    MSG,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    OP_SUMMARY_OFFSET,
    QQ,
    REC,
    U16,
    U32,
    U64,
    compressor,
    pack_map,
    pack_str,
    record,
)
from hawt_bag.metadata import (
    bag_info_files,
    dump_yaml,
    offered_qos_profiles,
    offered_qos_yaml,
    topics_of_files,
    write_metadata,
)
from hawt_bag.recover import FileInfo, _file_order, file_info, recover_file

__all__ = ["BagWriter", "summary_section"]

LIBRARY = "hawt_bag (rosbag2_storage_mcap compatible)"

# (row index, [(topic, payload), ...]): records written after a row of write_rows
Inserts = Sequence[tuple[int, Sequence[tuple[str, bytes]]]]


class BagWriter:
    """Write a rosbag2 (Jazzy) MCAP bag directory.

    ``BagWriter(path_dir, compression="zstd")``; ``add_topic(name, msgtype, qos_class)``;
    ``write(name, log_time_ns, data)``. Used as a context manager it closes the bag (summary,
    index, metadata.yaml) on exit, also when the block raises.
    """

    def __init__(
        self,
        path_dir: str | os.PathLike,
        compression: str | None = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        *,
        resume: bool = False,
    ) -> None:
        self.path = Path(path_dir)
        self._compression, self._compress = compressor(compression)
        self._previous: list[FileInfo] = []  # earlier files of a resumed (split) bag
        self._previous_topics: list[tuple[str, str, str, list[dict], int]] = []
        index = self._prepare_directory(resume)
        self.file_name = f"{self.path.name}_{index}.mcap"
        self._fh = open(self.path / self.file_name, "wb")  # noqa: SIM115 - closed in close()
        self._chunk_size = chunk_size
        self._closed = False
        self._topics: dict[
            str, tuple[int, str, str, list[dict]]
        ] = {}  # name -> (channel id, msgtype, hash, qos)
        self._schemas: dict[str, int] = {}
        self._schema_records: list[bytes] = []
        self._channel_records: list[bytes] = []
        self._counts: list[int] = [
            0
        ]  # per channel id (index 0 unused): message count == last sequence number
        self._start = None
        self._end = None
        self._chunk_indexes: list[bytes] = []
        self._new_chunk()
        self._out(MAGIC + record(OP_HEADER, pack_str("ros2") + pack_str(LIBRARY)))
        self._fh.flush()
        write_metadata(self.path, self.metadata())  # early: a killed writer leaves one

    def _prepare_directory(self, resume: bool) -> int:
        """Create the bag directory (or, with ``resume``, close the files of the bag there
        and take them over); returns the index of the file to write."""
        existing = sorted(self.path.glob("*.mcap"), key=_file_order) if self.path.is_dir() else []
        if resume and existing:
            for f in existing:
                recover_file(f)
            self._previous = [file_info(f) for f in existing]
            self._previous_topics = topics_of_files(existing, self._previous)
            return max(_file_order(f)[0] for f in existing) + 1
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            found = "directory with files" if self.path.is_dir() else "file"
            raise BagError(
                f"bag directory {self.path}: expected a new or empty directory, "
                f"found an existing {found}"
            )
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"cannot create bag directory {self.path}: {exc.strerror}") from None
        return 0

    # chunk state
    def _new_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._size = 0
        self._index: list[list[int]] = [
            [] for _ in self._counts
        ]  # per channel id: log time, offset, ...
        self._cstart = None
        self._cend = None

    def _out(self, b: bytes) -> None:
        self._fh.write(b)
        self._pos = self._fh.tell()

    def add_topic(self, name: str, msgtype: str, qos_class: str = "stream") -> None:
        """Add a topic (schema and channel records) with the offered QoS of ``qos_class``."""
        self._check_open()
        if name in self._topics:
            if self._topics[name][1] != msgtype:
                raise BagError(
                    f"topic {name}: already added with type {self._topics[name][1]}, "
                    f"found a second type {msgtype}"
                )
            return
        qos = offered_qos_profiles(qos_class)
        text, rihs = message_definition(msgtype)
        # channel records are written between chunks, before their first message
        self._flush_chunk()
        records = b""
        if msgtype not in self._schemas:
            sid = len(self._schemas) + 1
            self._schemas[msgtype] = sid
            rec = record(
                OP_SCHEMA,
                U16.pack(sid)
                + pack_str(msgtype)
                + pack_str("ros2msg")
                + U32.pack(len(text.encode()))
                + text.encode(),
            )
            self._schema_records.append(rec)
            records += rec
        cid = len(self._topics) + 1
        meta = {
            "offered_qos_profiles": offered_qos_yaml(qos_class),
            "topic_type_hash": rihs,
        }
        rec = record(
            OP_CHANNEL,
            U16.pack(cid)
            + U16.pack(self._schemas[msgtype])
            + pack_str(name)
            + pack_str("cdr")
            + pack_map(meta),
        )
        self._channel_records.append(rec)
        records += rec
        self._out(records)
        self._fh.flush()
        self._topics[name] = (cid, msgtype, rihs, qos)
        self._counts.append(0)
        self._index.append([])

    def _cid(self, name: str) -> int:
        try:
            return self._topics[name][0]
        except KeyError:
            self._check_open()
            raise BagError(
                f"write to topic {name}: expected one of the added topics "
                f"({', '.join(self._topics) or 'none'}), found an unknown topic"
            ) from None

    def write(self, name: str, log_time_ns: int, data: bytes) -> None:
        """Write one message (CDR ``data``) to topic ``name`` at ``log_time_ns``."""
        self._write_records(int(log_time_ns), ((self._cid(name), data),), name)

    def write_many(self, name: str, log_times_ns: Iterable[int], payloads: Iterable[bytes]) -> None:
        """``write(name, t, data)`` for each pair of ``log_times_ns`` and ``payloads``, in order."""
        cid = self._cid(name)
        for t, data in zip(log_times_ns, payloads, strict=True):
            self._write_records(int(t), ((cid, data),), name)

    def group_writer(self, names: Iterable[str]) -> Callable[[int, Sequence[bytes]], None]:
        """A function ``write(log_time_ns, payloads)`` that writes ``payloads[k]`` to ``names[k]``
        for every k, in that order, all at the same log time: exactly what as many ``write`` calls
        do (same records, chunks and indexes), with the per-call overhead paid once."""
        names = tuple(names)
        cids = tuple(self._cid(n) for n in names)
        records = self._write_records

        def write(log_time_ns: int, payloads: Sequence[bytes]) -> None:
            if len(payloads) != len(cids):
                raise BagError(
                    f"group write to {', '.join(names)}: expected {len(cids)} payloads, "
                    f"found {len(payloads)}"
                )
            records(
                log_time_ns if type(log_time_ns) is int else int(log_time_ns),
                zip(cids, payloads),
                names[0] if names else "",
            )

        return write

    def write_rows(
        self,
        names: Sequence[str],
        log_times_ns: np.ndarray,
        payloads: Sequence[np.ndarray],
        inserts: Inserts = (),
    ) -> None:
        """Fixed-size messages of several topics, a row per log time, built with numpy.

        For each row i in order: ``payloads[k][i]`` (row i of a 2-D uint8 array, one payload per
        row) to ``names[k]`` for every k, at log time ``log_times_ns[i]``; then, if ``inserts``
        has an entry ``(i, [(name, data), ...])`` (rows increasing), those records at the same log
        time. Exactly what a :meth:`group_writer` call per row and one per insert write: the same
        bytes, chunk boundaries, sequence numbers and indexes (tested), without a Python loop
        over the rows.
        """
        names = tuple(names)
        times = np.asarray(log_times_ns, dtype=np.int64).reshape(-1)
        cids = self._check_rows(names, times, payloads)
        if cids is None:
            if inserts:
                raise BagError(
                    f"write rows: insert after row {inserts[0][0]}, but there are no rows"
                )
            return
        checked = self._check_inserts(inserts, len(times), set(cids))
        blob = R.row_blob(cids, self._counts, times, payloads)
        rec_sizes = np.array([31 + col.shape[1] for col in payloads], np.int64)
        ins = R.insert_records(checked, times, int(rec_sizes.sum()), self._counts)
        self._append_stream(R.row_stream(blob, rec_sizes, cids, times, ins))

    def _check_rows(
        self, names: tuple[str, ...], times: np.ndarray, payloads: Sequence[np.ndarray]
    ) -> list[int] | None:
        """The channels of ``names`` for :meth:`write_rows`; None when there are no rows."""
        if len(payloads) != len(names):
            raise BagError(
                f"write rows to {', '.join(names)}: expected {len(names)} payload columns, "
                f"found {len(payloads)}"
            )
        n_rows = len(times)
        cids = [self._cid(n) for n in names]
        for name, col in zip(names, payloads):
            if col.ndim != 2 or col.dtype != np.uint8 or col.shape[0] != n_rows:
                raise BagError(
                    f"write rows to {name}: expected a ({n_rows}, size) uint8 array, "
                    f"found {col.dtype} {col.shape}"
                )
        if n_rows == 0:
            return None
        if int(times.min()) < 0:
            raise BagError(
                f"write to topic {names[0] if names else ''}: expected a log time >= 0 ns, "
                f"found {int(times.min())}"
            )
        if self._closed:
            self._check_open()
        if not names:
            raise BagError("write rows: expected at least one topic, found none")
        return cids

    def _check_inserts(
        self, inserts: Inserts, n_rows: int, row_cids: set[int]
    ) -> list[tuple[int, list[tuple[int, bytes]]]]:
        """``inserts`` with channel ids, checked: rows increasing, topics other than the rows'."""
        checked = []
        last = -1
        for i, recs in inserts:
            if not last < i < n_rows:
                raise BagError(
                    f"write rows: expected insert rows increasing within [0, {n_rows}), "
                    f"found {i} after {last}"
                )
            last = i
            for name, _data in recs:
                if self._cid(name) in row_cids:
                    raise BagError(
                        f"write rows: insert to {name}, a topic of the rows; expected another topic"
                    )
            checked.append((i, [(self._cid(name), data) for name, data in recs]))
        return checked

    def _append_stream(self, s: R.RowStream) -> None:
        """Append a record stream to the chunks: a chunk is flushed after the first record that
        brings it to the size limit (as :meth:`_write_records` does)."""
        n_rec, a, base = len(s.start), 0, 0
        while a < n_rec:
            j = int(np.searchsorted(s.end, base + max(self._chunk_size - self._size, 1), "left"))
            full = j < n_rec
            b = j + 1 if full else n_rec  # records [a, b) go to this chunk
            off = self._size - base
            cid_ab = s.cid[a:b]
            for cid in np.unique(cid_ab).tolist():
                sel = np.flatnonzero(cid_ab == cid) + a
                idx = np.empty((len(sel), 2), np.int64)
                idx[:, 0] = s.t[sel]
                idx[:, 1] = s.start[sel] + off
                self._index[cid].extend(idx.ravel().tolist())
            lo, hi = int(s.t[a:b].min()), int(s.t[a:b].max())
            self._cstart = lo if self._cstart is None else min(self._cstart, lo)
            self._cend = hi if self._cend is None else max(self._cend, hi)
            end = int(s.end[b - 1])
            self._parts.append(s.data[base:end])
            self._size += end - base
            base, a = end, b
            if full:
                self._flush_chunk()

    def _write_records(self, t: int, records: Iterable[tuple[int, bytes]], name: str) -> None:
        """Append (channel id, data) records, all with log (and publish) time ``t``."""
        if t < 0:
            raise BagError(f"write to topic {name}: expected a log time >= 0 ns, found {t}")
        if self._closed:
            self._check_open()
        parts, index, counts = self._parts, self._index, self._counts
        append = parts.append
        pack = MSG.pack
        size, limit = self._size, self._chunk_size
        if self._cstart is None:
            self._cstart = self._cend = t
        elif t < self._cstart:
            self._cstart = t
        elif t > self._cend:
            self._cend = t
        for cid, data in records:
            seq = counts[cid] = counts[cid] + 1
            idx = index[cid]
            idx.append(t)
            idx.append(size)
            n = len(data)
            append(pack(OP_MESSAGE, 22 + n, cid, seq & 0xFFFFFFFF, t, t))
            append(data)
            size += 31 + n
            if size >= limit:
                self._size = size
                self._flush_chunk()
                parts, index, size = self._parts, self._index, 0
                append = parts.append
                self._cstart = self._cend = t  # the next record (if any) opens the new chunk at t
        self._size = size
        if not parts:
            self._cstart = self._cend = None

    def flush(self) -> None:
        """Write the current chunk (if any), flush the file and update ``metadata.yaml``: all so
        far survives a kill (and :func:`hawt_bag.recover.recover_bag` closes the file)."""
        self._check_open()
        self._flush_chunk()
        write_metadata(self.path, self.metadata())

    def _flush_chunk(self) -> None:
        if not self._parts:
            return
        raw = b"".join(self._parts)
        comp = self._compress(raw)
        body = (
            CHUNK_HEAD.pack(self._cstart, self._cend, len(raw), zlib.crc32(raw))
            + pack_str(self._compression)
            + U64.pack(len(comp))
        )
        chunk_start = self._pos
        self._fh.write(REC.pack(OP_CHUNK, len(body) + len(comp)))
        self._fh.write(body)
        self._fh.write(comp)
        chunk_len = 9 + len(body) + len(comp)
        pos = chunk_start + chunk_len
        index_offsets = []
        index_records = []
        for cid, flat in enumerate(self._index):
            if not flat:
                continue
            recs = struct.pack(f"<{len(flat)}Q", *flat)
            rec = record(OP_MESSAGE_INDEX, U16.pack(cid) + U32.pack(len(recs)) + recs)
            index_offsets.append(U16.pack(cid) + U64.pack(pos))
            pos += len(rec)
            index_records.append(rec)
        idx_blob = b"".join(index_records)
        self._out(idx_blob)
        self._fh.flush()
        offsets = b"".join(index_offsets)
        if self._start is None or self._cstart < self._start:
            self._start = self._cstart
        if self._end is None or self._cend > self._end:
            self._end = self._cend
        self._chunk_indexes.append(
            record(
                OP_CHUNK_INDEX,
                QQ.pack(self._cstart, self._cend)
                + QQ.pack(chunk_start, chunk_len)
                + U32.pack(len(offsets))
                + offsets
                + U64.pack(len(idx_blob))
                + pack_str(self._compression)
                + QQ.pack(len(comp), len(raw)),
            )
        )
        self._new_chunk()

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path}: expected an open writer, found it closed")

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {name: self._counts[cid] for name, (cid, *_rest) in self._topics.items()}

    def metadata(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` of the bag so far (every file of a split bag)."""
        merged = {t[0]: list(t) for t in self._previous_topics}
        for name, (cid, msgtype, rihs, qos) in self._topics.items():
            if name in merged:
                merged[name][4] += self._counts[cid]
            else:
                merged[name] = [name, msgtype, rihs, qos, self._counts[cid]]
        current = FileInfo(self.file_name, self._start, self._end, self.counts)
        return bag_info_files([*self._previous, current], [tuple(v) for v in merged.values()])

    def close(self) -> None:
        """Write the last chunk, the summary and footer, then ``metadata.yaml``; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._flush_chunk()
            info = self.metadata()
            meta_offset = self._pos
            meta_rec = record(
                OP_METADATA,
                pack_str("rosbag2") + pack_map({"serialized_metadata": dump_yaml(info)}),
            )
            self._out(meta_rec)
            self._out(record(OP_DATA_END, U32.pack(0)))
            self._out(self._summary(self._pos, meta_offset, len(meta_rec)))
            self._fh.flush()
            os.fsync(self._fh.fileno())
        finally:
            self._fh.close()
        write_metadata(self.path, info)

    def _summary(self, summary_start: int, meta_offset: int, meta_length: int) -> bytes:
        """The summary section (at ``summary_start``), its summary offsets, footer and magic."""
        return summary_section(
            summary_start,
            (self._schema_records, self._channel_records, self._chunk_indexes),
            self._counts,
            (self._start, self._end),
            (meta_offset, meta_length),
        )

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def summary_section(
    summary_start: int,
    records: tuple[list[bytes], list[bytes], list[bytes]],
    counts: list[int],
    span: tuple[int | None, int | None],
    meta: tuple[int, int] | None,
) -> bytes:
    """An MCAP summary section at ``summary_start``: ``records`` (schema, channel and chunk
    index records), statistics of ``counts`` (per channel id, index 0 unused) and ``span``
    (first, last log time), the metadata index of ``meta`` (offset, length of the rosbag2
    metadata record; None: no metadata), then summary offsets, footer and magic."""
    schemas, channels, chunk_indexes = records
    start, end = span
    per_channel = b"".join(U16.pack(cid) + U64.pack(n) for cid, n in enumerate(counts) if cid)
    stats = (
        U64.pack(sum(counts))
        + U16.pack(len(schemas))
        + U32.pack(len(channels))
        + U32.pack(0)
        + U32.pack(1 if meta else 0)
        + U32.pack(len(chunk_indexes))
        + QQ.pack(start or 0, end or 0)
        + U32.pack(len(per_channel))
        + per_channel
    )
    groups = [
        (OP_SCHEMA, b"".join(schemas)),
        (OP_CHANNEL, b"".join(channels)),
        (OP_STATISTICS, record(OP_STATISTICS, stats)),
        (OP_CHUNK_INDEX, b"".join(chunk_indexes)),
    ]
    if meta:
        meta_index = QQ.pack(*meta) + pack_str("rosbag2")
        groups.append((OP_METADATA_INDEX, record(OP_METADATA_INDEX, meta_index)))
    summary = io.BytesIO()
    offsets = []
    for op, blob in groups:
        if blob:
            at = summary_start + summary.tell()
            offsets.append(record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, at, len(blob))))
            summary.write(blob)
    summary_offset_start = summary_start + summary.tell()
    summary.write(b"".join(offsets))
    footer_head = REC.pack(OP_FOOTER, 20) + QQ.pack(summary_start, summary_offset_start)
    crc = zlib.crc32(footer_head, zlib.crc32(summary.getvalue()))
    return summary.getvalue() + footer_head + U32.pack(crc) + MAGIC
