"""The shared rclpy adapter every sea_control node is built on.

:class:`SeaNode` turns one :class:`~sea_control.params.ParamTable` into ROS
parameters (one ``ParameterDescriptor`` per ``ParamSpec``: type, description
with units, ``FloatingPointRange``/``IntegerRange``, ``read_only``), validates
them at start (a bad params file or ``-p`` value exits with status 2 and a
one-line reason) and on every runtime change (``add_on_set_parameters_callback``:
range, the table's named cross-parameter checks, then the node's
:meth:`SeaNode.apply_params`, which forwards to the cores' ``set_params`` so a
DOB/FSF design predicted unstable is rejected with the core's reason). An
accepted change reaches the core's next ``update``. A rejected one changes
nothing and the run goes on. The refusals made before rclpy's own checks, and the
name a renamed node (``-r __node:=my_dob``) gives itself in its messages, are
:mod:`sea_control.nodes.param_guard`'s; a params file's ``/**`` name that no node
declares is warned about by :mod:`sea_control.nodes.known_params`.

Every node publishes ``/diagnostics`` once per ``diagnostics_period_s`` of wall
time: loop period/latency p50/p99/max, missed deadlines and fault counts
(:mod:`sea_control.nodes.diag`). Sample-driven nodes use
:class:`sea_control.nodes.sampling.SampleNode`.

:func:`~sea_control.nodes.runner.run_node` / :func:`~sea_control.nodes.runner.run_nodes` (in
:mod:`sea_control.nodes.runner`) are the ``main()`` of every executable:
they install SIGINT/SIGTERM handlers (clean stop: the node's ``shutdown()``
runs, status 0), and spin with the executor named by the ``executor``
parameter: ``events`` (``rclpy.experimental.EventsExecutor``, the default) or
``single_threaded``. Measured here (``bench/bench_ros.py``, OSL graph at 450 Hz,
separate processes): lockstep 1.5-1.8x real time with events vs 0.6-0.7x
single-threaded; real time 90-96 % fresh commands with events vs 31-57 %
single-threaded (two runs, load average 4-8 from other jobs). Both are spun as a loop of
``spin_until_future_complete(stop, timeout_sec=0.1)``, which avoids the
EventsExecutor's busy ``spin()`` that ignores SIGINT.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from sea_control.contract import Contract, load_contract
from sea_control.nodes.cli_args import check_overrides, params_files, prefer_command_line, typed_reason
from sea_control.nodes.diag import Faults, LoopStats, to_status_values
from sea_control.nodes.param_guard import ROS_SPECS, GuardedParams, node_label, ptype
from sea_control.params import ParamError, ParamSpec, ParamTable

from rclpy.node import Node
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

#: Parameters every node declares (besides its table); set them under ``/**``.
COMMON_SPECS = [
    ParamSpec("mode", "lockstep", "lockstep: sample k+1 only after command k; realtime: wall-clock plant", "", choices=("lockstep", "realtime"), read_only=True),
    ParamSpec("executor", "events", "executor: events (rclpy.experimental.EventsExecutor) or single_threaded", "", choices=("events", "single_threaded"), read_only=True),
    ParamSpec("diagnostics_period_s", 1.0, "wall-clock period of /diagnostics", "s", 0.05, 60.0, read_only=True),
    ParamSpec("realtime.sched_priority", 50, "realtime mode: SCHED_FIFO priority of every thread of the node's process once its nodes are built "
              "(0: time-sharing SCHED_OTHER; without the rtprio right: a warning, and SCHED_OTHER)", "", 0, 98, read_only=True),
    ParamSpec("stale_timeout_s", 0.05, "realtime mode: a lag-1 input (the FSF's previous V_a) older than this (wall clock) is a stale-input fault", "s", 1e-4, 10.0),
    ParamSpec("lockstep.expect_nodes", [""], "the run's other nodes ('' entries ignored; sea_run sets them): lockstep: a node's "
              "first output waits until each output topic's publisher has matched the subscription of every one of them the "
              "contract names as a subscriber; plant_sim also waits for them to be up before sample 0 (real time: for their "
              "commands of sample 0)", "", read_only=True),
]
_COMMON = {s.name for s in COMMON_SPECS} | {s.name for s in ROS_SPECS}
_INT64 = 2**63 - 1


class StartupError(RuntimeError):
    """The node cannot start: bad params file, value or core configuration."""


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS ``ParameterDescriptor`` of one table entry (units in the description)."""
    t = spec.type
    desc = spec.description + (f" [{spec.units}]" if spec.units else "")
    if spec.choices:
        desc += f" (one of: {', '.join(spec.choices)})"
    if spec.min_exclusive or spec.max_exclusive or spec.step is not None:
        desc += f" (range {spec.range_text()})"
    d = ParameterDescriptor(name=spec.name, type=ptype(spec), description=desc, read_only=spec.read_only, dynamic_typing=False)
    if spec.min is not None or spec.max is not None:
        if t is float or (t is list and spec.element_type is float):
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.min) if spec.min is not None else -float("inf"),
                to_value=float(spec.max) if spec.max is not None else float("inf"),
                step=float(spec.step or 0.0))]
        elif t is int or (t is list and spec.element_type is int):
            d.integer_range = [IntegerRange(
                from_value=int(spec.min) if spec.min is not None else -_INT64,
                to_value=int(spec.max) if spec.max is not None else _INT64,
                step=int(spec.step or 0))]
    return d


class SeaNode(GuardedParams, Node):
    """Base of every sea_control node: parameters from a table, diagnostics, faults.

    Subclasses set ``NODE_NAME`` and implement :meth:`make_table` (the node's
    parameters, without :data:`COMMON_SPECS`), :meth:`configure` (build the core
    objects from the resolved values; raise ParamError to refuse) and, for
    runtime changes, :meth:`apply_params` (and :meth:`read_only_reason`, of
    :class:`~sea_control.nodes.param_guard.GuardedParams`, to say why a parameter is read-only).
    A node renamed (``-r __node:=my_dob``) is ``label`` (``/my_dob``) in its messages.
    """

    NODE_NAME = "sea_node"
    #: Specs of parameters that the experiments' params files put in this node's section
    #: but that another node uses: validated (a bad value still fails), not declared.
    FOREIGN_SPECS: Sequence[ParamSpec] = ()

    def __init__(self, argv: Optional[Sequence[str]] = None, contract: Optional[Contract] = None, **kw: Any) -> None:
        from rclpy.exceptions import ParameterException

        self._argv = list(argv if argv is not None else sys.argv)
        try:  # rclpy declares use_sim_time itself, from the -p / params-file overrides
            super().__init__(self.NODE_NAME, **kw)
        except ParameterException as e:
            raise StartupError(self.relabel(self._ros_param_reason(e))) from None
        self.label = node_label(self, self.NODE_NAME)
        try:
            self._start(contract)
        except StartupError as e:  # the node named as it runs (renamed: /my_dob), its table said once
            raise StartupError(self.relabel(str(e))) from None

    def _ros_param_reason(self, e: Exception) -> str:
        """The reason for rclpy's refusal ``e`` of one of its own parameters (``-p use_sim_time:=3``)
        while the node was built: where the value came from and what was expected."""
        try:
            name = self.get_name()
            self.label = node_label(self, self.NODE_NAME)
        except Exception:  # rcl did not create the node: rclpy's own words
            name = self.label = self.NODE_NAME
        for spec in ROS_SPECS:
            r = typed_reason(name, self.NODE_NAME, spec, self._argv)
            if r:
                return r
        return f"{self.NODE_NAME}: " + " ".join(str(a) for a in getattr(e, "args", (e,))[:1])

    def _start(self, contract: Optional[Contract]) -> None:
        """The rest of ``__init__``: the table's parameters declared, checked and configured."""
        self.contract = contract or load_contract()
        self.faults = Faults()
        self._fault_log: Dict[str, Tuple[float, int]] = {}  # kind -> (last logged [s, monotonic], suppressed since)
        self.stats = LoopStats()
        self.scheduler = "SCHED_OTHER"  # set by run_nodes in real-time mode (rt_sched)
        own = self.make_table()
        self.table = ParamTable(own.section, list(COMMON_SPECS) + list(own.specs), own.checks)
        self._check_overrides(self._argv)
        prefer_command_line(self, self._argv)
        self.values: Dict[str, Any] = {}
        for spec in self.table.specs:
            if spec.name in self._parameter_overrides:  # -p K_k:=60 (an integer) for a double: taken as 60.0
                self._parameter_overrides[spec.name] = self._int_as_double(self._parameter_overrides[spec.name])
            try:
                p = (self.get_parameter(spec.name) if self.has_parameter(spec.name)
                     else self.declare_parameter(spec.name, spec.default, descriptor(spec)))
            except Exception as e:  # rclpy raises its own exception types for type/range
                raise StartupError(f"{self.NODE_NAME}.{spec.name}: {e}") from None
            self.values[spec.name] = p.value if not isinstance(p.value, (list, tuple)) else list(p.value)
            if spec.type is list and not isinstance(self.values[spec.name], list):
                self.values[spec.name] = list(self.values[spec.name])
        self.mode: str = str(self.values["mode"])
        try:
            self.values = self.table.resolve(self.values)
            self.configure(dict(self.values))
        except ParamError as e:
            raise StartupError(str(e)) from None
        self.add_on_set_parameters_callback(self._on_set)
        from diagnostic_msgs.msg import DiagnosticArray

        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", self.qos("/diagnostics"))
        self._diag_timer = self.steady_timer(float(self.values["diagnostics_period_s"]), self.publish_diagnostics)

    # ---- to override ---------------------------------------------------------
    def make_table(self) -> ParamTable:  # pragma: no cover - abstract
        raise NotImplementedError

    def configure(self, values: Dict[str, Any]) -> None:
        """Build the cores from the resolved ``values``; raise ParamError to refuse."""

    def apply_params(self, changes: Dict[str, Any], values: Dict[str, Any]) -> None:
        """Forward accepted ``changes`` (``values`` = the full new set) to the cores.

        Must raise ParamError, changing nothing, if a core rejects them.
        """

    def shutdown(self) -> None:
        """Called once on a clean stop, before the node is destroyed."""

    def count_rejected(self, reason: str) -> None:
        """A refused parameter change is a ``rejected_parameter`` fault."""
        self.faults.raise_("rejected_parameter", reason)

    # ---- helpers -------------------------------------------------------------
    def steady_timer(self, period_s: float, callback: Any) -> Any:
        """A timer on the steady (wall) clock: it runs whatever ``/clock`` does (``use_sim_time``)."""
        from rclpy.clock import Clock, ClockType

        return self.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def expected_nodes(self) -> List[str]:
        """``lockstep.expect_nodes``: the run's other nodes (``''`` entries and this node left out)."""
        return [n for n in self.values["lockstep.expect_nodes"] if n and n != self.NODE_NAME]

    def expected_subscribers(self, topic: Any) -> List[str]:
        """The nodes of :meth:`expected_nodes` that the contract names as subscribers of ``topic``:
        the subscriptions its publisher must match before a lockstep run may rely on delivery."""
        expect = set(self.expected_nodes())
        return [s for s in topic.subscribers if s in expect]

    def watch_input_types(self, topics: Sequence[Any], period_s: float = 2.0) -> None:
        """Look at the graph every ``period_s`` (wall clock) for a publisher of one of this node's input
        ``topics`` (contract :class:`~sea_control.contract.Topic`) with another message type: DDS never
        matches it, so its messages would be lost without a word. Each (topic, type) seen is a
        ``bad_input`` fault once, naming both types (an ERROR in /diagnostics)."""
        wanted = {t.name: t.type for t in topics}
        seen: set = set()

        def check() -> None:
            for name, types in self.get_topic_names_and_types():
                if name not in wanted:
                    continue
                for other in types:
                    if other != wanted[name] and (name, other) not in seen:
                        seen.add((name, other))
                        self.fault("bad_input", f"{name} has a publisher of type {other} in the graph: the contract "
                                   f"(msg_configs/topics.yaml) and this node's subscription say {wanted[name]}, so "
                                   "none of its messages reach this node", throttle_s=0.0)

        self._type_timer = self.steady_timer(period_s, check)

    def qos(self, topic: str) -> Any:
        from sea_control.contract import qos_profile

        return qos_profile(topic, getattr(self, "mode", "lockstep"), self.contract)

    def declare_early(self, spec: ParamSpec) -> Any:
        """Declare one parameter before :meth:`make_table` returns (e.g. a read-only ``model``)."""
        try:
            p = self.declare_parameter(spec.name, spec.default, descriptor(spec))
        except Exception as e:  # rclpy's type refusal: where the value came from, what was expected
            raise StartupError(typed_reason(self.get_name(), self.NODE_NAME, spec, self._argv)
                               or f"{self.NODE_NAME}.{spec.name}: {e}") from None
        r = spec.check_range(spec.coerce(p.value), prefix=f"{self.NODE_NAME}.")
        if r:
            raise StartupError(r)
        return p.value

    def _check_overrides(self, argv: Sequence[str]) -> None:
        model = getattr(self, "model", None)  # the read-only switch that chose this table (dob, plant_sim)
        hint = None if model is None else f" (the table of model {model!r}: is the params file for another model?)"
        try:
            # the section rcl applies is the node's name after remapping (-r __node:=dob2 reads dob2:)
            ov = check_overrides(self.get_name(), self.table, argv, skip=_COMMON, foreign=self.FOREIGN_SPECS, hint=hint)
        except ParamError as e:
            raise StartupError(str(e)) from None
        files = params_files(argv)
        if files and not ov["node"] and not ov["**"]:  # e.g. the wrong file: the table's defaults, said
            self.get_logger().warning(f"params file(s) {', '.join(map(str, files))} hold no section for node "
                                      f"{self.get_name()!r} (nor /**): it runs on its table's defaults and -p values")
        if ov["**"]:  # a /** name no sea_control node declares (a typo): said, not refused
            from sea_control.nodes.known_params import warn_unknown_shared

            warn_unknown_shared(self, argv, set(self.table.names()) | {s.name for s in self.FOREIGN_SPECS})

    def _on_set(self, params: List[Parameter]) -> SetParametersResult:
        changes = {p.name: (list(p.value) if isinstance(p.value, (list, tuple)) else p.value) for p in params if p.name in self.table}
        if not changes:
            return SetParametersResult(successful=True)
        cand = dict(self.values)
        reasons = [r for k, v in changes.items() if (r := self.table.validate_one(k, v))]
        if not reasons:
            for k, v in changes.items():
                cand[k] = self.table[k].coerce(v)
            reasons = self.table.validate(cand)
        if not reasons:
            try:
                self.apply_params({k: cand[k] for k in changes}, cand)
            except ParamError as e:
                reasons = [str(e)]
        if reasons:
            return self.refuse(reasons)
        self.values = cand
        self.get_logger().info("parameters changed: " + ", ".join(f"{k}={cand[k]!r}" for k in changes))
        return SetParametersResult(successful=True)

    def fault(self, kind: str, message: str, throttle_s: float = 1.0) -> None:
        """Count a fault and log it, at most once per ``throttle_s`` per kind.

        The throttle is ours, not the logger's: rclpy's ``throttle_duration_sec``
        inspects the caller's frame on every call (measured: about 0.3 ms per call),
        which a per-sample fault in real time cannot afford."""
        self.faults.raise_(kind, message)
        now = time.monotonic()
        last, n = self._fault_log.get(kind, (-math.inf, 0))
        if now - last < throttle_s:
            self._fault_log[kind] = (last, n + 1)
            return
        self._fault_log[kind] = (now, 0)
        more = f" (+{n} more since the last report)" if n else ""
        self.get_logger().warning(f"{kind}: {message}{more}")

    def publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=bytes([self.faults.level()]), name=self.get_name(), message=self.faults.message(),
                              hardware_id=self.NODE_NAME)
        st.values = ([KeyValue(key=k, value=v) for k, v in to_status_values(self.stats, self.faults)]
                     + [KeyValue(key="scheduler", value=self.scheduler)] + self.extra_status())
        arr.status = [st]
        self._diag_pub.publish(arr)

    def extra_status(self) -> list:
        """More KeyValues for /diagnostics (subclasses)."""
        return []


def request_stop(node: SeaNode, status: int = 0) -> None:
    """Ask the executor that spins ``node`` to stop (exit ``status``)."""
    fut = getattr(node, "_stop_future", None)
    if fut is not None and not fut.done():
        fut.set_result(int(status))


def wall() -> float:
    """Monotonic wall time [s] for latency measurements."""
    return time.perf_counter()
