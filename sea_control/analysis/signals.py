"""Streaming extraction of signals and per-topic statistics from a bag.

One pass over :meth:`sea_control.bagio.BagReader.messages` fills, per
per-sample topic of the contract, column arrays of its symbols (float64),
the sample index k (from ``header.stamp``, the contract's sequence number) and
the receive time; raw bytes are never kept. Per-sample JointState messages are
decoded in batches with the layout of the first (numpy views of the joined
bytes), and any other one by :func:`sea_control.nodes.cdr.read_joint_state`
(a small CDR reader, ~10x faster than generic deserialisation and tolerant of
the trailing padding bytes rclpy leaves); the other types go through rclpy when
it is importable, else rosbags.

Examples
--------
>>> import struct
>>> b = b"\\x00\\x01\\x00\\x00" + struct.pack("<iI", 1, 5) + struct.pack("<I", 1) + b"\\x00" + bytes(3)
>>> b += struct.pack("<I", 0) + struct.pack("<I", 1) + struct.pack("<d", 2.5) + struct.pack("<II", 0, 0)
>>> read_joint_state(b)
JointStateFields(stamp_ns=1000000005, frame_id='', name=[], position=[2.5], velocity=[], effort=[])
"""
from __future__ import annotations

import struct
import sys
import time
from array import array
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from sea_control.bagio import BagError, BagMessage, BagReader
from sea_control.bagio.common import error_text
from sea_control.contract import Contract, Topic
from sea_control.nodes.cdr import read_joint_state, read_names

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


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


def _names_or_none(data: bytes) -> Optional[List[str]]:
    """``JointState.name`` of ``data``, or None where the bytes hold no readable names."""
    got = read_names(data)
    return None if got is None else got[1]


class FastJointState:
    """:func:`sea_control.nodes.cdr.read_joint_state` with the layout cached: one struct call per message of a known layout."""

    def __init__(self) -> None:
        self.lay: Any = None

    def decode(self, data: bytes) -> Tuple[int, Tuple[int, int, int], Tuple[float, ...]]:
        """``(stamp_ns, (n_position, n_velocity, n_effort), all floats in that order)``."""
        L = self.lay
        if L is not None and len(data) == L[0] and data[12:L[5][0][0]] == L[1] and \
                all(_U32.unpack_from(data, o)[0] == n for o, n in L[5][1:]):
            sec, nsec = _STAMP.unpack_from(data, 4)
            return sec * 1_000_000_000 + nsec, L[4], L[3].unpack_from(data, L[2])
        stamp, _, _, p, v, e = read_joint_state(data)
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
        self.undecodable = 0   # messages that could not be deserialised (in count; skipped)
        self.first_undecodable: Optional[Tuple[int, bytes, str]] = None   # (log time, bytes, why) of the first
        self.undecodable_first: Optional[str] = None   # where it is in the file and why (BagReader.where), set by extract
        self.non_finite: Dict[str, int] = {}   # per-sample symbol -> samples holding NaN or inf

    def add(self, seq: int, k: Optional[int], recv_ns: int) -> None:
        self.seq.append(seq)
        self.recv.append(recv_ns)
        if k is not None:
            self.k.append(k)

    def intervals_s(self) -> np.ndarray:
        return np.diff(np.frombuffer(self.recv, dtype=np.int64)) * 1e-9

    def summary(self) -> Dict[str, Any]:
        seq = np.frombuffer(self.seq, dtype=np.int64)
        known = bool((seq > 0).any())   # 0: not recorded (EventsExecutor: real time, one process; several publishers)
        seq = seq[seq > 0]
        ds = np.diff(seq)
        gaps = ds[ds > 1]
        k = np.frombuffer(self.k, dtype=np.int64)
        out: Dict[str, Any] = {"count": len(self.recv), "dds_sequence_gaps": int(gaps.size) if known else None,
                               "dds_sequence_missing": int((gaps - 1).sum()) if known else None,
                               "undecodable": self.undecodable, "undecodable_first": self.undecodable_first,
                               "non_finite": dict(self.non_finite),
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


def _pad_mask(data: bytes, end: int) -> np.ndarray:
    """True for the bytes of ``data[12:end]`` that carry content (frame_id, names), False for alignment padding."""
    mask = np.ones(end - 12, bool)
    o = 16 + _U32.unpack_from(data, 12)[0]
    a = 4 + ((o - 4 + 3) & ~3)
    mask[o - 12:a - 12] = False
    o = a
    (cnt,) = _U32.unpack_from(data, o)
    o += 4
    for _ in range(cnt):
        a = 4 + ((o - 4 + 3) & ~3)
        mask[o - 12:a - 12] = False
        o = a + 4 + _U32.unpack_from(data, a)[0]
    a = 4 + ((o - 4 + 3) & ~3)
    mask[o - 12:a - 12] = False
    return mask


class _Columns:
    """Per-sample columns of one topic, decoded in batches with numpy (one layout per batch)."""

    BATCH = 8192

    def __init__(self, topic: Topic, stats: "TopicStats") -> None:
        self.topic, self.stats = topic, stats
        self.syms = [sym for f in ("position", "velocity", "effort") if f in topic.fields for sym in topic.fields[f].symbols]
        by = {f: len(v.symbols) for f, v in topic.fields.items()}
        self.want = tuple(by.get(f, 0) for f in ("position", "velocity", "effort"))
        self.pending: List[bytes] = []
        self.pending_recv: List[int] = []
        self.k: List[np.ndarray] = []
        self.recv: List[np.ndarray] = []
        self.vals: List[np.ndarray] = []
        self.bad = 0
        self.lay: Any = None
        self.first_names: Optional[List[str]] = None  # the names of a message that did not match (for the error)
        self.first_bad: Optional[Tuple[int, bytes]] = None   # (log time, bytes) of the first message not used (for the error)

    def push(self, data: bytes, recv: int, dt_ns: int) -> None:
        self.pending.append(data)
        self.pending_recv.append(recv)
        if len(self.pending) >= self.BATCH:
            self.flush(dt_ns)

    def _names_ok(self, names: Optional[List[str]]) -> bool:
        """True if a message's joint ``names`` are the contract's, in its order (else the arrays would be
        read swapped); the first other names are kept for the error."""
        if names is None:
            return False
        if names != self.topic.joints:
            if self.first_names is None:
                self.first_names = names
            return False
        return True

    def _set_layout(self, data: bytes) -> None:
        try:
            lay = _layout(data) if data[1] == 1 else None
        except (struct.error, IndexError):   # the batch's first message is not a JointState: the general path
            lay = None
        if lay is None or not self._names_ok(_names_or_none(data)):   # the batch path compares every message with this one
            self.lay = None
            return
        L, _, _, _, counts, checks = lay
        prefix = np.frombuffer(data[12:checks[0][0]], np.uint8)
        mask = _pad_mask(data, checks[0][0])
        offs = [4 + ((o + 4 - 4 + 7) & ~7) + 8 * i for o, n in checks for i in range(n)]
        self.lay = (L, prefix, mask, checks, counts, offs)

    def flush(self, dt_ns: int) -> None:
        batch, recv = self.pending, np.asarray(self.pending_recv, dtype=np.int64)
        self.pending, self.pending_recv = [], []
        if not batch:
            return
        if self.lay is None or self.lay[0] != len(batch[0]):
            self._set_layout(batch[0])
        stamps = np.zeros(len(batch), np.int64)
        vals = np.full((len(batch), len(self.syms)), np.nan)
        ok = np.zeros(len(batch), bool)
        if self.lay is not None and self.lay[4] == self.want:
            L, prefix, mask, checks, counts, offs = self.lay
            same = np.fromiter((len(b) == L for b in batch), bool, len(batch))
            idx = np.flatnonzero(same)
            if idx.size:
                arr = np.frombuffer(b"".join(batch[i] for i in idx), np.uint8).reshape(-1, L)
                good = ((arr[:, 12:checks[0][0]] == prefix) | ~mask).all(axis=1)
                for o, n in checks:
                    good &= arr[:, o:o + 4].copy().view("<u4").ravel() == n
                sec = arr[:, 4:8].copy().view("<i4").ravel().astype(np.int64)
                nsec = arr[:, 8:12].copy().view("<u4").ravel().astype(np.int64)
                stamps[idx] = sec * 1_000_000_000 + nsec
                if offs:
                    cols = np.stack([arr[:, o:o + 8].copy().view("<f8").ravel() for o in offs], axis=1)
                    vals[idx] = cols
                ok[idx] = good
        known = np.ones(len(batch), bool)
        for i in np.flatnonzero(~ok):                      # anything else: the general decoder
            try:
                st, _, names, p, v, e = read_joint_state(batch[i])
            except (struct.error, ValueError, IndexError) as err:  # not a JointState (cut, damaged): skipped, counted,
                known[i] = False                                    # its sample counted missing
                if self.stats.first_undecodable is None:
                    self.stats.first_undecodable = (int(recv[i]), batch[i], error_text(err))
                continue
            stamps[i] = st
            if (len(p), len(v), len(e)) == self.want and self._names_ok(names):
                vals[i] = p + v + e
                ok[i] = True
        self.bad += int((~ok).sum())
        if self.first_bad is None and not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            self.first_bad = (int(recv[i]), batch[i])
        self.stats.undecodable += int((~known).sum())
        k = stamps // dt_ns if dt_ns > 0 else np.full(len(batch), -1, np.int64)
        if dt_ns > 0:
            self.stats.k.frombytes(k[known].astype(np.int64).tobytes())
        self.k.append(k[ok])
        self.recv.append(recv[ok])
        self.vals.append(vals[ok])

    def freeze(self) -> Signals:
        k = np.concatenate(self.k) if self.k else np.zeros(0, np.int64)
        recv = np.concatenate(self.recv) if self.recv else np.zeros(0, np.int64)
        vals = np.concatenate(self.vals) if self.vals else np.zeros((0, len(self.syms)))
        if k.size:   # a re-sent or out-of-order sample is kept once (counted in TopicStats.k_duplicates)
            prev = np.maximum.accumulate(np.concatenate(([np.iinfo(np.int64).min], k[:-1])))
            keep = k > prev
            k, recv, vals = k[keep], recv[keep], vals[keep]
        bad = (~np.isfinite(vals)).sum(axis=0)
        self.stats.non_finite = {sym: int(n) for sym, n in zip(self.syms, bad) if n}
        return Signals(k, recv, {s: np.ascontiguousarray(vals[:, i]) for i, s in enumerate(self.syms)})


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
                c = cols[topic] = _Columns(contract.topics[topic], st)
                h = (1, c, st, topic in multi)
            else:
                h = (2 if topic in other else 0, None, st, topic in multi)
            handlers[topic] = h
        kind, c, st, is_multi = h
        if kind == 1:
            try:
                c.push(m.data, m.log_time_ns, dt_ns)
            except (struct.error, ValueError, IndexError) as e:
                raise reader.message_error(m, f"a message is not a valid sensor_msgs/msg/JointState ({error_text(e)})",
                                           "a little-endian CDR JointState") from None
            st.seq.append(0 if is_multi else m.sequence)
            st.recv.append(m.log_time_ns)
            continue
        if kind == 2:
            try:
                other[topic].append((m.log_time_ns, deserialize(m.data, m.msgtype)))
            except Exception as e:   # rclpy's RMWError, rosbags' errors: one damaged message of a secondary topic
                st.undecodable += 1   # is skipped and counted (topics.<name>.undecodable), not fatal
                if st.first_undecodable is None:
                    st.first_undecodable = (m.log_time_ns, m.data, error_text(e))
        st.add(0 if is_multi else m.sequence, None, m.log_time_ns)
    show(reader.recovery.messages)
    sig = {}
    for name, c in cols.items():
        try:
            c.flush(dt_ns)
        except (struct.error, ValueError, IndexError) as e:
            raise BagError(f"{name}: a message is not a valid sensor_msgs/msg/JointState ({e})") from None
        if c.bad and not sum(len(x) for x in c.k):
            exp = "; ".join(f"{f}: {len(v.symbols)} ({', '.join(v.symbols)})" for f, v in c.topic.fields.items())
            got = "" if c.first_names is None else f"; the joint names are {c.first_names}"
            first = "" if c.first_bad is None else \
                f"; the first: {reader.where(BagMessage(name, '', c.first_bad[0], 0, 0, c.first_bad[1]))}"
            raise BagError(f"{name}: no message matches the contract's layout (expected joints {c.topic.joints} "
                           f"in this order; {exp}{got}){first}")
        sig[name] = c.freeze()
    # where the first skipped message of each topic is (one more pass over the file, only then, for all topics)
    bad = [(name, st) for name, st in stats.items() if st.first_undecodable is not None]
    places = reader.where_all([BagMessage(name, "", st.first_undecodable[0], 0, 0, st.first_undecodable[1]) for name, st in bad])
    for (name, st), place in zip(bad, places):
        st.undecodable_first = f"{place} ({' '.join(st.first_undecodable[2].split())})"
    return sig, stats, other
