"""Recovery of a bag whose writer was killed (SIGKILL, power loss): close every MCAP file.

A killed :class:`~hawt_bag.writer.BagWriter` leaves MCAP files without data end, summary and
footer (rosbags refuses them: "Invalid MCAP footer") and a ``metadata.yaml`` of its last flush
(or none). :func:`recover_file` truncates such a file after its last complete record and
appends what the writer would have written at close: data end, a summary (schemas, channels,
statistics, chunk indexes) and the footer; :func:`file_info` gives what ``metadata.yaml``
needs of a file. Both are used by a resumed writer (a restarted recorder continues into the
next file of the same bag) and by :func:`recover_bag` (``hawt recover DIR``).
"""

from __future__ import annotations

import os
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hawt_bag.chunks import chunk_records
from hawt_bag.errors import BagError, BagWarning
from hawt_bag.mcap import (
    CHUNK_HEAD,
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_SCHEMA,
    QQ,
    REC,
    U16,
    U32,
    U64,
    pack_str,
    parse_str,
    record,
)

__all__ = ["FileInfo", "file_info", "recover_bag", "recover_file"]

_KEEP = (OP_HEADER, OP_SCHEMA, OP_CHANNEL, OP_CHUNK, OP_MESSAGE_INDEX)


@dataclass
class FileInfo:
    """What metadata.yaml records of one MCAP file: name, time range [ns], messages per topic."""

    path: str
    start: int | None = None
    end: int | None = None
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        """Messages in the file."""
        return sum(self.counts.values())


@dataclass
class _Scan:
    """What a linear scan of an open MCAP file found, up to its last complete record."""

    end: int = 8
    closed: bool = False
    schemas: list[bytes] = field(default_factory=list)
    channels: list[bytes] = field(default_factory=list)
    chunk_indexes: list[bytes] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)
    span: list[int] = field(default_factory=list)  # [first, last] log time


def _chunk_index(body: bytes, at: tuple[int, int], offsets: list[bytes], idx_len: int) -> bytes:
    """The chunk index record of the chunk record ``body`` at ``at`` (offset, length)."""
    start, end, usize, _crc = CHUNK_HEAD.unpack_from(body, 0)
    comp, p = parse_str(body, 28)
    (csize,) = U64.unpack_from(body, p)
    offs = b"".join(offsets)
    return record(
        OP_CHUNK_INDEX,
        QQ.pack(start, end) + QQ.pack(*at) + U32.pack(len(offs)) + offs + U64.pack(idx_len)
        + pack_str(comp) + QQ.pack(csize, usize),
    )  # fmt: skip


def _count(scan: _Scan, records: bytes, span: tuple[int, int]) -> None:
    pos, n = 0, len(records)
    while pos + 9 <= n:
        op, ln = REC.unpack_from(records, pos)
        if op == OP_MESSAGE:
            (cid,) = U16.unpack_from(records, pos + 9)
            scan.counts[cid] = scan.counts.get(cid, 0) + 1
        pos += 9 + ln
    scan.span = [min([span[0], *scan.span[:1]]), max([span[1], *scan.span[1:]])]


def _scan(fh: Any, size: int) -> _Scan:
    """Scan the records after the magic; stop at a torn or corrupt record or at data end."""
    scan = _Scan()
    pos, pending = 8, None  # pending: (chunk body, offset, length, index offsets, index bytes)
    fh.seek(pos)
    while pos + 9 <= size:
        op, ln = REC.unpack(fh.read(9))
        if op in (OP_DATA_END, OP_FOOTER):
            scan.closed = True
            break
        if op not in _KEEP or pos + 9 + ln > size:
            break
        body = fh.read(ln)
        if op == OP_CHUNK:
            try:
                records = chunk_records(body)
            except BagError:
                break
            if pending is not None:
                scan.chunk_indexes.append(_chunk_index(*pending))
            pending = (body, (pos, 9 + ln), [], 0)
            if CHUNK_HEAD.unpack_from(body, 0)[2]:
                _count(scan, records, QQ.unpack_from(body, 0))
        elif op == OP_MESSAGE_INDEX and pending is not None:
            pending[2].append(body[:2] + U64.pack(pos))
            pending = (pending[0], pending[1], pending[2], pending[3] + 9 + ln)
        elif op in (OP_SCHEMA, OP_CHANNEL):
            (scan.schemas if op == OP_SCHEMA else scan.channels).append(REC.pack(op, ln) + body)
        scan.end = pos = pos + 9 + ln
    if pending is not None:
        scan.chunk_indexes.append(_chunk_index(*pending))
    return scan


def _closing(scan: _Scan) -> bytes:
    """Data end, summary (schemas, channels, statistics, chunk indexes), footer and magic."""
    from hawt_bag.writer import summary_section

    n_channels = max([0, *(U16.unpack_from(c, 9)[0] for c in scan.channels)])
    counts = [0] + [scan.counts.get(cid, 0) for cid in range(1, n_channels + 1)]
    data_end = record(OP_DATA_END, U32.pack(0))
    span = (scan.span[0], scan.span[1]) if scan.span else (None, None)
    records = (scan.schemas, scan.channels, scan.chunk_indexes)
    return data_end + summary_section(scan.end + len(data_end), records, counts, span, None)


def recover_file(path: str | os.PathLike) -> bool:
    """Close an MCAP file left open by a killed writer, in place; True if it was changed.

    The file is cut after its last complete record (a torn chunk at the end is dropped: the
    messages in flight) and given a data end record, a summary (schemas, channels, statistics,
    chunk indexes with their message index offsets) and a footer: rosbags, ``ros2 bag`` and
    :class:`~hawt_bag.reader.BagReader` then read it as any closed file. A file that ends with
    the MCAP magic is left as is; a file without the leading magic is a :class:`BagError`."""
    path = Path(path)
    with open(path, "r+b") as fh:
        size = os.fstat(fh.fileno()).st_size
        if fh.read(8) != MAGIC:
            raise BagError(f"bag file {path}: expected the MCAP magic, found {size} bytes without")
        if size >= 8 + 37:
            fh.seek(size - 8)
            if fh.read(8) == MAGIC:
                return False
        try:
            scan = _scan(fh, size)
        except struct.error:
            scan = _Scan()
        fh.truncate(scan.end)  # also when a data end is there but the footer is torn
        fh.seek(scan.end)
        fh.write(_closing(scan))
        fh.flush()
        os.fsync(fh.fileno())
    return True


def file_info(path: str | os.PathLike) -> FileInfo:
    """Time range and per-topic message counts of one (closed or open) MCAP file."""
    from hawt_bag.reader import BagReader

    path = Path(path)
    info = FileInfo(path.name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)
        with BagReader(path) as reader:
            for topic in reader.topics():
                info.counts[topic] = 0
            for batch in reader.message_batches():
                for t, _pos, topic, _typ, _data in batch:
                    info.counts[topic] += 1
                    info.start = t if info.start is None else min(info.start, t)
                    info.end = t if info.end is None else max(info.end, t)
    return info


def recover_bag(bag_dir: str | os.PathLike) -> list[str]:
    """Close every open MCAP file of ``bag_dir`` and rewrite ``metadata.yaml`` from the files;
    returns the names of the files that were repaired."""
    from hawt_bag.metadata import bag_info_files, topics_of_files, write_metadata

    bag_dir = Path(bag_dir)
    files = sorted(bag_dir.glob("*.mcap"), key=_file_order)
    if not files:
        raise BagError(f"bag {bag_dir}: expected .mcap files to recover, found none")
    repaired = [f.name for f in files if recover_file(f)]
    infos = [file_info(f) for f in files]
    write_metadata(bag_dir, bag_info_files(infos, topics_of_files(files, infos)))
    return repaired


def _file_order(path: Path) -> tuple[int, str]:
    """Split files in rosbag2 order: ``<name>_<k>.mcap`` by k."""
    stem = path.stem
    k = stem.rsplit("_", 1)[-1]
    return (int(k) if k.isdigit() else -1, stem)
