"""MCAP record primitives shared by :mod:`hawt_bag.writer` and :mod:`hawt_bag.reader`.

Opcodes, the :mod:`struct` layouts of the records the bags use, string and map fields, and the
chunk compressors (zstd, lz4 or none), after the MCAP specification (https://mcap.dev/spec).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator

from hawt_bag.errors import BagError

MAGIC = b"\x89MCAP0\r\n"
DEFAULT_CHUNK_SIZE = 768 * 1024  # rosbag2_storage_mcap's default

# MCAP opcodes
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL = 0x01, 0x02, 0x03, 0x04
OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 0x05, 0x06, 0x07, 0x08
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX = 0x0B, 0x0C, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F

REC = struct.Struct("<BQ")  # opcode, length
MSG = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log_time, publish_time
MSG_HEAD = struct.Struct("<BQHIQ")  # opcode, length, channel, sequence, log_time
MSG_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel, records length
HIQQ = struct.Struct("<HIQQ")  # a message body: channel, sequence, log_time, publish_time
CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, CRC
U16 = struct.Struct("<H")
U32 = struct.Struct("<I")
U64 = struct.Struct("<Q")
QQ = struct.Struct("<QQ")


def pack_str(s: str) -> bytes:
    """An MCAP string field: uint32 length, UTF-8 bytes."""
    b = s.encode()
    return U32.pack(len(b)) + b


def pack_map(d: dict[str, str]) -> bytes:
    """An MCAP ``Map<string, string>`` field."""
    body = b"".join(pack_str(k) + pack_str(v) for k, v in d.items())
    return U32.pack(len(body)) + body


def record(op: int, body: bytes) -> bytes:
    """A record: opcode, uint64 length, body."""
    return REC.pack(op, len(body)) + body


def records(buf: bytes, where: str = "chunk records") -> Iterator[tuple[int, int, int]]:
    """(opcode, offset of the body, body length) of each record of ``buf``; BagError if a
    record header is cut short."""
    pos, n = 0, len(buf)
    while pos < n:
        if pos + 9 > n:
            raise BagError(
                f"{where}: expected a 9-byte record header at offset {pos}, found {n - pos} bytes"
            )
        op, ln = REC.unpack_from(buf, pos)
        yield op, pos + 9, ln
        pos += 9 + ln


def parse_str(buf: bytes, pos: int) -> tuple[str, int]:
    """(the string field at ``pos``, the position after it)."""
    (n,) = U32.unpack_from(buf, pos)
    if pos + 4 + n > len(buf):
        raise struct.error("string beyond record end")
    return buf[pos + 4 : pos + 4 + n].decode(), pos + 4 + n


def parse_map(buf: bytes, pos: int) -> tuple[dict[str, str], int]:
    """(the ``Map<string, string>`` field at ``pos``, the position after it)."""
    (n,) = U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        k, pos = parse_str(buf, pos)
        v, pos = parse_str(buf, pos)
        out[k] = v
    return out, end


def compressor(compression: str | None) -> tuple[str, Callable[[bytes], bytes]]:
    """(the chunk compression name as MCAP writes it, the compress function)."""
    name = compression or ""
    if name == "zstd":
        import zstandard

        return name, zstandard.ZstdCompressor(level=1).compress
    if name == "lz4":
        import lz4.frame

        return name, lz4.frame.compress
    if name == "":
        return name, bytes
    raise BagError(f"unsupported compression {compression!r}: expected 'zstd', 'lz4' or None")


_PIECE = 1 << 20  # decompressed bytes produced at a time


def decompress(data: bytes, compression: str, size: int) -> bytes:
    """The ``size`` bytes of a chunk compressed with ``compression`` ('', 'zstd' or 'lz4').

    Decompressed a piece at a time and never beyond ``size`` + one piece: a corrupt size field
    (of the chunk or of the compressed frame) cannot make the reader allocate gigabytes. The
    result is longer or shorter than ``size`` when the data do not match it (the caller checks).
    """
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        pieces = zstandard.ZstdDecompressor().read_to_iter(data, write_size=_PIECE)
    elif compression == "lz4":
        pieces = _lz4_pieces(data)
    else:
        raise BagError(
            f"unsupported chunk compression: expected '', 'zstd' or 'lz4', found {compression!r}"
        )
    out = bytearray()
    for piece in pieces:
        out += piece
        if len(out) > size:
            break
    return bytes(out)


def _lz4_pieces(data: bytes) -> Iterator[bytes]:
    """The decompressed bytes of an LZ4 frame, a piece at a time; BagError if it is cut short."""
    import lz4.frame

    dec = lz4.frame.LZ4FrameDecompressor()
    yield dec.decompress(data, max_length=_PIECE)
    while not dec.eof and not dec.needs_input:
        yield dec.decompress(b"", max_length=_PIECE)
    if not dec.eof:
        raise BagError("lz4 frame: expected a complete frame, found it cut short")
