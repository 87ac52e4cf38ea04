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
        raise ValueError("chunk CRC mismatch")
    return bytes(data)


class BagError(Exception):
    """A bag cannot be written or read as asked; ``str(err)`` says what, where and what was expected."""
