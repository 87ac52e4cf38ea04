"""rosbag2-compatible MCAP bags: a crash-tolerant writer and a streaming, recovering reader.

No rclpy import: the writer takes already-serialised CDR bytes (as an rclpy
``raw=True`` subscription delivers them) and stores them as they are, so
recording never re-serialises. The bag is a rosbag2 directory::

    BAG/metadata.yaml      rosbag2 metadata, version 9, storage_identifier mcap
    BAG/BAG.mcap           profile "ros2", schemas "ros2msg", channel metadata
                           "offered_qos_profiles" (YAML, v9 layout)

and is read by ``ros2 bag``, rosbags and the mcap tools alike.

Crash tolerance
---------------
Chunks are small (``chunk_size``, default 64 KiB) and :meth:`BagWriter.maybe_flush`
closes the open chunk and flushes the file every ``flush_period_s`` (default
0.05 s). A SIGKILL therefore loses at most the last flush period plus one
callback: measured in ``test/test_recorder.py``. ``metadata.yaml`` is written at
open and rewritten every ``metadata_period_s`` (2 s) with the counts so far, so a killed bag is
still a recognisable rosbag2 directory; :class:`BagReader` ignores its stale
counts and recovers every complete chunk of the MCAP file.

Parameters
----------
Recorded parameters are MCAP *metadata* records named
``sea_control.parameters`` whose entries map a node name to a JSON object
``{param: value}``; later records update earlier ones. Runtime changes travel
on the ``/parameter_events`` topic (rcl_interfaces/msg/ParameterEvent), which
the recorder records like any other topic. At close the merged parameters are
also written to ``metadata.yaml`` ``custom_data["sea_control.parameters"]``.

Message records carry ``log_time`` = receive time and ``publish_time`` =
source time (ns, wall clock), and ``sequence`` = the publisher's DDS
publication sequence number (0 when unknown), from which drops are counted.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp()) / "bag"
>>> w = BagWriter(d).open()
>>> cid = w.add_topic("/x", "std_msgs/msg/Float64", {"reliability": "reliable", "depth": 100})
>>> w.write(cid, b"\\x00\\x01\\x00\\x00" + bytes(8), 1000, sequence=1)
>>> w.close()
>>> r = BagReader(d)
>>> r.topics["/x"].msgtype, r.topics["/x"].count, r.recovery.complete
('std_msgs/msg/Float64', 1, True)
"""
from __future__ import annotations

import json
import os
import struct
import threading
import time
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, Dict, Iterable, Iterator, List, Mapping, NamedTuple, Optional, Tuple, Union

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Metadata, Schema
from mcap import stream_reader as _sr
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer as McapWriter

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


def qos_v9(qos: Mapping[str, Any]) -> Dict[str, Any]:
    """A rosbag2 v9 ``offered_qos_profiles`` entry from a partial dict (history, depth, reliability, durability)."""
    return {
        "history": str(qos.get("history", "keep_last")),
        "depth": int(qos.get("depth", 10)),
        "reliability": str(qos.get("reliability", "reliable")),
        "durability": str(qos.get("durability", "volatile")),
        "deadline": dict(_INF), "lifespan": dict(_INF), "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INF), "avoid_ros_namespace_conventions": False,
    }


_TYPESTORE = None


def _msgdef(msgtype: str) -> Tuple[str, str]:
    """(ros2msg definition text, RIHS01 hash) of a common_interfaces type, from rosbags' Jazzy typestore."""
    global _TYPESTORE
    from rosbags.typesys import Stores, get_typestore
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    try:
        text, _ = _TYPESTORE.generate_msgdef(msgtype, ros_version=2)
        return text, _TYPESTORE.hash_rihs01(msgtype)
    except Exception as e:  # rosbags raises several types for unknown names
        raise BagError(f"message type {msgtype!r} is unknown: expected a ROS 2 Jazzy common_interfaces type ({e})") from None


@dataclass
class _Topic:
    name: str
    msgtype: str
    qos: Dict[str, Any]
    channel_id: int
    digest: str
    count: int = 0


class BagWriter:
    """rosbag2 (v9, MCAP) writer of serialised messages, flushed on a timer, never lost on an exception.

    Use ``open()`` then ``try: ... finally: close()``: :meth:`close` always
    finishes the file (unlike ``with rosbags.Writer(...)``, which aborts it on
    any exception or Ctrl-C).

    Parameters
    ----------
    path : str or Path
        Bag directory to create (must not exist).
    chunk_size : int
        MCAP chunk size in bytes (a SIGKILL loses at most the open chunk).
    flush_period_s : float
        Longest time in seconds that written data may stay in memory.
    compression : {"zstd", "lz4", "none"}
        Per-chunk compression.
    """

    def __init__(self, path: Union[str, Path], *, chunk_size: int = 64 * 1024, flush_period_s: float = 0.05,
                 compression: str = "zstd") -> None:
        self.path = Path(path)
        self.mcap_path = self.path / f"{self.path.name}.mcap"
        self.chunk_size = int(chunk_size)
        self.flush_period_s = float(flush_period_s)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise BagError(f"compression {compression!r} is not supported: expected one of zstd, lz4, none")
        self._compression = comp[compression]
        self._topics: Dict[str, _Topic] = {}
        self._schemas: Dict[str, int] = {}
        self._params: Dict[str, Dict[str, Any]] = {}
        self._mcap: Optional[McapWriter] = None
        self._file: Any = None
        self._lock = threading.Lock()
        self._t_first: Optional[int] = None
        self._t_last = 0
        self._last_flush = time.monotonic()
        self._last_meta = self._last_flush
        #: metadata.yaml is rewritten with the counts so far at most this often [s] (it costs ~10 ms)
        self.metadata_period_s = 2.0
        self.custom_data: Dict[str, str] = {}

    # -- life cycle -------------------------------------------------------
    def open(self) -> "BagWriter":
        """Create the bag directory and start the MCAP file; raises BagError if it exists."""
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagError(f"bag {self.path} exists already: expected a new directory (not overwriting)") from None
        self._file = open(self.mcap_path, "wb")
        self._mcap = McapWriter(self._file, chunk_size=self.chunk_size, compression=self._compression)
        self._mcap.start(profile="ros2", library="sea_control.bagio")
        self._write_metadata_yaml()
        return self

    @property
    def is_open(self) -> bool:
        return self._mcap is not None

    def close(self) -> None:
        """Finish the MCAP summary and write the final metadata.yaml. Idempotent."""
        with self._lock:
            if self._mcap is None:
                return
            meta = self._metadata()
            if self._params:
                self.custom_data[PARAMS_METADATA] = json.dumps(self._params, sort_keys=True)
                meta["custom_data"] = dict(self.custom_data)
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)})
            self._mcap.finish()
            self._file.close()
            self._mcap = None
            self._write_metadata_yaml(meta)

    # -- content ----------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, qos: Optional[Mapping[str, Any]] = None,
                  serialization_format: str = "cdr") -> int:
        """Register a topic (a rosbag2 connection) and return its channel id."""
        with self._lock:
            self._require_open()
            if name in self._topics:
                t = self._topics[name]
                if t.msgtype != msgtype:
                    raise BagError(f"topic {name} already registered as {t.msgtype}, not {msgtype}")
                return t.channel_id
            text, digest = _msgdef(msgtype)
            if msgtype not in self._schemas:
                self._schemas[msgtype] = self._mcap.register_schema(msgtype, "ros2msg", text.encode())
            q = [qos_v9(qos or {})]
            cid = self._mcap.register_channel(name, serialization_format, self._schemas[msgtype],
                                              {"offered_qos_profiles": yaml.safe_dump(q, sort_keys=False).strip()})
            self._topics[name] = _Topic(name, msgtype, q[0], cid, digest)
            return cid

    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: Optional[int] = None,
              sequence: int = 0) -> None:
        """Append one serialised message (stored byte for byte)."""
        with self._lock:
            self._require_open()
            self._mcap.add_message(channel_id, log_time_ns, bytes(data),
                                   publish_time_ns if publish_time_ns is not None else log_time_ns,
                                   sequence=int(sequence) & 0xFFFFFFFF)
            self._by_id(channel_id).count += 1
            if self._t_first is None:
                self._t_first = log_time_ns
            self._t_last = max(self._t_last, log_time_ns)
        self.maybe_flush()

    def record_parameters(self, node: str, params: Mapping[str, Any]) -> None:
        """Record the parameters in effect of ``node`` (merged into earlier records) and flush."""
        with self._lock:
            self._require_open()
            self._params.setdefault(node, {}).update(params)
            self._mcap.add_metadata(PARAMS_METADATA, {node: json.dumps(dict(params), sort_keys=True, default=str)})
        self.flush()

    def maybe_flush(self) -> None:
        """Flush if the last flush is older than ``flush_period_s``."""
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk, push it to the OS and refresh metadata.yaml's counts."""
        with self._lock:
            self._last_flush = time.monotonic()
            if self._mcap is None:
                return
            self._mcap.flush()
            if self._last_flush - self._last_meta >= self.metadata_period_s:
                self._write_metadata_yaml()

    # -- helpers ----------------------------------------------------------
    def _require_open(self) -> None:
        if self._mcap is None:
            raise BagError(f"bag {self.path} is not open: call open() first (or it was closed)")

    def _by_id(self, cid: int) -> _Topic:
        for t in self._topics.values():
            if t.channel_id == cid:
                return t
        raise BagError(f"channel id {cid} is not registered in bag {self.path}")

    def _metadata(self) -> Dict[str, Any]:
        start = self._t_first or 0
        dur = max(0, self._t_last - start)
        n = sum(t.count for t in self._topics.values())
        return {
            "version": 9, "storage_identifier": "mcap",
            "duration": {"nanoseconds": dur}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": n,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": [t.qos], "type_description_hash": t.digest},
                 "message_count": t.count} for t in self._topics.values()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [self.mcap_path.name],
            "files": [{"path": self.mcap_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": dur}, "message_count": n}],
            "custom_data": dict(self.custom_data) or None, "ros_distro": "jazzy",
        }

    def _write_metadata_yaml(self, meta: Optional[Dict[str, Any]] = None) -> None:
        self._last_meta = time.monotonic()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.dump({"rosbag2_bagfile_information": meta or self._metadata()}, Dumper=_Dumper,
                                 sort_keys=False))
        os.replace(tmp, self.path / "metadata.yaml")


# ---------------------------------------------------------------- reading
@dataclass
class TopicInfo:
    """One topic of a bag as found in the MCAP file."""

    name: str
    msgtype: str
    channel_ids: List[int]
    qos: List[Dict[str, Any]]
    count: int = 0


@dataclass
class Recovery:
    """What a read recovered: ``complete`` False for a truncated or damaged file."""

    complete: bool = True
    chunks_read: int = 0
    messages: int = 0
    bytes_total: int = 0
    bytes_read: int = 0
    last_log_time_ns: int = 0
    reason: str = ""
    metadata_counts: Dict[str, int] = field(default_factory=dict)

    @property
    def bytes_lost(self) -> int:
        return max(0, self.bytes_total - self.bytes_read)

    def describe(self) -> str:
        if self.complete:
            return f"complete: {self.messages} messages in {self.chunks_read} chunks"
        return (f"TRUNCATED ({self.reason}): recovered {self.messages} messages in {self.chunks_read} complete "
                f"chunks ({self.bytes_read} of {self.bytes_total} bytes); {self.bytes_lost} bytes after the last "
                f"complete chunk were lost")

    def as_dict(self) -> Dict[str, Any]:
        return {"complete": self.complete, "chunks_read": self.chunks_read, "messages_recovered": self.messages,
                "bytes_total": self.bytes_total, "bytes_read": self.bytes_read, "bytes_lost": self.bytes_lost,
                "last_log_time_ns": self.last_log_time_ns, "reason": self.reason,
                "metadata_yaml_counts": self.metadata_counts}


class BagMessage(NamedTuple):
    """One recorded message: topic, type, receive and source time [ns], DDS sequence number, CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


def _find_mcap(path: Path) -> Tuple[Path, Optional[Dict[str, Any]]]:
    if not path.exists():
        raise BagError(f"bag {path} does not exist: expected a rosbag2 directory or a .mcap file")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not a bag: expected a rosbag2 directory or a .mcap file")
        meta_file = path.parent / "metadata.yaml"
    else:
        meta_file = path / "metadata.yaml"
    meta = None
    if meta_file.exists():
        try:
            meta = (yaml.safe_load(meta_file.read_text()) or {}).get("rosbag2_bagfile_information")
        except yaml.YAMLError as e:
            raise BagError(f"{meta_file} is not valid YAML: {e}") from None
    if path.is_file():
        return path, meta
    if meta is not None and meta.get("storage_identifier") not in (None, "mcap"):
        raise BagError(f"bag {path} uses storage {meta.get('storage_identifier')!r}: expected mcap")
    files = [path / f for f in (meta or {}).get("relative_file_paths", [])] or sorted(path.glob("*.mcap"))
    files = [f for f in files if f.exists()]
    if not files:
        raise BagError(f"bag {path} holds no .mcap file: expected a rosbag2 MCAP bag")
    return files[0], meta


class BagReader:
    """Stream a rosbag2 MCAP bag (directory or bare ``.mcap``), recovering a truncated file.

    Opening scans the file once for schemas, channels and parameter metadata
    (decompressing nothing it does not need); :meth:`messages` streams again.
    ``recovery`` reports whether the file was complete, and if not, how much
    was recovered (every complete chunk) and lost.
    """

    def __init__(self, path: Union[str, Path]) -> None:
        self.path = Path(path)
        self.mcap_path, self.metadata = _find_mcap(self.path)
        self.topics: Dict[str, TopicInfo] = {}
        self.parameters: Dict[str, Dict[str, Any]] = {}
        self.recovery = Recovery(bytes_total=self.mcap_path.stat().st_size)
        for t in (self.metadata or {}).get("topics_with_message_count", []) or []:
            self.recovery.metadata_counts[t["topic_metadata"]["name"]] = int(t.get("message_count", 0))
        self._channels: Dict[int, Tuple[str, str]] = {}
        for _ in self._scan(None, count_only=True):
            pass

    def _scan(self, wanted: Optional[set], count_only: bool = False) -> Iterator[BagMessage]:
        schemas: Dict[int, str] = {}
        rec = Recovery(bytes_total=self.recovery.bytes_total, metadata_counts=self.recovery.metadata_counts)
        counts: Dict[int, int] = {}
        chans = self._channels
        with open(self.mcap_path, "rb") as f:
            if f.read(8) != b"\x89MCAP0\r\n":
                raise BagError(f"{self.mcap_path} is not a readable MCAP file (no MCAP magic at its start)")
            footer = False
            try:
                while True:
                    hdr = f.read(9)
                    if len(hdr) < 9:
                        raise EOFError("file ends inside a record header")
                    op = hdr[0]
                    (ln,) = _U64.unpack_from(hdr, 1)
                    if ln > (1 << 31):
                        raise ValueError(f"record length {ln} is implausible")
                    if op == 0x07:          # message index: not needed to stream
                        f.seek(ln, 1)
                        if f.tell() > rec.bytes_total:
                            raise EOFError("file ends inside a message index")
                        continue
                    body = f.read(ln)
                    if len(body) < ln:
                        raise EOFError("file ends inside a record")
                    if op == 0x06:
                        try:
                            data = _decompress(_chunk(body))
                        except Exception as e:  # CRC or decompression failure: damaged from here on
                            rec.complete, rec.reason = False, f"damaged chunk ({e})"
                            break
                        rec.chunks_read += 1
                        o, n = 0, len(data)
                        while o < n:
                            op2 = data[o]
                            (ln2,) = _U64.unpack_from(data, o + 1)
                            bo = o + 9
                            if op2 == 0x05:
                                cid, seq, lt, pt = _MSG_HDR.unpack_from(data, bo)
                                rec.messages += 1
                                counts[cid] = counts.get(cid, 0) + 1
                                if lt > rec.last_log_time_ns:
                                    rec.last_log_time_ns = lt
                                if not count_only:
                                    topic, mtype = chans.get(cid, ("", ""))
                                    if wanted is None or topic in wanted:
                                        yield BagMessage(topic, mtype, lt, pt, seq, data[bo + 22: bo + ln2])
                            elif op2 in (0x03, 0x04):
                                self._meta_record(_record(data[o: bo + ln2]), schemas, count_only)
                            o = bo + ln2
                    elif op in (0x03, 0x04, 0x0C):
                        self._meta_record(_record(hdr + body), schemas, count_only)
                    elif op == 0x02:
                        footer = True
                        break
                    rec.bytes_read = f.tell()
                if footer:
                    rec.bytes_read = rec.bytes_total
            except (McapError, struct.error, EOFError, StopIteration, ValueError, KeyError, UnicodeDecodeError) as e:
                if rec.messages == 0 and rec.chunks_read == 0 and not self._channels:
                    raise BagError(f"{self.mcap_path} is not a readable MCAP file ({e})") from None
                rec.reason = rec.reason or (f"file ends inside a record (no summary/footer)" if isinstance(e, EOFError)
                                            else f"damaged record ({type(e).__name__}: {e})")
            if not footer:
                rec.complete = False
                rec.reason = rec.reason or "no footer"
        if count_only:
            for t in self.topics.values():
                t.count = sum(counts.get(c, 0) for c in t.channel_ids)
            self.recovery = rec

    def _meta_record(self, r: Any, schemas: Dict[int, str], count_only: bool) -> None:
        if isinstance(r, Schema):
            schemas[r.id] = r.name
        elif isinstance(r, Channel):
            self._add_channel(r, schemas)
        elif isinstance(r, Metadata) and r.name == PARAMS_METADATA and count_only:
            for node, js in r.metadata.items():
                try:
                    self.parameters.setdefault(node, {}).update(json.loads(js))
                except json.JSONDecodeError:
                    pass

    def _add_channel(self, ch: Channel, schemas: Mapping[int, str]) -> None:
        mtype = schemas.get(ch.schema_id, "")
        self._channels[ch.id] = (ch.topic, mtype)
        try:
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]") or []
        except yaml.YAMLError:
            qos = []
        t = self.topics.get(ch.topic)
        if t is None:
            self.topics[ch.topic] = TopicInfo(ch.topic, mtype, [ch.id], qos if isinstance(qos, list) else [])
        elif ch.id not in t.channel_ids:
            t.channel_ids.append(ch.id)

    def messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[BagMessage]:
        """Stream the messages (of ``topics`` if given) in file order, stopping at the last complete chunk."""
        return self._scan(set(topics) if topics is not None else None)

    def require(self, expected: Mapping[str, str], what: str = "this analysis") -> None:
        """Raise BagError naming every topic of ``expected`` ({name: type}) that is missing or has another type."""
        missing = [n for n in expected if n not in self.topics or self.topics[n].count == 0]
        wrong = [f"{n} is {self.topics[n].msgtype}, expected {t}" for n, t in expected.items()
                 if n in self.topics and self.topics[n].msgtype != t]
        parts = []
        if missing:
            parts.append("missing topics: " + ", ".join(missing))
        if wrong:
            parts.append("wrong message types: " + "; ".join(wrong))
        if parts:
            have = ", ".join(f"{n} ({t.msgtype})" for n, t in sorted(self.topics.items())) or "none"
            raise BagError(f"bag {self.path} cannot be used for {what}: " + "; ".join(parts) + f". The bag has: {have}")
