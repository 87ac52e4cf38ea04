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


def _layout(data: bytes) -> Optional[Tuple[int, bytes, int, struct.Struct, Tuple[int, int, int], List[Tuple[int, int]]]]:
    """Fixed layout of a JointState message, for messages of the same length and names."""
    o = 16 + _U32.unpack_from(data, 12)[0]
    o = 4 + ((o - 4 + 3) & ~3)
    (cnt,) = _U32.unpack_from(data, o)
    o += 4
    for _ in range(cnt):
        o = 4 + ((o - 4 + 3) & ~3)
        o += 4 + _U32.unpack_from(data, o)[0]
    fmt, start, prev, counts, checks = "<", None, None, [], []
    for _ in range(3):
        o = 4 + ((o - 4 + 3) & ~3)
        (n,) = _U32.unpack_from(data, o)
        checks.append((o, n))
        o += 4
        counts.append(n)
        if n:
            o = 4 + ((o - 4 + 7) & ~7)
            if start is None:
                start = o
            elif o > prev:
                fmt += f"{o - prev}x"
            fmt += f"{n}d"
            o += 8 * n
            prev = o
    if start is None:
        return None
    return len(data), bytes(data[12:checks[0][0]]), start, struct.Struct(fmt), tuple(counts), checks


class FastJointState:
    """:func:`decode_joint_state` with the layout cached: one struct call per message of a known layout."""

    def __init__(self) -> None:
        self.lay: Any = None

    def decode(self, data: bytes) -> Tuple[int, Tuple[int, int, int], Tuple[float, ...]]:
        """``(stamp_ns, (n_position, n_velocity, n_effort), all floats in that order)``."""
        L = self.lay
        if L is not None and len(data) == L[0] and data[12:L[5][0][0]] == L[1] and \
                all(_U32.unpack_from(data, o)[0] == n for o, n in L[5][1:]):
            sec, nsec = _STAMP.unpack_from(data, 4)
            return sec * 1_000_000_000 + nsec, L[4], L[3].unpack_from(data, L[2])
        stamp, p, v, e = decode_joint_state(data)
        if data[1] == 1:
            self.lay = _layout(data)
        return stamp, (len(p), len(v), len(e)), tuple(p) + tuple(v) + tuple(e)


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


class TopicStats:
    """Counts, drops and timing of one topic (times in s, k = sample index), summarised vectorised at the end."""

    def __init__(self) -> None:
        self.seq = array("q")
        self.k = array("q")
        self.recv = array("q")
        self.count = 0

    def add(self, seq: int, k: Optional[int], recv_ns: int) -> None:
        self.seq.append(seq)
        self.recv.append(recv_ns)
        if k is not None:
            self.k.append(k)

    def intervals_s(self) -> np.ndarray:
        return np.diff(np.frombuffer(self.recv, dtype=np.int64)) * 1e-9

    def summary(self) -> Dict[str, Any]:
        seq = np.frombuffer(self.seq, dtype=np.int64)
        seq = seq[seq > 0]
        ds = np.diff(seq)
        gaps = ds[ds > 1]
        k = np.frombuffer(self.k, dtype=np.int64)
        out: Dict[str, Any] = {"count": len(self.recv), "dds_sequence_gaps": int(gaps.size),
                               "dds_sequence_missing": int((gaps - 1).sum()),
                               "k_first": None, "k_last": None, "k_missing": 0, "k_duplicates": 0, "k_gaps_first": []}
        if k.size:
            u = np.unique(k)
            dk = np.diff(u)
            g = np.flatnonzero(dk > 1)
            out.update({"k_first": int(u[0]), "k_last": int(u[-1]), "k_missing": int((dk[g] - 1).sum()),
                        "k_duplicates": int(k.size - u.size),
                        "k_gaps_first": [[int(u[i]), int(u[i + 1])] for i in g[:20]]})
        r = self.intervals_s()
        q = (lambda p: float(np.percentile(r, p)) if r.size else None)
        out.update({"receive_interval_p50_s": q(50), "receive_interval_p99_s": q(99),
                    "receive_interval_max_s": float(r.max()) if r.size else None})
        return out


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
        self.fast = FastJointState()
        by = {f: len(v.symbols) for f, v in topic.fields.items()}
        self.want = tuple(by.get(f, 0) for f in ("position", "velocity", "effort"))
        self.flat = [self.cols[sym] for f in ("position", "velocity", "effort") if f in topic.fields
                     for sym in topic.fields[f].symbols]

    def add_fast(self, data: bytes, recv: int, dt_ns: int) -> Optional[int]:
        """Decode and append one message; returns its sample index k."""
        L = self.fast.lay
        if L is not None and len(data) == L[0] and data[12:L[5][0][0]] == L[1] and \
                _U32.unpack_from(data, L[5][1][0])[0] == L[5][1][1] and _U32.unpack_from(data, L[5][2][0])[0] == L[5][2][1]:
            sec, nsec = _STAMP.unpack_from(data, 4)
            stamp, counts, vals = sec * 1_000_000_000 + nsec, L[4], L[3].unpack_from(data, L[2])
        else:
            stamp, counts, vals = self.fast.decode(data)
        k = stamp // dt_ns if dt_ns > 0 else -1
        if counts != self.want:
            self.bad += 1
            return k
        if self.last_k is not None and k <= self.last_k:
            return k
        self.last_k = k
        self.k.append(k)
        self.recv.append(recv)
        for col, v in zip(self.flat, vals):
            col.append(v)
        return k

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
        # views on the arrays (no copy: the peak memory is one copy of the signals)
        return Signals(np.frombuffer(self.k, dtype=np.int64), np.frombuffer(self.recv, dtype=np.int64),
                       {s: np.frombuffer(c, dtype=np.float64) for s, c in self.cols.items()})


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
    per_sample = {n for n, t in contract.topics.items() if t.per_sample and t.type == "sensor_msgs/msg/JointState"}
    handlers: Dict[str, Any] = {}
    i = 0
    tick = 20000 if progress else 1 << 62
    for m in reader.messages():
        i += 1
        if i % tick == 0:
            show(i)
        topic = m.topic
        h = handlers.get(topic)
        if h is None:
            st = stats.setdefault(topic, TopicStats())
            if topic in per_sample and m.msgtype == "sensor_msgs/msg/JointState":
                c = cols[topic] = _Columns(contract.topics[topic])
                h = (1, c, st, topic in multi)
            else:
                h = (2 if topic in other else 0, None, st, topic in multi)
            handlers[topic] = h
        kind, c, st, is_multi = h
        if kind == 1:
            try:
                k = c.add_fast(m.data, m.log_time_ns, dt_ns)
            except (struct.error, ValueError, IndexError) as e:
                raise BagError(f"{topic}: a message is not a valid sensor_msgs/msg/JointState ({e})") from None
            st.seq.append(0 if is_multi else m.sequence)
            st.recv.append(m.log_time_ns)
            if dt_ns > 0:
                st.k.append(k)
            continue
        if kind == 2:
            other[topic].append((m.log_time_ns, deserialize(m.data, m.msgtype)))
        st.add(0 if is_multi else m.sequence, None, m.log_time_ns)
    show(reader.recovery.messages)
    sig = {}
    for name, c in cols.items():
        if c.bad and not len(c.k):
            exp = "; ".join(f"{f}: {len(v.symbols)} ({', '.join(v.symbols)})" for f, v in c.topic.fields.items())
            raise BagError(f"{name}: no message matches the contract's layout (expected {exp})")
        sig[name] = c.freeze()
    return sig, stats, other
