"""Recovery of a bag whose writer was killed (SIGKILL, power loss): close every MCAP file.

A killed :class:`~hawt_bag.writer.BagWriter` leaves MCAP files without data end, summary and
footer (rosbags refuses them: "Invalid MCAP footer") and a ``metadata.yaml`` of its last flush
(or none). :func:`recover_file` truncates such a file after its last complete record and appends
a data end record and a footer without summary (``summary_start = 0``: readers then scan the
chunks, as the MCAP specification allows); :func:`file_info` gives what ``metadata.yaml``
needs of a file. Both are used by a resumed writer (a restarted recorder continues into the
next file of the same bag) and by :func:`recover_bag` (``hawt recover DIR``).
"""

from __future__ import annotations

import os
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from hawt_bag.chunks import chunk_records
from hawt_bag.errors import BagError, BagWarning
from hawt_bag.mcap import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE_INDEX,
    OP_SCHEMA,
    QQ,
    REC,
    U32,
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


def _closing_records() -> bytes:
    """Data end (no CRC) and a footer without summary (summary start 0, CRC 0), then magic."""
    footer = REC.pack(OP_FOOTER, 20) + QQ.pack(0, 0) + U32.pack(0)
    return record(OP_DATA_END, U32.pack(0)) + footer + MAGIC


def _complete_end(fh: object, size: int) -> tuple[int, bool]:
    """(offset after the last complete, sound record; whether the file is already closed)."""
    pos = 8
    fh.seek(pos)
    while pos + 9 <= size:
        op, ln = REC.unpack(fh.read(9))
        if op in (OP_DATA_END, OP_FOOTER):
            return pos, True
        if op not in _KEEP or pos + 9 + ln > size:
            break
        body = fh.read(ln)
        if op == OP_CHUNK:
            try:
                chunk_records(body)
            except BagError:
                break
        pos += 9 + ln
    return pos, False


def recover_file(path: str | os.PathLike) -> bool:
    """Close an MCAP file left open by a killed writer, in place; True if it was changed.

    The file is cut after its last complete record (a torn chunk at the end is dropped: the
    messages in flight) and given a data end record and a footer. A closed file is left as is;
    a file without the MCAP magic is a :class:`BagError`."""
    path = Path(path)
    with open(path, "r+b") as fh:
        size = os.fstat(fh.fileno()).st_size
        if fh.read(8) != MAGIC:
            raise BagError(f"bag file {path}: expected the MCAP magic, found {size} bytes without")
        tail_ok = False
        if size >= 8 + 37:
            fh.seek(size - 8)
            tail_ok = fh.read(8) == MAGIC
        if tail_ok:
            return False
        try:
            end, _closed = _complete_end(fh, size)
        except struct.error:
            end = 8
        fh.truncate(end)  # also when a data end is there but the footer is torn (``closed``)
        fh.seek(end)
        fh.write(_closing_records())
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
