"""Constants, the error type and MCAP record helpers shared by the bag writer and reader."""
from __future__ import annotations

import struct
import zlib
from io import BytesIO
from typing import Any

import yaml
from mcap import stream_reader as _sr
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

PARAMS_METADATA = "sea_control.parameters"
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_INF = {"sec": 9223372036, "nsec": 854775807}


_U64 = struct.Struct("<Q")
_MSG_HDR = struct.Struct("<HIQQ")  # MCAP Message record: channel_id, sequence, log_time, publish_time


def _chunk(body: bytes) -> Chunk:
    """A Chunk from the body of a chunk record (start, end, uncompressed size, crc, compression, records)."""
    start, end, usize, crc = struct.unpack_from("<QQQI", body, 0)
    (cl,) = struct.unpack_from("<I", body, 28)
    comp = body[32:32 + cl].decode()
    (dl,) = _U64.unpack_from(body, 32 + cl)
    o = 40 + cl
    if o + dl > len(body):
        raise ValueError("chunk data exceeds its record")
    return Chunk(compression=comp, data=body[o:o + dl], message_end_time=end, message_start_time=start,
                 uncompressed_crc=crc, uncompressed_size=usize)


def _record(raw: bytes) -> Any:
    """Parse one schema/channel/metadata record (opcode + length + body) with the mcap library."""
    return next(StreamReader(BytesIO(raw), skip_magic=True).records)


def _decompress(chunk: Chunk) -> bytes:
    """Uncompressed records of a chunk, CRC-checked (raises on damage)."""
    if chunk.compression == "zstd":
        data = _sr.zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        data = _sr.lz4.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise BagError(f"unsupported chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError(f"chunk CRC mismatch: its records' CRC-32 is 0x{zlib.crc32(data):08x}, "
                         f"expected the recorded 0x{chunk.uncompressed_crc:08x}")
    return bytes(data)


#: MCAP record opcodes by name (the MCAP specification), for saying which record is damaged.
RECORD_NAMES = {0x01: "header", 0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message", 0x06: "chunk",
                0x07: "message index", 0x08: "chunk index", 0x09: "attachment", 0x0A: "attachment index",
                0x0B: "statistics", 0x0C: "metadata", 0x0D: "metadata index", 0x0E: "summary offset",
                0x0F: "data end"}


def error_text(e: BaseException) -> str:
    """``Type: message`` of a decoder's exception, the type qualified outside the builtins.

    >>> import struct
    >>> try:
    ...     struct.unpack_from("<I", b"ab")
    ... except struct.error as e:
    ...     print(error_text(e))
    struct.error: unpack_from requires a buffer of at least 4 bytes for unpacking 4 bytes at offset 0 (actual buffer size is 2)
    >>> error_text(EOFError())
    'EOFError'
    """
    t = type(e)
    name = t.__name__ if t.__module__ == "builtins" else f"{t.__module__.split('.')[0]}.{t.__name__}"
    return f"{name}: {e}" if str(e) else name


def record_name(op: Any) -> str:
    """``chunk record``, ``record of unknown opcode 0x7a``, or ``record`` (``op`` None: not read)."""
    if op is None:
        return "record"
    return f"{RECORD_NAMES[op]} record" if op in RECORD_NAMES else f"record of unknown opcode 0x{op:02x}"


def record_at(op: Any, pos: int, inner: Any = None) -> str:
    """``the chunk record at byte 1234`` (of the file), or, for a record inside a chunk, ``the message
    record at byte 56 of the decompressed chunk at byte 1234``.

    >>> record_at(0x06, 1234), record_at(0x05, 56, 1234)
    ('the chunk record at byte 1234', 'the message record at byte 56 of the decompressed chunk at byte 1234')
    >>> record_at(0x7a, 9), record_at(None, 9)
    ('the record of unknown opcode 0x7a at byte 9', 'the record at byte 9')
    """
    name = record_name(op)
    if inner is None:
        return f"the {name} at byte {pos}"
    return f"the {name} at byte {pos} of the decompressed chunk at byte {inner}"


class BagError(Exception):
    """A bag cannot be written or read as asked; ``str(err)`` says what, where and what was expected."""
