"""rosbag2 (Jazzy) MCAP bag reader: a bag directory or a single ``.mcap`` file.

Reads the summary (schemas, channels, chunk indexes) and then the chunks in log-time order,
through their message indexes (:mod:`hawt_bag.chunks`). A file without summary (writer killed)
is read by a linear scan of its complete chunks, with a :class:`~hawt_bag.errors.BagWarning`.
A split bag (several files in metadata.yaml, e.g. after a recorder restart) is read as one, its
files merged in log-time order.
"""

from __future__ import annotations

import heapq
import os
import struct
import warnings
import zlib
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from hawt_bag.chunks import (
    Chunk,
    Columns,
    Message,
    Wanted,
    check_times,
    chunk_records,
    clusters,
    empty_columns,
    has_index,
    indexed_columns,
    indexed_messages,
    regroup,
    scan_messages,
)
from hawt_bag.errors import BagError, BagWarning
from hawt_bag.mcap import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_SCHEMA,
    QQ,
    REC,
    U16,
    U32,
    U64,
    parse_map,
    parse_str,
    records,
)
from hawt_bag.metadata import METADATA_FILE, load_metadata, metadata_problem, qos_of

__all__ = ["BagReader"]


def _log_time(item: Message) -> int:
    return item[0]


class BagReader:
    """Read a bag directory (or a single ``.mcap`` file) written by :class:`BagWriter` or rosbag2.

    ``topics()`` -> {name: msgtype}; ``messages(topics=None)`` yields
    ``(topic, msgtype, log_time_ns, data)`` in log-time order; ``qos(name)`` -> the recorded
    ``offered_qos_profiles`` (list of dicts); ``counts()`` -> {name: message count}.
    A file without summary (writer killed) is read by a linear scan of its complete chunks,
    with a :class:`BagWarning`; a corrupt or truncated tail is reported the same way.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.warnings: list[str] = []
        self.metadata: dict[str, Any] | None = None
        self._channels: dict[int, tuple[str, str]] = {}  # id -> (topic, msgtype)
        self._channel_meta: dict[int, dict[str, str]] = {}
        self._schemas: dict[int, str] = {}
        self._chunks: list[Chunk] = []
        self.complete = False
        self._fh = None
        self._parts: list[BagReader] = []  # a split bag: one reader per file, in order
        self._open()

    def _open_split(self, files: list[Path]) -> None:
        """A bag of several files (split by a restarted recorder or ``--max-bag-size``)."""
        self.file = files[0]
        try:
            for f in files:
                self._parts.append(BagReader(f))
        except BagError:
            self.close()
            raise
        for part in self._parts:
            for text in part.warnings:
                self.warnings.append(f"{part.file.name}: {text}")
            for cid, value in part._channels.items():
                if value[0] not in self.topics():
                    key = len(self._channels) + 1
                    self._channels[key] = value
                    self._channel_meta[key] = part._channel_meta[cid]
        self.complete = all(p.complete for p in self._parts)
        self._fh = self._parts[0]._fh

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        warnings.warn(f"bag {self.path}: {text}", BagWarning, stacklevel=3)

    def _open(self) -> None:
        if not self.path.exists():
            raise BagError(
                f"bag {self.path}: expected a bag directory or .mcap file, found nothing at that "
                "path"
            )
        if self.path.is_dir():
            meta_path = self.path / METADATA_FILE
            files: list[Path] = []
            if meta_path.exists():
                self.metadata = self._load_metadata()
                if self.metadata is not None:
                    files = [self.path / p for p in self.metadata.get("relative_file_paths") or []]
                    files = [f for f in files if f.is_file()]
            if not files:
                files = sorted(self.path.glob("*.mcap"))
            if not files:
                found = (
                    ", ".join(sorted(p.name for p in self.path.iterdir())) or "an empty directory"
                )
                raise BagError(
                    f"bag {self.path}: expected an .mcap file in the directory, found {found}"
                )
            if not meta_path.exists():
                self._warn(
                    "metadata.yaml missing (recorder killed?), reading the MCAP file directly"
                )
            if len(files) > 1:
                self._open_split(files)
                return
            self.file = files[0]
        else:
            self.file = self.path
        try:
            self._fh = open(self.file, "rb")  # noqa: SIM115 - closed in close()
            self._size = os.fstat(self._fh.fileno()).st_size
        except OSError as exc:
            raise BagError(f"bag file {self.file}: cannot open ({exc.strerror})") from None
        try:
            head = self._fh.read(8)
            if head != MAGIC:
                self.close()
                raise BagError(
                    f"bag file {self.file}: expected the MCAP magic {MAGIC!r}, found {head!r} "
                    f"({self._size} bytes): not an MCAP file or truncated"
                )
            if not self._read_summary():
                self._scan()
        except BagError:
            self.close()
            raise
        except (struct.error, UnicodeDecodeError, OSError) as exc:
            self.close()
            raise BagError(
                f"bag file {self.file}: expected complete MCAP records, found a corrupt "
                f"structure ({exc})"
            ) from None

    def _load_metadata(self) -> dict[str, Any] | None:
        """metadata.yaml if it parses and the fields the reader uses have their types; else
        None, after a warning (the MCAP file holds everything needed)."""
        try:
            info = load_metadata(self.path, self._warn)
        except BagError:
            raise
        except (ValueError, TypeError, OSError, RecursionError) as exc:  # e.g. a bad date
            self._warn(
                f"metadata.yaml does not load ({exc.__class__.__name__}: {exc}); ignoring it"
            )
            return None
        if info is None:
            return None
        problem = metadata_problem(info)
        if problem:
            self._warn(f"metadata.yaml: {problem}; ignoring it")
            return None
        return info

    # summary path
    def _read_summary(self) -> bool:
        """Schemas, channels and chunk indexes from the summary; False (and nothing read) when
        there is none or it is unusable: the caller then scans the chunks."""
        got = self._summary_bytes()
        if got is None:
            return False
        buf, summary_start = got
        try:
            self._parse_summary(buf, summary_start)
        except (BagError, struct.error, UnicodeDecodeError) as exc:
            self._warn(
                f"MCAP file {self.file.name}: summary unusable ({exc}); reading the complete chunks"
            )
            self._schemas.clear()
            self._channels.clear()
            self._channel_meta.clear()
            self._chunks.clear()
            return False
        self.complete = True
        return True

    def _summary_bytes(self) -> tuple[bytes, int] | None:
        """(the summary section, its file offset) if the footer points at one whose CRC (when
        the writer gave one) matches; else None, after a warning for a missing footer or a CRC
        mismatch."""
        fh, size = self._fh, self._size
        if size < 8 + 9 + 8 + 29 + 8:
            self._warn(
                f"MCAP file {self.file.name} has {size} bytes, too short for a summary: writer "
                "killed? reading the complete chunks"
            )
            return None
        fh.seek(size - 37)
        tail = fh.read(37)
        if tail[-8:] != MAGIC or tail[0] != OP_FOOTER:
            self._warn(
                f"MCAP file {self.file.name} has no footer (writer killed?): reading the "
                "complete chunks"
            )
            return None
        summary_start, _summary_offset_start = QQ.unpack_from(tail, 9)
        (crc,) = U32.unpack_from(tail, 25)
        if summary_start == 0:
            return None
        if not 8 <= summary_start <= size - 37:
            self._warn(
                f"MCAP file {self.file.name}: footer points at summary offset {summary_start}, "
                f"expected a value in 8..{size - 37}; reading the complete chunks"
            )
            return None
        fh.seek(summary_start)
        buf = fh.read(size - 37 - summary_start)
        found = zlib.crc32(tail[:25], zlib.crc32(buf))
        if crc and found != crc:
            self._warn(
                f"MCAP file {self.file.name}: summary CRC expected {crc:#010x}, found "
                f"{found:#010x}; reading the complete chunks"
            )
            return None
        return buf, summary_start

    def _parse_summary(self, buf: bytes, summary_start: int) -> None:
        pos = 0
        while pos < len(buf):
            op, ln = REC.unpack_from(buf, pos)
            body = pos + 9
            if body + ln > len(buf):
                raise BagError(
                    f"summary record at {summary_start + pos}: expected at most "
                    f"{len(buf) - body} bytes (the summary end), found a length of {ln}"
                )
            if op == OP_SCHEMA:
                self._schema(buf, body)
            elif op == OP_CHANNEL:
                self._channel(buf, body)
            elif op == OP_CHUNK_INDEX:
                self._chunk_index(buf, body, summary_start)
            pos = body + ln

    def _chunk_index(self, buf: bytes, body: int, data_end: int) -> None:
        start, end, offset, length, n_off = struct.unpack_from("<QQQQI", buf, body)
        p = body + 36
        offs = (
            dict(struct.unpack_from("<HQ", buf, p + 10 * k) for k in range(n_off // 10))
            if n_off % 10 == 0
            else {}
        )
        (index_length,) = U64.unpack_from(buf, p + n_off)
        if not (8 <= offset and 9 + 32 <= length and offset + length + index_length <= data_end):
            raise BagError(
                f"chunk index: expected a chunk and its message indexes inside the data section "
                f"(8..{data_end}), found offset {offset}, length {length}, index length "
                f"{index_length}"
            )
        self._chunks.append(
            Chunk(start, end, offset, length, len(self._chunks), offs, index_length)
        )

    def _schema(self, buf: bytes, pos: int) -> None:
        (sid,) = U16.unpack_from(buf, pos)
        name, _ = parse_str(buf, pos + 2)
        self._schemas[sid] = name

    def _channel(self, buf: bytes, pos: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, pos)
        topic, p = parse_str(buf, pos + 4)
        encoding, p = parse_str(buf, p)
        meta, _ = parse_map(buf, p)
        if encoding != "cdr":
            raise BagError(
                f"bag file {self.file}: topic {topic}: expected message encoding 'cdr', found "
                f"{encoding!r}"
            )
        if sid not in self._schemas:
            raise BagError(
                f"bag file {self.file}: topic {topic}: expected schema {sid} before the channel, "
                "found none"
            )
        self._channels[cid] = (topic, self._schemas[sid])
        self._channel_meta[cid] = meta

    # fallback: linear scan
    def _scan(self) -> None:
        fh, size = self._fh, self._size
        pos = 8
        order = 0
        fh.seek(pos)
        while True:
            if pos == size:
                self._warn(
                    f"MCAP file {self.file.name} ends after {order} complete chunks without "
                    "summary (writer killed?)"
                )
                break
            head = fh.read(9)
            if len(head) < 9:
                self._warn(
                    f"MCAP file {self.file.name} truncated at offset {pos} inside a record "
                    f"header; read {order} complete chunks"
                )
                break
            op, ln = REC.unpack(head)
            if pos + 9 + ln > size:
                have = size - pos - 9
                self._warn(
                    f"MCAP file {self.file.name} truncated: record at offset {pos} needs {ln} "
                    f"bytes, found {have}; read {order} complete chunks"
                )
                break
            if op in (OP_SCHEMA, OP_CHANNEL, OP_CHUNK):
                body = fh.read(ln)
                if op == OP_SCHEMA:
                    self._schema(body, 0)
                elif op == OP_CHANNEL:
                    self._channel(body, 0)
                else:
                    start, end = QQ.unpack_from(body, 0)
                    try:
                        records = chunk_records(body)
                    except BagError as exc:
                        self._warn(
                            f"chunk at offset {pos} is corrupt ({exc}); read {order} complete "
                            "chunks"
                        )
                        break
                    self._scan_chunk_defs(records)
                    self._chunks.append(Chunk(start, end, pos, 9 + ln, order))
                    order += 1
            elif op in (OP_DATA_END, OP_FOOTER):
                break
            else:
                fh.seek(ln, 1)
            pos += 9 + ln

    def _scan_chunk_defs(self, buf: bytes) -> None:
        """The schemas and channels defined inside a chunk (a bag without summary)."""
        for op, body, _ in records(buf, f"bag file {self.file}: chunk records"):
            if op == OP_SCHEMA:
                self._schema(buf, body)
            elif op == OP_CHANNEL:
                self._channel(buf, body)

    # public API
    def topics(self) -> dict[str, str]:
        """{topic: message type} of the bag's channels."""
        return {topic: msgtype for topic, msgtype in self._channels.values()}

    def counts(self) -> dict[str, int] | None:
        """Per-topic message counts from metadata.yaml (None without metadata)."""
        if not self.metadata:
            return None
        return {
            t["topic_metadata"]["name"]: t["message_count"]
            for t in self.metadata.get("topics_with_message_count") or []
        }

    def qos(self, name: str) -> list[dict[str, Any]]:
        """The recorded ``offered_qos_profiles`` of topic ``name`` (metadata.yaml, else MCAP)."""
        if self.metadata:
            for t in self.metadata.get("topics_with_message_count") or []:
                if t["topic_metadata"]["name"] == name:
                    qos = t["topic_metadata"].get("offered_qos_profiles")
                    return qos_of(qos, f"bag {self.path}: metadata.yaml: topic {name}")
        for cid, (topic, _) in self._channels.items():
            if topic == name:
                qos = self._channel_meta[cid].get("offered_qos_profiles")
                return qos_of(qos, f"bag file {self.file}: channel {name}")
        raise BagError(
            f"bag {self.path}: expected topic {name} in the bag, found only "
            f"{', '.join(sorted(self.topics())) or 'no topics'}"
        )

    def _read_chunk(self, ck: Chunk, with_index: bool) -> tuple[bytes, bytes]:
        """(the chunk record, followed by its message indexes if ``with_index``; its records,
        decompressed and checked)."""
        self._fh.seek(ck.offset)
        rec = self._fh.read(ck.length + (ck.index_length if with_index else 0))
        if len(rec) < ck.length or rec[0] != OP_CHUNK:
            found = f"{len(rec)} bytes (opcode {rec[:1].hex()})"
            raise BagError(
                f"bag file {self.file}: expected a chunk record of {ck.length} bytes at offset "
                f"{ck.offset}, found {found}"
            )
        return rec, chunk_records(memoryview(rec)[9 : ck.length].tobytes())

    def _load_chunk(self, ck: Chunk, wanted: Wanted) -> list[Message]:
        """The wanted messages of a chunk in log-time order (file order for equal times). With
        the chunk's message indexes (summary) only the wanted channels' records are visited;
        else every record of the chunk."""
        use_index = has_index(ck)
        if use_index and not any(cid in ck.index_offsets for cid in wanted):
            return []  # the chunk holds none of the wanted channels
        rec, buf = self._read_chunk(ck, use_index)
        out = indexed_messages(ck, rec, buf, wanted) if use_index else None
        if out is None:
            out, overrun = scan_messages(buf, wanted)
            if overrun:
                raise BagError(
                    f"bag file {self.file}: chunk at offset {ck.offset}: expected records that "
                    f"end with the chunk, found the last one {overrun} bytes beyond it"
                )
        if out:  # sorted by log time
            check_times(ck, out[0][0], out[-1][0])
        return out

    def messages(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """``(topic, msgtype, log_time_ns, data)`` of ``topics`` (None: all) in log-time order."""
        for batch in self.message_batches(topics):
            for t, _pos, topic, msgtype, data in batch:
                yield topic, msgtype, t, data

    def message_batches(self, topics: Iterable[str] | None = None) -> Iterator[list[Message]]:
        """What :meth:`messages` yields, a chunk (or a cluster of chunks with overlapping time
        ranges) at a time: non-empty lists of ``(log_time_ns, offset, topic, msgtype, data)`` in
        log-time order (``offset``: of the record in its chunk)."""
        wanted = self._wanted(topics)
        if self._parts:
            yield from self._split_batches(topics)
            return
        try:
            for cluster in clusters(self._chunks):
                msgs = self._cluster_messages(cluster, wanted)
                if msgs:
                    yield msgs
        except (struct.error, UnicodeDecodeError) as exc:
            raise BagError(
                f"bag file {self.file}: expected complete chunk records, found corrupt data ({exc})"
            ) from None

    def column_batches(self, topics: Sequence[str]) -> Iterator[Columns]:
        """What :meth:`message_batches` yields for ``topics``, by topic: for each batch,
        ``(columns, order)`` with ``columns[i] = (log times int64, payloads)`` of ``topics[i]``'s
        messages and ``order`` the indices into their concatenation in the batch's log-time order
        (the order :meth:`message_batches` gives). A chunk whose message indexes are sound is read
        with numpy, a record header check per message instead of a Python step; other chunks and
        clusters of overlapping chunks go through :meth:`message_batches`' path."""
        topics = list(topics)
        wanted = self._wanted(topics)
        col_of = {name: k for k, name in enumerate(topics)}
        if self._parts:
            for batch in self._split_batches(topics):
                yield regroup(batch, col_of)
            return
        try:
            for cluster in clusters(self._chunks):
                got = (
                    self._indexed_columns(cluster[0], wanted, col_of) if len(cluster) == 1 else None
                )
                if got is None:  # the general path, regrouped by topic
                    got = regroup(self._cluster_messages(cluster, wanted), col_of)
                if len(got[1]):
                    yield got
        except (struct.error, UnicodeDecodeError) as exc:
            raise BagError(
                f"bag file {self.file}: expected complete chunk records, found corrupt data ({exc})"
            ) from None

    def _wanted(self, topics: Iterable[str] | None) -> dict[int, tuple[str, str]]:
        """The channels of ``topics`` (None: all), id -> (topic, msgtype); refuses unknown "
        "topics."""
        if self._fh is None:
            raise BagError(f"bag {self.path}: expected an open reader, found it closed")
        if topics is None:
            return dict(self._channels)
        topics = set(topics)
        missing = topics - set(self.topics())
        if missing:
            raise BagError(
                f"bag {self.path}: expected topics {', '.join(sorted(missing))}, found only "
                f"{', '.join(sorted(self.topics())) or 'no topics'}"
            )
        return {cid: v for cid, v in self._channels.items() if v[0] in topics}

    def _cluster_messages(
        self, cluster: list[Chunk], wanted: dict[int, tuple[str, str]]
    ) -> list[tuple[int, int, str, str, bytes]]:
        if len(cluster) == 1:
            return self._load_chunk(cluster[0], wanted)
        msgs = []
        for ck in sorted(cluster, key=lambda c: c.order):
            msgs.extend(self._load_chunk(ck, wanted))
        msgs.sort(key=_log_time)  # stable: equal times keep chunk then file order
        return msgs

    def _indexed_columns(self, ck: Chunk, wanted: Wanted, col_of: dict[str, int]) -> Columns | None:
        """:meth:`column_batches` of one chunk through its message indexes with numpy; None when
        the indexes are missing or do not match the records (the caller takes the general path)."""
        if not has_index(ck):
            return None
        if not any(cid in ck.index_offsets for cid in wanted):
            return empty_columns(len(col_of))
        rec, buf = self._read_chunk(ck, True)
        return indexed_columns(ck, rec, buf, wanted, col_of)

    def _split_batches(
        self, topics: Iterable[str] | None, size: int = 65536
    ) -> Iterator[list[Message]]:
        """The messages of a split bag's files merged in log-time order (equal times: file
        order), in batches of ``size``."""
        streams = []
        for k, part in enumerate(self._parts):
            mine = None if topics is None else [t for t in topics if t in part.topics()]
            if mine == []:
                continue
            streams.append(
                ((t, k, pos, topic, typ, data) for b in part.message_batches(mine)
                 for t, pos, topic, typ, data in b)
            )  # fmt: skip
        batch: list[Message] = []
        for t, _k, pos, topic, typ, data in heapq.merge(*streams, key=lambda m: (m[0], m[1])):
            batch.append((t, pos, topic, typ, data))
            if len(batch) >= size:
                yield batch
                batch = []
        if batch:
            yield batch

    def close(self) -> None:
        """Close the file(s) (idempotent)."""
        for part in self._parts:
            part.close()
        if self._parts:
            self._fh = None
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
