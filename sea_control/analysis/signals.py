"""Streaming extraction of signals and per-topic statistics from a bag.

One pass over :meth:`sea_control.bagio.BagReader.messages` fills, per
per-sample topic of the contract, column arrays of its symbols (float64),
the sample index k (from ``header.stamp``, the contract's sequence number) and
the receive time; raw bytes are never kept. Per-sample JointState messages are
decoded by :func:`decode_joint_state` (a small CDR reader, ~10x faster than
generic deserialisation and tolerant of the trailing padding bytes rclpy
leaves); the other types go through rclpy when it is importable, else rosbags.

Examples
--------
>>> import struct
>>> b = b"\\x00\\x01\\x00\\x00" + struct.pack("<iI", 1, 5) + struct.pack("<I", 1) + b"\\x00" + bytes(3)
>>> b += struct.pack("<I", 0) + struct.pack("<I", 1) + struct.pack("<d", 2.5) + struct.pack("<II", 0, 0)
>>> decode_joint_state(b)
(1000000005, [2.5], [], [])
"""
from __future__ import annotations

import struct
import sys
import time
from array import array
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np

from sea_control.bagio import BagError, BagReader
from sea_control.contract import Contract, Topic

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def decode_joint_state(data: bytes) -> Tuple[int, List[float], List[float], List[float]]:
    """``(stamp_ns, position, velocity, effort)`` of a little-endian CDR sensor_msgs/msg/JointState."""
    if data[1] != 1:
        raise ValueError("big-endian CDR is not supported")
    o = 4
    sec, nsec = _STAMP.unpack_from(data, o)
    o += 8
    (n,) = _U32.unpack_from(data, o)           # frame_id
    o += 4 + n
    o = 4 + ((o - 4 + 3) & ~3)
    (cnt,) = _U32.unpack_from(data, o)         # name[]
    o += 4
    for _ in range(cnt):
        o = 4 + ((o - 4 + 3) & ~3)
        (n,) = _U32.unpack_from(data, o)
        o += 4 + n
    out: List[List[float]] = []
    for _ in range(3):                         # position, velocity, effort
        o = 4 + ((o - 4 + 3) & ~3)
        (cnt,) = _U32.unpack_from(data, o)
        o += 4
        if cnt:
            o = 4 + ((o - 4 + 7) & ~7)
            out.append(list(struct.unpack_from(f"<{cnt}d", data, o)))
            o += 8 * cnt
        else:
            out.append([])
    return sec * 1_000_000_000 + nsec, out[0], out[1], out[2]


def deserialize(data: bytes, msgtype: str) -> Any:
    """A message object of ``msgtype`` (rclpy if importable, else rosbags' Jazzy typestore)."""
    try:
        from rclpy.serialization import deserialize_message
        from sea_control.contract import msg_class
        return deserialize_message(data, msg_class(msgtype))
    except ImportError:
        from rosbags.typesys import Stores, get_typestore
        ts = get_typestore(Stores.ROS2_JAZZY)
        md = ts.get_msgdef(msgtype)
        return md.deserialize_cdr_le(data[4:], 0, md.cls, ts)[0]


@dataclass
class TopicStats:
    """Counts, drops and timing of one topic (times in s, k = sample index)."""

    count: int = 0
    dds_seq_gaps: int = 0
    dds_seq_missing: int = 0
    k_first: Optional[int] = None
    k_last: Optional[int] = None
    k_missing: int = 0
    k_duplicates: int = 0
    k_gaps: List[Tuple[int, int]] = field(default_factory=list)
    _last_seq: int = 0
    _last_k: Optional[int] = None
    _recv: array = field(default_factory=lambda: array("q"))

    def add(self, seq: int, k: Optional[int], recv_ns: int) -> None:
        self.count += 1
        if seq and self._last_seq and seq > self._last_seq + 1:
            self.dds_seq_gaps += 1
            self.dds_seq_missing += seq - self._last_seq - 1
        if seq:
            self._last_seq = seq
        self._recv.append(recv_ns)
        if k is None:
            return
        if self.k_first is None:
            self.k_first = k
        if self._last_k is not None:
            if k == self._last_k:
                self.k_duplicates += 1
            elif k > self._last_k + 1:
                self.k_missing += k - self._last_k - 1
                if len(self.k_gaps) < 20:
                    self.k_gaps.append((self._last_k, k))
        self._last_k = k if self._last_k is None else max(k, self._last_k)
        self.k_last = self._last_k

    def summary(self) -> Dict[str, Any]:
        r = np.diff(np.frombuffer(self._recv, dtype=np.int64)) * 1e-9 if len(self._recv) > 1 else np.zeros(0)
        q = (lambda p: float(np.percentile(r, p)) if r.size else float("nan"))
        return {"count": self.count, "dds_sequence_gaps": self.dds_seq_gaps, "dds_sequence_missing": self.dds_seq_missing,
                "k_first": self.k_first, "k_last": self.k_last, "k_missing": self.k_missing,
                "k_duplicates": self.k_duplicates, "k_gaps_first": [list(g) for g in self.k_gaps],
                "receive_interval_p50_s": q(50), "receive_interval_p99_s": q(99),
                "receive_interval_max_s": float(r.max()) if r.size else float("nan")}

    def intervals_s(self) -> np.ndarray:
        return np.diff(np.frombuffer(self._recv, dtype=np.int64)) * 1e-9


@dataclass
class Signals:
    """Per-sample columns of one topic: ``k`` (sample index), ``recv_ns`` and ``values[symbol]``."""

    k: np.ndarray
    recv_ns: np.ndarray
    values: Dict[str, np.ndarray]

    def at(self, symbol: str) -> np.ndarray:
        return self.values[symbol]


class _Columns:
    def __init__(self, topic: Topic) -> None:
        self.topic = topic
        self.k = array("q")
        self.recv = array("q")
        self.cols = {s: array("d") for s in topic.symbols()}
        self.bad = 0
        self.last_k: Optional[int] = None

    def add(self, k: int, recv: int, arrays: Tuple[List[float], List[float], List[float]]) -> None:
        if self.last_k is not None and k <= self.last_k:
            return  # a re-sent or out-of-order sample: kept once (counted in TopicStats.k_duplicates)
        by = dict(zip(("position", "velocity", "effort"), arrays))
        vals = []
        for fname, f in self.topic.fields.items():
            a = by.get(fname, [])
            if len(a) != len(f.symbols):
                self.bad += 1
                return
            vals.extend(zip(f.symbols, a))
        self.last_k = k
        self.k.append(k)
        self.recv.append(recv)
        for s, v in vals:
            self.cols[s].append(v)

    def freeze(self) -> Signals:
        return Signals(np.frombuffer(self.k, dtype=np.int64).copy(), np.frombuffer(self.recv, dtype=np.int64).copy(),
                       {s: np.frombuffer(c, dtype=np.float64).copy() for s, c in self.cols.items()})


def _progress(total: int) -> Callable[[int], None]:
    """A progress bar on stderr when it is a terminal, else nothing."""
    if not sys.stderr.isatty() or total <= 0:
        return lambda n: None
    state = {"t": 0.0}

    def show(n: int) -> None:
        now = time.monotonic()
        if now - state["t"] < 0.2 and n < total:
            return
        state["t"] = now
        frac = min(1.0, n / total)
        bar = "#" * int(40 * frac)
        sys.stderr.write(f"\r[{bar:<40s}] {100 * frac:5.1f}% {n}/{total} messages")
        if n >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def extract(reader: BagReader, contract: Contract, dt_ns: int, keep_other: Tuple[str, ...] = ("/diagnostics", "/parameter_events"),
            progress: bool = True) -> Tuple[Dict[str, Signals], Dict[str, TopicStats], Dict[str, List[Any]]]:
    """One streaming pass: per-sample columns, per-topic stats, and the decoded ``keep_other`` messages.

    Raises BagError when a per-sample topic holds messages that do not match
    the contract's field layout (naming the topic).
    """
    cols: Dict[str, _Columns] = {}
    stats: Dict[str, TopicStats] = {n: TopicStats() for n in reader.topics}
    # DDS sequence numbers count per publisher: only single-publisher topics can show gaps
    multi = {n for n, t in contract.topics.items() if t.publisher == "*"} | {n for n in reader.topics if n not in contract.topics}
    other: Dict[str, List[Any]] = {n: [] for n in keep_other}
    show = _progress(reader.recovery.messages if progress else 0)
    i = 0
    for m in reader.messages():
        i += 1
        if i % 5000 == 0:
            show(i)
        t = contract.topics.get(m.topic)
        k = None
        if t is not None and t.per_sample and m.msgtype == "sensor_msgs/msg/JointState":
            try:
                stamp, pos, vel, eff = decode_joint_state(m.data)
            except (struct.error, ValueError, IndexError) as e:
                raise BagError(f"{m.topic}: a message is not a valid sensor_msgs/msg/JointState ({e})") from None
            k = stamp // dt_ns if dt_ns > 0 else None
            c = cols.get(m.topic)
            if c is None:
                c = cols[m.topic] = _Columns(t)
            c.add(k if k is not None else -1, m.log_time_ns, (pos, vel, eff))
        elif m.topic in other:
            other[m.topic].append((m.log_time_ns, deserialize(m.data, m.msgtype)))
        stats[m.topic].add(0 if m.topic in multi else m.sequence, k, m.log_time_ns)
    show(reader.recovery.messages)
    sig = {}
    for name, c in cols.items():
        if c.bad and not len(c.k):
            exp = "; ".join(f"{f}: {len(v.symbols)} ({', '.join(v.symbols)})" for f, v in c.topic.fields.items())
            raise BagError(f"{name}: no message matches the contract's layout (expected {exp})")
        sig[name] = c.freeze()
    return sig, stats, other
