"""``plant_sim``: the simulated plant (driver seam) for both models; publishes ``/clock``.

``model`` (read-only) is ``osl_testbed`` or ``rfsea_linkage``; the node then
declares that plant's parameter table (section ``plant_sim``) plus the node's
own parameters (:func:`sea_control.nodes.plants.node_specs`). ``adapter`` (read-only,
:mod:`sea_control.nodes.adapters`): a user's adapter class (hardware) and its table instead.

Lockstep mode (default): publish ``/clock`` = t_k and y_k (stamp t_k); wait
until every command topic has a message stamped t_k; ``step`` the plant with
exactly those floats; k += 1. Before sample 0 it waits until the nodes of
``lockstep.expect_nodes`` exist, every per-sample topic of the model has its
expected subscribers (the recorder's too) and publisher and its measurement
publisher has matched its own (the other nodes hold their first outputs until
theirs have; unchanged for ``lockstep.start_timeout_s``: exit 3, naming what is missing), then
``lockstep.settle_s``. While command k is missing, y_k is
re-sent every ``lockstep.resend_s`` (consumers republish their cached outputs for
a repeated stamp: :mod:`sea_control.nodes.sampling`); after ``lockstep.timeout_s``
the run stops (exit 3) with an error diagnostic naming the silent node: the
publisher of the first topic of the chain that has not reached stamp t_k although
its own inputs have. The run ends after ``n_steps`` samples (exit 0), once every
subscriber has acknowledged every measurement (:meth:`PlantSim.shutdown`).
With ``publish_truth`` its ``/diagnostics`` also carry the true state (``truth.<key>``).

Real-time mode: a wall-clock timer at 1/T_s; each tick steps the plant with
the latest command and publishes t_{k+1}, y_{k+1}. With ``lockstep.expect_nodes``
set (as ``sea_run`` does), the run starts ``realtime.settle_s`` after the
commands of sample 0 have come (y_0 is re-sent meanwhile), so the graph's
start-up is not counted as missed steps. A command stamped t_k at
tick k+1 is *fresh*; the fraction of fresh steps and the loop latency (y_k
published -> command k received) are in ``/diagnostics``. If the latest command
is older than ``watchdog.timeout_s`` the watchdog takes over
(``watchdog.action``: ``zero_voltage``, the motor terminals at 0 V so that only
back-EMF brakes, or ``damping``: V_a = -gain * phi_a_dot). Every missed step is
classified in the summary once its fate is known: ``missed_window_short`` (command k
came within T_s of y_k, but after tick k+1), ``missed_chain_slow`` (it came later than
T_s after y_k), ``missed_never_came`` (not within 4 samples: a node dropped sample k).
"""
from __future__ import annotations

import struct
import sys
from typing import Any, Callable, Dict, List, Optional

from sea_control.contract import msg_class, sample_stamp_ns
from sea_control.jsonsafe import strict
from sea_control.nodes.adapters import ADAPTER_SPEC, adapter_for, apply_changes, make_adapter, runtime_calls, stop_adapter
from sea_control.nodes.base import SeaNode, request_stop, wall
from sea_control.nodes.runner import run_node
from sea_control.nodes.cdr import stamp_of
from sea_control.nodes.diag import MissLedger
from sea_control.nodes.match_gate import SubscriberGate, missing_subscribers
from sea_control.nodes.plants import ADAPTERS, NODE_CHECKS, finite, node_specs
from sea_control.nodes.sampling import codec
from sea_control.nodes.silent_node import StartWatch, silent_node, start_waits
from sea_control.params import ParamError, ParamSpec, ParamTable

_CLOCK_HDR = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")

MODEL_SPEC = ParamSpec("model", "osl_testbed", "plant model", "", choices=tuple(ADAPTERS), read_only=True)


class PlantSim(SeaNode):
    NODE_NAME = "plant_sim"

    def make_table(self) -> ParamTable:
        self.model, self.adapter = str(self.declare_early(MODEL_SPEC)), str(self.declare_early(ADAPTER_SPEC))
        self.adapter_cls, t = adapter_for(self.model, self.adapter)  # ParamError: one line, status 2
        return ParamTable("plant_sim", [MODEL_SPEC, ADAPTER_SPEC] + list(t.specs) + node_specs(), tuple(t.checks) + NODE_CHECKS)

    def configure(self, v: Dict[str, Any]) -> None:
        from rosgraph_msgs.msg import Clock

        self.plant = make_adapter(self.adapter_cls, v, self.model, self.contract, self.adapter)
        self._measure, self._step, self._safe = runtime_calls(self.plant, self.model, self.contract, self.adapter)
        self.T_s = self.plant.T_s
        self.k = 0
        self.n_steps = int(v["n_steps"])
        self.clock_every = int(v["realtime.clock_every"])
        c = self.contract
        self.meas_topic = c.topic(ADAPTERS[self.model].measurement)  # the model's topics, whichever adapter
        self.cmd_topics = [c.topic(n) for n in ADAPTERS[self.model].commands]
        self.clock_pub = self.create_publisher(Clock, "/clock", self.qos("/clock"))
        self.meas_pub = self.create_publisher(msg_class(self.meas_topic.type), self.meas_topic.name, self.qos(self.meas_topic.name))
        self.meas_codec = codec(self.meas_topic)
        self._meas_gate = SubscriberGate(self, self.meas_pub, self.meas_topic.name, self.expected_subscribers(self.meas_topic),
                                         self.meas_topic.type)
        self.cmd_codecs = [codec(t) for t in self.cmd_topics]
        self.cmd: List[Dict[int, Dict[str, float]]] = [dict() for _ in self.cmd_topics]
        self.latest: List[Optional[tuple]] = [None for _ in self.cmd_topics]
        for i, t in enumerate(self.cmd_topics):
            self.create_subscription(msg_class(t.type), t.name, lambda m, i=i: self._on_cmd(i, m), self.qos(t.name), raw=True)
        self.watch_input_types(self.cmd_topics)
        self.started = False
        self.done = False
        self.t_pub = 0.0
        self.t_progress = wall()
        self.fresh = 0
        self.watchdog_steps = 0
        self.misses = MissLedger(self.T_s)  # real time: the missed steps, by what the late command shows
        self._t_start: Optional[float] = None
        self._t_ready: Optional[float] = None  # lockstep: when the graph was first seen complete
        self._start_watch = StartWatch(wall())  # before sample 0: when what it waits for last changed
        self._t_prime: Optional[float] = None
        self._t_primed: Optional[float] = None
        self._t_end: Optional[float] = None
        self.y: Dict[str, float] = {}
        self._y_k = -1
        self.last_u: Dict[str, float] = {}
        # lockstep: watch every per-sample topic of the graph to name a silent node
        self.seen: Dict[str, int] = {}
        if self.mode == "lockstep":
            for t in c.for_model(self.model):
                if t.per_sample and t.publisher != self.NODE_NAME and t not in self.cmd_topics:
                    self.create_subscription(msg_class(t.type), t.name, lambda m, n=t.name: self._watch(n, m), self.qos(t.name),
                                             raw=True)
            self.steady_timer(0.01, self._lockstep_tick)
            self.stats.deadline_s = 0.0
        else:
            self.stats.deadline_s = self.T_s
            self.steady_timer(self.T_s, self._realtime_tick)

    def apply_params(self, changes: Dict[str, Any], values: Dict[str, Any]) -> None:
        # raises ParamError (read-only, range, cross-check; publish_truth without truth()), changing nothing
        apply_changes(self.adapter_cls, self.plant, changes, values, self.adapter)

    # ---- publishing ----------------------------------------------------------------
    def _publish_sample(self) -> None:
        stamp = sample_stamp_ns(self.k, self.T_s)
        if self.mode == "lockstep" or not self.y or self.k != self._y_k:
            try:
                self.y = self._measure()
            except ParamError as e:  # a user's adapter failed (nodes/adapters.py: runtime_calls)
                return self._fail(e)
            self._y_k = self.k
        self.meas_pub.publish(self.meas_codec.encode(self.y, stamp))
        self.t_pub = wall()
        # /clock after y_k: it is not on the loop's critical path (the nodes compute from stamps)
        if self.mode == "lockstep" or self.k % self.clock_every == 0:
            # rosgraph_msgs/Clock serialized: encapsulation + builtin_interfaces/Time
            self.clock_pub.publish(_CLOCK_HDR + _STAMP.pack(int(stamp // 1_000_000_000), int(stamp % 1_000_000_000)))

    def _on_cmd(self, i: int, msg: Any) -> None:
        t_arr = wall()
        try:
            stamp, vals = self.cmd_codecs[i].decode(msg)
        except (ValueError, struct.error) as e:  # another layout, or the joints in another order
            self.fault("bad_input", f"{self.cmd_topics[i].name}: {e}")
            return
        bad = finite(vals)
        if bad:
            self.fault("non_finite_input", f"{self.cmd_topics[i].name} stamp {stamp}: {', '.join(bad)} not finite")
            return
        self.latest[i] = (stamp, vals, t_arr)
        self.misses.late(i, stamp, t_arr)
        if self.mode == "lockstep" and self.started and not self.done:
            self.cmd[i][stamp] = vals
            self._try_step()

    def _watch(self, name: str, msg: Any) -> None:
        s = stamp_of(msg)
        if s > self.seen.get(name, -1):
            self.seen[name] = s

    # ---- lockstep ------------------------------------------------------------------
    def _ready(self) -> bool:
        # every per-sample topic of the model: its expected subscribers (the contract lists the recorder
        # on each) and its publisher seen, not only the plant's own topics (a recorder that had not yet
        # matched the estimator's topics once lost the first 0.55 s of a 2.2 s lockstep run); then the DDS
        # matches of its own writer. Unchanged for lockstep.start_timeout_s: the run stops (exit 3), naming them
        waits, limit = self._start_waits(), float(self.values["lockstep.start_timeout_s"])
        if not waits and self._meas_gate.open(wall()):
            return True
        self._resend_or_stop(wall(), self._start_watch.since(waits, wall()), lambda: f"{self.mode} start timeout: {limit} "
                             f"s unchanged before sample 0: waiting for {'; '.join(waits) or 'DDS matches of ' + self.meas_topic.name}",
                             resend=False, timeout_s=limit)
        return False

    def _start_waits(self) -> List[str]:
        """What sample 0 still waits for (:func:`sea_control.nodes.silent_node.start_waits`)."""
        return start_waits(self.contract, self.model, self.expected_nodes(), set(self.get_node_names()),
                           lambda t: missing_subscribers(self.get_subscriptions_info_by_topic(t.name), self.expected_subscribers(t)),
                           self.count_publishers, self.cmd_topics)

    def _lockstep_tick(self) -> None:
        if self.done:
            return
        now = wall()
        if not self.started:
            if self._t_ready is None and self._ready():
                self._t_ready = now
            if self._t_ready is not None and now - self._t_ready >= float(self.values["lockstep.settle_s"]):
                self.started = True
                self.get_logger().info(f"lockstep start: model {self.model}, T_s {self.T_s} s, n_steps {self.n_steps}")
                self._t_start = wall()
                self._publish_sample()
                self.t_progress = now
            return
        self._resend_or_stop(now, self.t_progress, lambda: f"lockstep timeout after {self.values['lockstep.timeout_s']} s: "
                                                         f"silent node {self.silent_node()}")

    def _try_step(self) -> None:
        stamp = sample_stamp_ns(self.k, self.T_s)
        if any(stamp not in c for c in self.cmd):
            return
        u: Dict[str, float] = {}
        for c in self.cmd:
            u.update(c.pop(stamp))
            for s in [s for s in c if s < stamp]:
                del c[s]
        t_cmd = wall()
        if not self._step_plant(u):
            return
        if self.plant.saturated:
            self.faults.raise_("saturation", f"command at sample {self.k} beyond the driver limit")
        self.last_u = u
        self.stats.record(t_cmd - self.t_progress, t_cmd - self.t_pub)
        self.k += 1
        self.t_progress = wall()
        if self.n_steps and self.k >= self.n_steps:
            self.get_logger().info(f"lockstep run complete: {self.k} samples")
            self._finish(0)
            return
        self._publish_sample()

    def _step_plant(self, u: Optional[Dict[str, float]]) -> bool:
        """One plant step (``u`` None: the adapter's safe_command); False (the run ended, status 3) if it failed."""
        try:
            self._step(u if u is not None else self._safe(str(self.values["watchdog.action"]), self.y,
                                                           float(self.values["watchdog.damping_v_s_per_rad"]), self.last_u))
        except ParamError as e:  # sea_sim raises it when the state leaves the finite, physical range; a user's adapter
            return self._fail(e)
        return True

    def _fail(self, e: ParamError) -> bool:  # the plant failed at run time: the run ends (status 3), one line
        self.get_logger().error(f"sample {self.k}: {e}")
        self._finish(3)
        return False

    def silent_node(self) -> str:
        """The node that got its inputs for sample k but did not publish, then those not running
        (:func:`sea_control.nodes.silent_node.silent_node`)."""
        return silent_node(self.contract, self.model, self.NODE_NAME, self.k, sample_stamp_ns(self.k, self.T_s),
                           self.seen, self.cmd_topics, self.cmd, self.count_publishers)

    def _resend_or_stop(self, now: float, waiting_since: float, reason: Callable[[], str], resend: bool = True,
                        timeout_s: Optional[float] = None) -> None:
        """While a command of sample k is missing: re-send y_k (same stamp) every ``lockstep.resend_s``; once it
        has been missing ``timeout_s`` (default ``lockstep.timeout_s``) since ``waiting_since``, stop the run
        (exit 3) with the error diagnostic ``reason()``."""
        if now - waiting_since > (float(self.values["lockstep.timeout_s"]) if timeout_s is None else timeout_s):
            msg = reason()
            self.faults.raise_("stale_input", msg)
            self.get_logger().error(msg)
            self._finish(3)
        elif resend and now - self.t_pub > float(self.values["lockstep.resend_s"]):
            self.meas_pub.publish(self.meas_codec.encode(self.y, sample_stamp_ns(self.k, self.T_s)))
            self.t_pub = now

    # ---- real time -----------------------------------------------------------------
    def _realtime_prime(self, now: float) -> None:
        """Start of a real-time run: with ``lockstep.expect_nodes`` set, y_0 is published
        (re-sent every ``lockstep.resend_s``) until every command stamped t_0 has come, so
        that the controllers' first-sample start-up (discovery, first calls) is not
        counted as missed steps; after ``realtime.settle_s`` more the run free-runs on
        the timer. No command within
        ``lockstep.timeout_s``: the run stops (exit 3) naming the missing topics."""
        expect = self.expected_nodes()
        if self._t_prime is None:
            if not self._ready():
                return
            self._publish_sample()
            self._t_prime = now
            if self.done:  # the adapter's first published measure() failed
                return
            if expect:
                self.get_logger().info("real-time priming: waiting for the commands of sample 0")
                return
        elif expect and not all(lt is not None and lt[0] == 0 for lt in self.latest):
            missing = [t for t, lt in zip(self.cmd_topics, self.latest) if lt is None or lt[0] != 0]
            self._resend_or_stop(now, self._t_prime, lambda: f"real-time priming: no command for sample 0 after "
                                 f"{self.values['lockstep.timeout_s']} s from "
                                 + ", ".join(f"{t.publisher} ({t.name})" for t in missing))
            return
        if self._t_primed is None:
            self._t_primed = now
        if expect and now - self._t_primed < float(self.values["realtime.settle_s"]):
            return
        self.started = True
        self._t_start = now
        self._t_tick = now
        self.get_logger().info(f"real-time start: model {self.model}, T_s {self.T_s} s, n_steps {self.n_steps}")

    def _realtime_tick(self) -> None:
        if self.done:
            return
        now = wall()
        if not self.started:
            self._realtime_prime(now)
            return
        prev = sample_stamp_ns(self.k, self.T_s)
        fresh = all(lt is not None and lt[0] == prev for lt in self.latest)
        if fresh:
            self.fresh += 1
            self.stats.record(now - self._t_tick, max(lt[2] for lt in self.latest) - self.t_pub)
        else:
            self.stats.record(now - self._t_tick, None)
            self.misses.note(prev, self.t_pub, [lt is not None and lt[0] == prev for lt in self.latest])
        self._t_tick = now
        # a command computed from the previous sample is never stale (after the settle it is old but current)
        age_ok = all(lt is not None and (lt[0] == prev or now - lt[2] <= float(self.values["watchdog.timeout_s"]))
                     for lt in self.latest)
        if age_ok:
            u: Dict[str, float] = {}
            for lt in self.latest:
                u.update(lt[1])
        else:
            self.watchdog_steps += 1
            u = None  # _step_plant: the adapter's safe_command
            if self.k > 0:
                self.fault("stale_input", f"command older than {self.values['watchdog.timeout_s']} s: watchdog {self.values['watchdog.action']}")
        if not self._step_plant(u):
            return
        if age_ok:
            self.last_u = u
        self.k += 1
        if self.n_steps and self.k >= self.n_steps:
            self._finish(0)
            return
        self._publish_sample()

    def summary(self) -> Dict[str, Any]:
        """Run summary (also logged as one ``summary: {json}`` line at the end)."""
        st = self.stats.summary()
        steps = max(self.k, 1)
        wall_s = (self._t_end or wall()) - (self._t_start or wall())
        return {"model": self.model, "mode": self.mode, "samples": self.k, "T_s": self.T_s, "wall_s": wall_s,
                "real_time_ratio": (self.k * self.T_s / wall_s) if wall_s > 0 else float("nan"),
                "fresh_fraction": (self.fresh / steps if self.mode == "realtime" else 1.0) if self.k else None,
                "watchdog_steps": self.watchdog_steps, "scheduler": self.scheduler,
                **({"missed_" + k: n for k, n in self.misses.kind.items()} if self.mode == "realtime" else {}),
                **{k: v for k, v in st.items() if k != "samples"},
                "faults": dict(self.faults.counts)}

    def _finish(self, status: int) -> None:
        import json

        self._t_end = wall()
        self.done = True
        self.get_logger().info("summary: " + json.dumps(strict(self.summary())))  # null, not NaN
        self.publish_diagnostics()
        request_stop(self, status)

    def shutdown(self) -> None:
        """After a run that ended by itself: wait until every subscriber has acknowledged every measurement
        (``lockstep.ack_timeout_s`` at most; best effort returns at once). A reliable writer's unacknowledged
        samples die with its process: the recorder, behind the graph, lost the last 1-157 of lockstep runs."""
        from rclpy.duration import Duration

        err = stop_adapter(self.plant, self.adapter, self._step, self._safe, self.values, self.y, self.last_u)
        if err:  # a user's adapter: stepped once with its safe command, then closed (nodes/adapters.py)
            self.get_logger().error(err)
        if not self.done:  # stopped by a signal: the run is cut short anyway
            return
        t0, timeout = wall(), float(self.values["lockstep.ack_timeout_s"])
        if self.meas_pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9))):
            self.get_logger().info(f"{self.meas_topic.name}: every sample acknowledged ({wall() - t0:.2f} s after the end)")
        else:
            self.get_logger().warning(f"{self.meas_topic.name}: not all acknowledged within {timeout} s: a subscriber may lack the last")

    def extra_status(self) -> list:
        """Run state; with ``publish_truth`` also the plant's true state (``truth.<key>``, the adapter's truth())."""
        from diagnostic_msgs.msg import KeyValue

        steps = max(self.k, 1)
        return [KeyValue(key="model", value=self.model), KeyValue(key="mode", value=self.mode),
                KeyValue(key="k", value=str(self.k)), KeyValue(key="fresh_command_steps", value=str(self.fresh)),
                KeyValue(key="fresh_fraction", value=repr(self.fresh / steps)),
                KeyValue(key="watchdog_steps", value=str(self.watchdog_steps))] + (
            [KeyValue(key=f"truth.{k}", value=repr(float(v))) for k, v in self.plant.truth().items()]
            if self.values["publish_truth"] else [])


def main(argv: Optional[List[str]] = None) -> int:
    return run_node(PlantSim, argv)


if __name__ == "__main__":
    sys.exit(main())
