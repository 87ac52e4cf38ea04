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
and deterministic. Nothing is published before every output topic's publisher
has matched the subscription of each node of ``lockstep.expect_nodes`` that the
contract names as its subscriber (:meth:`SampleNode._outputs_matched`, by
:class:`~sea_control.nodes.match_gate.SubscriberGate`, which an extra subscriber
such as ``ros2 topic echo`` does not open early): a
volatile reliable writer sends a reader only what it writes after the match, and
the plant seeing every endpoint says nothing about this node's matches (the
recorder once lost the first 200-1242 samples of ``/osl/voltage_desired``: the FSF
had not discovered its subscription 0.25 s after the plant had). Outputs computed
meanwhile are held, in order, and go out once matched.

Real-time mode: sample k is computed as soon as every lag-0 input stamped
``s_k`` has arrived (the DOB waits for the FSF's V_des of the same sample,
as the offline loop computes it), and never with another sample's value:
a sample still incomplete when the next trigger arrives, or whose input
can no longer come (a later one arrived first), is dropped, with a
``stale_input`` fault naming the missing topic. Nothing is then published
for it, so the plant counts a step without a fresh command and, if the
inputs stay away, its watchdog takes the safe action. A lag-1 input takes
its latest value (``initial`` before the first; not the previous sample's
and older than ``stale_timeout_s`` wall clock: a ``stale_input`` fault). A repeated
trigger stamp republishes the cached outputs, as in lockstep.

A non-finite input value is a ``non_finite_input`` fault, and a message that
does not decode to the contract's layout (another field length, the joint names
in another order: :meth:`~sea_control.nodes.cdr.JointStateCodec.decode`) a
``bad_input`` fault: the sample is not computed and nothing is published (in
lockstep the plant then stops the run naming this node).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

from sea_control.contract import Topic, msg_class
from sea_control.nodes.base import SeaNode, wall
from sea_control.params import ParamError
from sea_control.nodes.cdr import JointStateCodec
from sea_control.nodes.match_gate import SubscriberGate


#: On a stop, how long [s] a node waits at most for its subscribers to acknowledge its outputs: longer
#: than Fast DDS's 3 s heartbeat period, after which a reader that fell behind gets its repairs.
SHUTDOWN_ACK_S = 4.0


def codec(t: Topic) -> JointStateCodec:
    """The serialized-bytes codec of a per-sample contract topic."""
    return JointStateCodec(t.joints, {f: fl.symbols for f, fl in t.fields.items()})


def _publish(sent: List[Tuple[Any, Any]]) -> None:
    """Publish one sample's ``(publisher, serialized message)`` pairs."""
    for p, m in sent:
        p.publish(m)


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
        self._cache: Optional[List[Tuple[Any, Any]]] = None
        self._last_wall: Optional[float] = None
        self.samples_done = 0
        self.samples_dropped = 0  # real time: samples given up because an input came after the next trigger
        self._rt_pending: Optional[Tuple[int, Dict[str, float], float]] = None
        if self.mode == "realtime":  # a sample slower than the sample time misses its deadline
            T_s = getattr(self, "T_s", None) or self.values.get("nominal.T_s")
            self.stats.deadline_s = float(T_s or 0.0)
        for idx, t in enumerate(self._in_topics):
            self.create_subscription(msg_class(t.type), t.name, lambda m, i=idx: self._on_msg(i, m), self.qos(t.name), raw=True)
        self.watch_input_types(self._in_topics)
        self._held: List[List[Tuple[Any, Any]]] = []  # lockstep: outputs computed before the match, in order
        gate = [SubscriberGate(self, p, t.name, self.expected_subscribers(t), t.type) for p, t in zip(self._pubs, self._out_topics)]
        self._gate = [g for g in gate if not g.is_open] if self.mode == "lockstep" else []
        self._gate_since = 0.0  # when the first sample was held
        self._gate_warned = False
        if self._gate:
            self._gate_timer = self.steady_timer(0.01, self._release)

    # ---- to override ------------------------------------------------------------
    def compute(self, stamp_ns: int, x: Dict[str, float]) -> Dict[str, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    # ---- machinery -----------------------------------------------------------------
    def _on_msg(self, i: int, msg: Any) -> None:
        t_arr = wall()
        try:
            stamp, vals = self._in_codecs[i].decode(msg)
        except (ValueError, struct.error) as e:  # another layout, or the joints in another order
            self.fault("bad_input", f"{self._in_topics[i].name}: {e}")
            return
        bad = [k for k, v in vals.items() if not math.isfinite(v)]
        if bad:
            self.fault("non_finite_input", f"{self._in_topics[i].name} stamp {stamp}: {', '.join(bad)} not finite")
            return
        self._latest[i] = (stamp, vals, t_arr)
        if i == 0 and self._last_stamp is not None and stamp <= self._last_stamp:
            if stamp == self._last_stamp and self._cache is not None and not self._held:
                _publish(self._cache)
            return
        if self.mode == "realtime":
            self._realtime_msg(i, stamp, vals, t_arr)
            return
        if i == 0:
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

    def _realtime_msg(self, i: int, stamp: int, vals: Dict[str, float], t_arr: float) -> None:
        if i == 0:
            if self._rt_pending is not None and self._rt_pending[0] != stamp:  # a re-sent y_k (priming) keeps waiting
                self._rt_drop(self._rt_pending[0], f"before the next {self._in_topics[0].name}")
            self._rt_pending = (stamp, vals, t_arr)
        else:
            buf = self._buf[i]
            buf[stamp] = vals
            if len(buf) > 4:  # a few samples of slack for out-of-order arrivals
                del buf[min(buf)]
            if self._rt_pending is None:
                return
        waiting, gone = self._rt_missing(self._rt_pending[0])
        if gone:
            self._rt_drop(self._rt_pending[0], "(a later sample came first)")
        elif not waiting:
            stamp, vals, t_trig = self._rt_pending
            self._rt_pending = None
            self._realtime_sample(stamp, vals, t_trig, t_arr)

    def _rt_missing(self, stamp: int) -> Tuple[bool, bool]:
        """(still waiting for a lag-0 input of sample ``stamp``, one of them can no longer come)."""
        waiting = gone = False
        for j, inp in enumerate(self._inputs[1:], start=1):
            if inp.lag or stamp in self._buf[j]:
                continue
            lt = self._latest[j]
            if lt is not None and lt[0] > stamp:  # delivery is in order: sample ``stamp`` was lost
                gone = True
            else:
                waiting = True
        return waiting, gone

    def _rt_drop(self, stamp: int, why: str) -> None:
        late = [self._in_topics[j].name for j, inp in enumerate(self._inputs[1:], start=1)
                if not inp.lag and stamp not in self._buf[j]]
        self.fault("stale_input", f"sample stamped {stamp} dropped: no {', '.join(late) or 'input'} of that sample {why}")
        self.samples_dropped += 1
        self._rt_pending = None

    def _realtime_sample(self, stamp: int, vals: Dict[str, float], t_trig: float, now: float) -> None:
        x: Dict[str, float] = dict(vals)
        stale = float(self.values["stale_timeout_s"])
        for j, inp in enumerate(self._inputs[1:], start=1):
            if not inp.lag:
                x.update(self._buf[j][stamp])
                continue
            lt = self._latest[j]  # lag 1: the latest value (before the first: ``initial``)
            if lt is None:
                x.update(inp.initial or {s: 0.0 for s in self._in_topics[j].symbols()})
                if self.samples_done > 0:
                    self.fault("stale_input", f"no {inp.topic} yet")
                continue
            if lt[0] != self._prev_stamp and now - lt[2] > stale:  # the previous sample's value is never stale
                self.fault("stale_input", f"{inp.topic} is {now - lt[2]:.4f} s old (> {stale} s)")
            x.update(lt[1])
        self._run_sample(stamp, x, t_trig)

    def _run_sample(self, stamp: int, x: Dict[str, float], t_arr: float) -> None:
        try:
            out = self.compute(stamp, x)
        except (ValueError, ParamError, ArithmeticError) as e:  # a core refused this sample: counted, not a crash
            self.refused(stamp, e)
            return
        sent = [(p, c.encode(out, stamp)) for p, c in zip(self._pubs, self._out_codecs)]
        self._send(sent)
        self._record_sample(stamp, t_arr, sent)

    def refused(self, stamp: int, e: Exception) -> None:
        """Sample ``stamp`` could not be computed (``e``): a ``compute_error`` fault, nothing published."""
        self.fault("compute_error", f"sample at stamp {stamp} ns: {e}: nothing published for it")

    def _send(self, sent: List[Tuple[Any, Any]]) -> None:
        """Publish one sample's ``(publisher, bytes)`` pairs, or hold them until :meth:`_outputs_matched`."""
        if self._held or not self._outputs_matched():
            if not self._held:
                self._gate_since = wall()
            self._held.append(sent)
            return
        _publish(sent)

    def _outputs_matched(self) -> bool:
        """Lockstep: has every output's publisher matched the subscriptions of the expected nodes the
        contract lists for its topic (:class:`SubscriberGate`)? Once true it stays true: from the
        match on, reliable delivery keeps every sample."""
        if self._gate:
            now = wall()
            self._gate = [g for g in self._gate if not g.open(now)]
        return not self._gate

    def _release(self) -> None:
        """Timer until the outputs have matched their subscribers: then publish the held samples. A
        sample held for 2 s is logged once, with the expected subscriptions not yet discovered."""
        if not self._outputs_matched():
            if self._held and not self._gate_warned and wall() - self._gate_since > 2.0:
                self._gate_warned = True
                for g in self._gate:
                    self.get_logger().warning(f"lockstep: holding the first outputs: {g.describe()}")
            return
        self._gate_timer.cancel()
        held, self._held = self._held, []
        if held:
            self.get_logger().info(f"lockstep: {len(held)} first sample(s) held {wall() - self._gate_since:.2f} s "
                                   "until every subscription had matched")
        for sent in held:
            _publish(sent)

    def _record_sample(self, stamp: int, t_arr: float, sent: List[Tuple[Any, Any]]) -> None:
        """Bookkeeping after sample ``stamp`` was published as ``sent`` (publisher, bytes) pairs."""
        t_pub = wall()
        self.stats.record(None if self._last_wall is None else t_arr - self._last_wall, t_pub - t_arr)
        self._last_wall = t_arr
        self._cache = sent
        self._prev_stamp = stamp
        self._last_stamp = stamp
        self.samples_done += 1

    def shutdown(self) -> None:
        """Wait, :data:`SHUTDOWN_ACK_S` at most, until the subscribers have acknowledged every output: a
        reliable writer's unacknowledged samples die with its process, and under ``ros2 launch`` every
        node is stopped at once, without ``sea_run``'s order. Returns at once when nothing is pending.
        Samples still held by a start gate that never opened are not published; they are named."""
        from rclpy.duration import Duration

        held = getattr(self, "_held", [])
        if held:
            self.get_logger().warning(f"stopped with {len(held)} computed sample(s) never published: the lockstep start "
                                      f"gate had not opened ({'; '.join(g.describe() for g in self._gate)})")
        t_end = wall() + SHUTDOWN_ACK_S
        for p, t in zip(getattr(self, "_pubs", []), getattr(self, "_out_topics", [])):
            left = Duration(nanoseconds=int(max(t_end - wall(), 0.0) * 1e9))
            try:
                acked = p.wait_for_all_acked(left)
            except Exception as e:  # an RMW without it: the others still wait
                self.get_logger().warning(f"{t.name}: cannot wait for acknowledgements: {e}")
                continue
            if not acked:
                self.get_logger().warning(f"{t.name}: not every output acknowledged {SHUTDOWN_ACK_S} s after the stop: "
                                          "a subscriber may lack the last")

    def extra_status(self) -> list:
        from diagnostic_msgs.msg import KeyValue

        return [KeyValue(key="samples_done", value=str(self.samples_done)),
                KeyValue(key="samples_dropped", value=str(self.samples_dropped))]
