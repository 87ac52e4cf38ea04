"""Streaming, recovering reader of rosbag2 MCAP bags: see :mod:`sea_control.bagio`."""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, Iterator, List, Mapping, NamedTuple, Optional, Tuple, Union

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Metadata, Schema

from sea_control.bagio.positions import MessagePosition, PositionLookup
from sea_control.bagio.common import (PARAMS_METADATA, BagError, _MSG_HDR, _U64, _chunk, _decompress, _record,
                                      error_text, record_at, record_name)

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
    chunks_damaged: int = 0   # chunks skipped (CRC or decompression failure) with the records after them read on
    bytes_damaged: int = 0
    messages_unknown_channel: int = 0  # messages whose channel record was lost with a damaged chunk (not yielded)
    metadata_problem: str = ""  # why metadata.yaml was ignored ("" if it was read or absent); the MCAP file is what is read

    @property
    def bytes_lost(self) -> int:
        return max(0, self.bytes_total - self.bytes_read) + self.bytes_damaged

    def describe(self) -> str:
        """One line: ``complete: ...``, or the :func:`truncation_text` of :meth:`as_dict`."""
        if self.complete:
            return f"complete: {self.messages} messages in {self.chunks_read} chunks"
        return str(truncation_text(self.as_dict()))

    def as_dict(self) -> Dict[str, Any]:
        return {"complete": self.complete, "chunks_read": self.chunks_read, "messages_recovered": self.messages,
                "bytes_total": self.bytes_total, "bytes_read": self.bytes_read, "bytes_lost": self.bytes_lost,
                "last_log_time_ns": self.last_log_time_ns, "reason": self.reason,
                "chunks_damaged": self.chunks_damaged, "bytes_damaged": self.bytes_damaged,
                "messages_unknown_channel": self.messages_unknown_channel,
                "metadata_yaml_counts": self.metadata_counts, "metadata_yaml_problem": self.metadata_problem}


def truncation_text(rec: Mapping[str, Any]) -> Optional[str]:
    """``TRUNCATED: ...`` from a :meth:`Recovery.as_dict` (as a ``sea_analyze`` summary holds it); None
    for an intact file. The one wording of ``sea_replay``, ``sea_analyze`` and ``report.html``.

    >>> truncation_text({"complete": False, "reason": "no footer", "messages_recovered": 9, "chunks_read": 2,
    ...                  "bytes_lost": 40, "bytes_read": 960, "bytes_total": 1000})
    'TRUNCATED: no footer; recovered 9 messages in 2 complete chunks (960 of 1000 bytes scanned), lost 40 bytes'
    """
    if rec["complete"]:
        return None
    scanned = f" ({rec['bytes_read']} of {rec['bytes_total']} bytes scanned)" if "bytes_total" in rec else ""
    text = (f"TRUNCATED: {rec['reason']}; recovered {rec['messages_recovered']} messages in {rec['chunks_read']} "
            f"complete chunks{scanned}, lost {rec['bytes_lost']} bytes")
    if rec.get("chunks_damaged"):
        text += f"; {rec['chunks_damaged']} damaged chunk(s) of {rec.get('bytes_damaged', 0)} bytes skipped, the rest read"
    if rec.get("messages_unknown_channel"):
        text += f"; {rec['messages_unknown_channel']} messages lost with their channel definitions (in a damaged chunk)"
    return text


#: what a damaged record raises while it is parsed (the file's end inside a record adds EOFError)
_RECORD_ERRORS = (McapError, struct.error, StopIteration, ValueError, KeyError, UnicodeDecodeError)

class BagMessage(NamedTuple):
    """One recorded message: topic, type, receive and source time [ns], DDS sequence number, CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


def load_metadata(meta_file: Path) -> Tuple[Optional[Dict[str, Any]], str]:
    """``(rosbag2_bagfile_information or None, why it is unusable or "")`` of a metadata.yaml.

    The reader needs only the MCAP file, so an unusable metadata.yaml (a power loss while the
    recorder rewrote it, a hand edit) is ignored with the reason, never fatal.

    >>> load_metadata(Path("/no/such/metadata.yaml"))
    (None, '')
    """
    if not meta_file.exists():
        return None, ""
    try:
        doc = yaml.safe_load(meta_file.read_text())
    except yaml.YAMLError as e:
        return None, f"metadata.yaml is not valid YAML ({str(e).splitlines()[0]}): ignored"
    except (OSError, UnicodeDecodeError) as e:
        return None, f"metadata.yaml cannot be read ({e.__class__.__name__}: {e}): ignored"
    meta = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(meta, dict):
        return None, "metadata.yaml holds no rosbag2_bagfile_information mapping: ignored"
    for key, kind in (("relative_file_paths", list), ("topics_with_message_count", list), ("custom_data", dict)):
        if key in meta and meta[key] is not None and not isinstance(meta[key], kind):
            return None, f"metadata.yaml's {key} is not a {kind.__name__}: ignored"
    if any(not isinstance(t, dict) or not isinstance(t.get("topic_metadata"), dict) or "name" not in t["topic_metadata"]
           for t in meta.get("topics_with_message_count") or []):
        return None, "metadata.yaml's topics_with_message_count has an entry without topic_metadata.name: ignored"
    return meta, ""


def find_mcap(path: Path) -> Tuple[Path, Optional[Dict[str, Any]], str]:
    """``(the .mcap file, metadata.yaml's rosbag2_bagfile_information or None, why metadata.yaml was
    ignored or "")`` of a bag path; raises BagError saying why ``path`` is not a readable bag
    (missing, not MCAP, no or several files)."""
    if not path.exists():
        raise BagError(f"bag {path} does not exist: expected a rosbag2 directory or a .mcap file")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not a bag: expected a rosbag2 directory or a .mcap file")
        meta_file = path.parent / "metadata.yaml"
    else:
        meta_file = path / "metadata.yaml"
    meta, problem = load_metadata(meta_file)
    if path.is_file():
        return path, meta, problem
    if meta is not None and meta.get("storage_identifier") not in (None, "mcap"):
        raise BagError(f"bag {path} uses storage {meta.get('storage_identifier')!r}: expected mcap")
    listed = [path / str(f) for f in (meta or {}).get("relative_file_paths") or []]
    files = [f for f in listed if f.exists()] or sorted(path.glob("*.mcap"))   # a renamed file: what is there
    if not files:
        raise BagError(f"bag {path} holds no .mcap file: expected a rosbag2 MCAP bag")
    if len(files) > 1:  # a split bag, or two bags in one directory: reading only the first would lose data
        raise BagError(f"bag {path} holds {len(files)} .mcap files ({', '.join(f.name for f in files[:4])}): expected one "
                       f"(split bags are not read; give the .mcap file itself to read one of them)")
    if listed and files[0] not in listed:
        problem = problem or f"metadata.yaml names {', '.join(f.name for f in listed)}, not found: read {files[0].name}"
    return files[0], meta, problem


class BagReader(PositionLookup):
    """Stream a rosbag2 MCAP bag (directory or bare ``.mcap``), recovering a truncated file.

    Opening scans the file once for schemas, channels and parameter metadata
    (decompressing nothing it does not need); :meth:`messages` streams again.
    ``recovery`` reports whether the file was complete, and if not, how much
    was recovered (every complete chunk) and lost.
    """

    def __init__(self, path: Union[str, Path]) -> None:
        self.path = Path(path)
        self.mcap_path, self.metadata, problem = find_mcap(self.path)
        self.topics: Dict[str, TopicInfo] = {}
        self.parameters: Dict[str, Dict[str, Any]] = {}
        self.recovery = Recovery(bytes_total=self.mcap_path.stat().st_size, metadata_problem=problem)
        for t in (self.metadata or {}).get("topics_with_message_count", []) or []:
            self.recovery.metadata_counts[t["topic_metadata"]["name"]] = int(t.get("message_count", 0))
        self._channels: Dict[int, Tuple[str, str]] = {}
        for _ in self._scan(None, count_only=True):
            pass
        if self.recovery.messages_unknown_channel and self._channels:
            # the channel records of a damaged chunk are repeated in the summary at the end of the
            # file: count again now that they are known (only a damaged file takes this second pass)
            for _ in self._scan(None, count_only=True):
                pass

    def _scan(self, wanted: Optional[set], count_only: bool = False, positions: bool = False) -> Iterator[Any]:
        """Messages in file order (with ``positions``: ``(message, MessagePosition)`` pairs, for :meth:`locate`)."""
        schemas: Dict[int, str] = {}
        rec = Recovery(bytes_total=self.recovery.bytes_total, metadata_counts=self.recovery.metadata_counts,
                       metadata_problem=self.recovery.metadata_problem)
        counts: Dict[int, int] = {}
        per_topic: Dict[str, int] = {}
        chans = self._channels

        def take(buf: bytes, bo: int, end: int) -> Any:
            """The Message record whose body is ``buf[bo:end]`` (in a chunk, or at top level in an
            unchunked file), counted; None if it is not to be yielded."""
            if end - bo < 22:
                raise ValueError(f"a message record of {end - bo} bytes: expected at least 22 (channel id, sequence, "
                                 "log and publish time)")
            cid, seq, lt, pt = _MSG_HDR.unpack_from(buf, bo)
            if cid not in chans:  # its channel record was in a damaged chunk (or its channel id is damaged): unreadable
                rec.messages_unknown_channel += 1
                return None
            rec.messages += 1
            counts[cid] = counts.get(cid, 0) + 1
            if lt > rec.last_log_time_ns:
                rec.last_log_time_ns = lt
            if count_only:
                return None
            topic, mtype = chans[cid]
            if positions:
                per_topic[topic] = per_topic.get(topic, 0) + 1
            if wanted is not None and topic not in wanted:
                return None
            m = BagMessage(topic, mtype, lt, pt, seq, buf[bo + 22: end])
            if positions:   # in a chunk (buf: its decompressed records) or at the file's top level
                inner = buf is not body
                return m, MessagePosition(rec.messages, per_topic[topic], bo - 9 if inner else pos, pos if inner else None)
            return m

        with open(self.mcap_path, "rb") as f:
            if f.read(8) != b"\x89MCAP0\r\n":
                raise BagError(f"{self.mcap_path} is not a readable MCAP file: no MCAP magic at its start "
                               "(expected the 8 bytes 89 4d 43 41 50 30 0d 0a)")
            footer = False
            pos, op, body = 8, None, b""   # the record being read: its byte offset and opcode (None: not read)
            try:
                while True:
                    pos, op = f.tell(), None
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
                        chunk: Optional[Chunk] = None
                        try:
                            chunk = _chunk(body)
                            data = _decompress(chunk)
                        except Exception as e:  # CRC or decompression failure inside an intact record frame:
                            self._damaged_chunk(rec, pos, ln, e, chunk)   # lose this chunk only, go on with the next record
                            rec.bytes_read = f.tell()
                            continue
                        rec.chunks_read += 1
                        o, n = 0, len(data)
                        try:
                            while o < n:
                                op2 = data[o]
                                (ln2,) = _U64.unpack_from(data, o + 1)
                                bo = o + 9
                                if bo + ln2 > n:
                                    raise ValueError(f"record length {ln2} runs past the end of the chunk's {n} bytes")
                                if op2 == 0x05:
                                    m = take(data, bo, bo + ln2)
                                    if m is not None:
                                        yield m
                                elif op2 in (0x03, 0x04):
                                    self._meta_record(_record(data[o: bo + ln2]), schemas, count_only)
                                o = bo + ln2
                        except _RECORD_ERRORS as e:
                            # a damaged record inside a chunk that has no CRC (0: not computed, valid MCAP): the rest
                            # of this chunk is lost, the records before were read, the next chunk is read on
                            rec.chunks_read -= 1
                            self._damaged_chunk(rec, pos, ln, f"{record_at(op2, o, pos)} is damaged ({error_text(e)})", chunk)
                    elif op == 0x05:        # a message outside chunks: an unchunked file (valid MCAP)
                        m = take(body, 0, ln)
                        if m is not None:
                            yield m
                    elif op in (0x03, 0x04, 0x0C):
                        self._meta_record(_record(hdr + body), schemas, count_only)
                    elif op == 0x02:
                        footer = True
                        break
                    rec.bytes_read = f.tell()
                if footer:
                    rec.bytes_read = rec.bytes_total
            except (*_RECORD_ERRORS, EOFError) as e:
                where = record_at(op, pos)
                if isinstance(e, EOFError):
                    where = f"{where} (the file has {rec.bytes_total} bytes)"
                what = error_text(e)
                if rec.messages == 0 and rec.chunks_read == 0 and not self._channels:
                    raise BagError(f"{self.mcap_path} is not a readable MCAP file: {where} is damaged ({what}): expected "
                                   f"a valid MCAP {record_name(op)} there (nothing before it holds a message)") from None
                rec.reason = rec.reason or ("file ends inside a record (no summary/footer)" if isinstance(e, EOFError)
                                            else f"damaged record ({what}): {where}; the rest of the file is not read")
            if not footer:
                rec.complete = False
                rec.reason = rec.reason or "no footer"
        if count_only:
            for t in self.topics.values():
                t.count = sum(counts.get(c, 0) for c in t.channel_ids)
            self.recovery = rec

    @staticmethod
    def _damaged_chunk(rec: Recovery, pos: int, ln: int, e: Any, chunk: Optional[Chunk]) -> None:
        """Count a chunk whose body is damaged (CRC, decompression), its frame intact: it alone is lost."""
        rec.complete = False
        span = "" if chunk is None else f"; its messages were logged {chunk.message_start_time}..{chunk.message_end_time} ns"
        rec.reason = rec.reason or f"damaged chunk at byte {pos} ({e}{span})"
        rec.chunks_damaged += 1
        rec.bytes_damaged += 9 + ln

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
        """Stream the messages (of ``topics`` if given) in file order: a damaged chunk is skipped, and a
        truncated or unframeable rest of the file ends the stream (see ``recovery``)."""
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
