"""Sample-driven nodes: collect the inputs of sample k by stamp, compute, publish.

:class:`SampleNode` is the base of every node except ``plant_sim`` and
``recorder``. A subclass declares its per-sample inputs (contract topics,
the first one being the *trigger*, normally the plant's measurement) and its
outputs, and implements :meth:`SampleNode.compute`, which gets every input
symbol of sample k as a float and returns every output symbol.

Lockstep mode: sample k (stamp ``s_k``) is computed once every input stamped
``s_k`` has arrived; an input with ``lag = 1`` must carry the stamp of the
previous trigger (its values before the first sample are ``initial``). The
outputs carry ``s_k``. A repeated trigger stamp (the plant re-sends y_k at
start-up, before every subscription has matched) republishes the cached
outputs of that sample without computing again, so the chain is idempotent
and deterministic.

Real-time mode: each trigger is computed at once with the latest value of
every other input; an input older than ``stale_timeout_s`` (wall clock) or
missing is a ``stale_input`` fault (its latest value, or ``initial``, is used).

A non-finite input value is a ``non_finite_input`` fault: the sample is not
computed and nothing is published (in lockstep the plant then stops the run
naming this node).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

from sea_control.contract import Topic, msg_class
from sea_control.nodes.base import SeaNode, wall
from sea_control.nodes.cdr import JointStateCodec


def codec(t: Topic) -> JointStateCodec:
    """The serialized-bytes codec of a per-sample contract topic."""
    return JointStateCodec(t.joints, {f: fl.symbols for f, fl in t.fields.items()})


@dataclass
class Input:
    """One per-sample input: a contract topic, its lag in samples, initial values."""

    topic: str
    lag: int = 0
    initial: Dict[str, float] = field(default_factory=dict)


class SampleNode(SeaNode):
    """Base for the sample-driven nodes (see module docstring)."""

    def setup_io(self, inputs: List[Input], outputs: List[str]) -> None:
        """Create subscriptions for ``inputs`` (first = trigger) and publishers for ``outputs``."""
        if not inputs or inputs[0].lag != 0:
            raise ValueError("the first input is the trigger and must have lag 0")
        self._inputs = inputs
        self._in_topics: List[Topic] = [self.contract.topic(i.topic) for i in inputs]
        self._out_topics: List[Topic] = [self.contract.topic(o) for o in outputs]
        self._pubs = [self.create_publisher(msg_class(t.type), t.name, self.qos(t.name)) for t in self._out_topics]
        self._in_codecs = [codec(t) for t in self._in_topics]
        self._out_codecs = [codec(t) for t in self._out_topics]
        self._buf: List[Dict[int, Dict[str, float]]] = [dict() for _ in inputs]
        self._latest: List[Optional[Tuple[int, Dict[str, float], float]]] = [None for _ in inputs]
        self._pending: List[Tuple[int, float]] = []  # trigger stamps waiting for inputs (stamp, arrival wall time)
        self._last_stamp: Optional[int] = None
        self._prev_stamp: Optional[int] = None
        self._cache: Optional[List[Any]] = None
        self._last_wall: Optional[float] = None
        self.samples_done = 0
        if self.mode == "realtime":  # a sample slower than the sample time misses its deadline
            T_s = getattr(self, "T_s", None) or self.values.get("nominal.T_s")
            self.stats.deadline_s = float(T_s or 0.0)
        for idx, t in enumerate(self._in_topics):
            self.create_subscription(msg_class(t.type), t.name, lambda m, i=idx: self._on_msg(i, m), self.qos(t.name), raw=True)

    # ---- to override ------------------------------------------------------------
    def compute(self, stamp_ns: int, x: Dict[str, float]) -> Dict[str, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    # ---- machinery -----------------------------------------------------------------
    def _on_msg(self, i: int, msg: Any) -> None:
        t_arr = wall()
        try:
            stamp, vals = self._in_codecs[i].decode(msg)
        except (ValueError, struct.error) as e:
            self.fault("non_finite_input", str(e))
            return
        bad = [k for k, v in vals.items() if not math.isfinite(v)]
        if bad:
            self.fault("non_finite_input", f"{self._in_topics[i].name} stamp {stamp}: {', '.join(bad)} not finite")
            return
        self._latest[i] = (stamp, vals, t_arr)
        if self.mode == "realtime":
            if i == 0:
                self._realtime_sample(stamp, vals, t_arr)
            return
        if i == 0:
            if self._last_stamp is not None and stamp <= self._last_stamp:
                if stamp == self._last_stamp and self._cache is not None:
                    for p, m in zip(self._pubs, self._cache):
                        p.publish(m)
                return
            if all(s != stamp for s, _ in self._pending):
                self._pending.append((stamp, t_arr))
        self._buf[i][stamp] = vals
        self._try_lockstep()

    def _try_lockstep(self) -> None:
        while self._pending:
            stamp, t_arr = self._pending[0]
            x: Dict[str, float] = {}
            ready = True
            for j, inp in enumerate(self._inputs):
                want = stamp if inp.lag == 0 else self._prev_stamp
                if want is None:  # before the first sample: lagged inputs take their initial values
                    x.update(inp.initial)
                    continue
                v = self._buf[j].get(want)
                if v is None:
                    ready = False
                    break
                x.update(v)
            if not ready:
                return
            self._pending.pop(0)
            self._run_sample(stamp, x, t_arr)
            for j, inp in enumerate(self._inputs):  # drop what can no longer be needed
                keep = stamp if inp.lag else stamp + 1
                for s in [s for s in self._buf[j] if s < keep]:
                    del self._buf[j][s]

    def _realtime_sample(self, stamp: int, vals: Dict[str, float], t_arr: float) -> None:
        x: Dict[str, float] = dict(vals)
        stale = float(self.values["stale_timeout_s"])
        for j, inp in enumerate(self._inputs[1:], start=1):
            lt = self._latest[j]
            if lt is None:
                x.update(inp.initial or {s: 0.0 for s in self._in_topics[j].symbols()})
                if self.samples_done > 0:
                    self.fault("stale_input", f"no {inp.topic} yet")
                continue
            if t_arr - lt[2] > stale:
                self.fault("stale_input", f"{inp.topic} is {t_arr - lt[2]:.4f} s old (> {stale} s)")
            x.update(lt[1])
        self._run_sample(stamp, x, t_arr)

    def _run_sample(self, stamp: int, x: Dict[str, float], t_arr: float) -> None:
        out = self.compute(stamp, x)
        msgs = [c.encode(out, stamp) for c in self._out_codecs]
        for p, m in zip(self._pubs, msgs):
            p.publish(m)
        t_pub = wall()
        self.stats.record(None if self._last_wall is None else t_arr - self._last_wall, t_pub - t_arr)
        self._last_wall = t_arr
        self._cache = msgs
        self._prev_stamp = stamp
        self._last_stamp = stamp
        self.samples_done += 1
