"""``recorder``: record every contract topic, byte for byte, to a rosbag2 MCAP bag.

Subscribes raw (``raw=True``) to every topic of ``msg_configs/topics.yaml``
for the chosen ``model`` (or all of them), with the contract's QoS for the
chosen ``mode`` but a deep queue (``queue_depth``, default 1000: a depth of 1
drops messages under load even when RELIABLE), and writes the CDR bytes as
received through :class:`sea_control.bagio.BagWriter` (no re-serialisation).
With ``executor:=single_threaded`` message records carry receive time
(``log_time``), source time (``publish_time``) and the DDS publication
sequence number (``sequence``). rclpy 7.1's EventsExecutor cannot deliver
MessageInfo (it raises SystemError), so with ``executor:=events`` ``log_time``
is the callback's wall time and ``sequence`` 0 (not known: the bag's ``sequence`` custom data says ``none``);
per-sample topics still carry their sample index in ``header.stamp``.

Parameters in effect: every node that appears in the graph is asked for all
its parameters (``list_parameters`` + ``get_parameters``) and the answer is
written as an MCAP metadata record ``sea_control.parameters``; every runtime
change arrives on ``/parameter_events`` and is recorded as that topic.

Crash behaviour: the bag is closed in ``finally`` on SIGINT, SIGTERM or any
exception; the writer flushes every ``flush_period_s`` (default 0.025 s), so a
SIGKILL loses about that much plus any delivery backlog (measured in
test/test_recorder.py and docs/readme/recorder_analysis.md).

Run::

    recorder --ros-args -p output:=runs/my_bag -p model:=osl_testbed
"""
from __future__ import annotations

import json
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Set, Tuple

from sea_control.bagio import BagError, BagWriter
from sea_control.contract import Topic, load_contract
from sea_control.nodes.recorder_drain import _stamp_ns, _take_queued, drain
from sea_control.params import ParamSpec, ParamTable

TABLE = ParamTable("recorder", [
    ParamSpec("output", "", "bag directory to create ('' = runs/bag_<UTC time>)", read_only=True),
    ParamSpec("model", "all", "which contract topics to record: one plant model or all", read_only=True,
              choices=("all", "osl_testbed", "rfsea_linkage")),
    ParamSpec("mode", "lockstep", "QoS set of the contract to match (lockstep: reliable; realtime: best effort)",
              read_only=True, choices=("lockstep", "realtime")),
    ParamSpec("queue_depth", 1000, "subscription queue depth (depth 1 drops messages under load)", "messages",
              1, 100000, read_only=True),
    ParamSpec("flush_period_s", 0.025, "flush period: a SIGKILL loses about this much plus any receive backlog (up to 1.5x with sparse messages)", "s",
              0.005, 10.0, read_only=True),
    ParamSpec("chunk_size_kib", 64, "MCAP chunk size", "KiB", 1, 65536, read_only=True),
    ParamSpec("compression", "zstd", "per-chunk compression", read_only=True, choices=("zstd", "lz4", "none")),
    ParamSpec("snapshot_parameters", True, "ask every node in the graph for its parameters and record them",
              read_only=True),
    ParamSpec("executor", "single_threaded", "rclpy executor: single_threaded (records DDS sequence numbers and source "
              "times) or events (EventsExecutor: cannot deliver MessageInfo in rclpy 7.1)", read_only=True,
              choices=("single_threaded", "events")),
    ParamSpec("drain.final_stamp_ns", -1, "on stop, keep recording until every per-sample topic seen, or with a matched "
              "publisher, has its message stamped this (the run's last sample; sea_run sets it in lockstep); -1: until drain.quiet_s without a "
              "message", "ns", -1, 2**62, read_only=True),
    ParamSpec("drain.quiet_s", 0.5, "on stop without drain.final_stamp_ns: drained after this long without a message",
              "s", 0.0, 60.0, read_only=True),
    ParamSpec("drain.timeout_s", 5.0, "longest drain on stop (then the lagging topics are named on stderr)", "s",
              0.0, 600.0, read_only=True),
])


def _node_class() -> Any:
    """The recorder's node class: an rclpy ``Node`` whose runtime changes are checked against :data:`TABLE`
    (:class:`~sea_control.nodes.param_guard.GuardedParams`: every parameter is read-only, said as the other
    nodes say it), and whose ``use_sim_time`` of the wrong type is refused with the table's words."""
    from rclpy.exceptions import ParameterException
    from rclpy.node import Node

    from sea_control.nodes.cli_args import typed_reason
    from sea_control.nodes.param_guard import ROS_SPECS, GuardedParams, node_label
    from sea_control.params import ParamError

    class RecorderNode(GuardedParams, Node):
        NODE_NAME = "recorder"
        table = TABLE

        def __init__(self, cli_args: Optional[List[str]]) -> None:
            argv = list(sys.argv if cli_args is None else cli_args)
            try:
                super().__init__("recorder", cli_args=cli_args, parameter_overrides=[])
            except ParameterException as e:  # rclpy's own parameter (use_sim_time) of another type
                self.label = node_label(self, "recorder")
                r = next((r for sp in ROS_SPECS if (r := typed_reason(self.get_name(), "recorder", sp, argv))), None)
                raise ParamError(self.relabel(r or f"recorder: {e.args[0] if e.args else e}")) from None
            self.label = node_label(self, "recorder")

        def read_only_reason(self, name: str) -> str:
            return (f"recorder.{name} is read-only: the recorder sets up its bag and subscriptions from it at start; "
                    f"set it in the params file or with -p {name}:=... and restart the recorder")

    return RecorderNode


def _qos_dict(contract: Any, topic: Topic, mode: str, depth: int) -> Dict[str, Any]:
    p = dict(contract.qos_profiles[topic.qos_name(mode)])
    p["depth"] = depth
    return p


def _py(value: Any) -> Any:
    from rclpy.parameter import parameter_value_to_python
    v = parameter_value_to_python(value)
    if isinstance(v, (bytes, bytearray)):
        return list(v)                                     # a byte array: its values 0-255 (JSON has no bytes)
    if hasattr(v, "__len__") and not isinstance(v, str):
        return [x[0] if isinstance(x, bytes) and len(x) == 1 else x for x in v]   # rclpy: BYTE_ARRAY as 1-byte items
    return v


def _diagnostics(node: Any, writer: BagWriter, contract: Any) -> None:
    """Publish the recorder's status on /diagnostics once a second (wall clock): messages written per
    topic, flush period, and ``fault.write_error``, the messages lost since a write failed (0 while
    none did; then the level is ERROR and the message is the writer's reason)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.clock import Clock, ClockType

    from sea_control.contract import qos_profile

    pub = node.create_publisher(DiagnosticArray, "/diagnostics", qos_profile("/diagnostics", contract=contract))

    def publish() -> None:
        failed = writer.error is not None
        st = DiagnosticStatus(level=DiagnosticStatus.ERROR if failed else DiagnosticStatus.OK, name="recorder",
                              hardware_id="", message=writer.error if failed else f"recording to {writer.path}")
        vals = [("messages", str(sum(node._sea_counts.values()))), ("flush_period_s", repr(writer.flush_period_s)),
                ("fault.write_error", str(writer.lost))]
        vals += [(f"count.{t}", str(n)) for t, n in sorted(node._sea_counts.items())]
        st.values = [KeyValue(key=k, value=v) for k, v in vals]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = node.get_clock().now().to_msg()
        pub.publish(arr)

    node.create_timer(1.0, publish, clock=Clock(clock_type=ClockType.STEADY_TIME))


def make_node(overrides: Optional[Dict[str, Any]] = None, cli_args: Optional[List[str]] = None) -> Tuple[Any, BagWriter]:
    """Build the recorder node (rclpy must be initialised); returns ``(node, writer)``."""
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    node = _node_class()(cli_args)
    values: Dict[str, Any] = {}
    from sea_control.nodes.base import descriptor
    from sea_control.nodes.cli_args import check_overrides, params_files, prefer_command_line
    from sea_control.nodes.known_params import warn_unknown_shared
    from sea_control.nodes.param_guard import ROS_SPECS
    from sea_control.params import ParamError

    argv = list(cli_args) if cli_args is not None else sys.argv
    if node.get_name() != "recorder":   # renamed (-r __node:=rec2): rcl applies the rec2 section, which main's
        try:                             # check of the recorder section did not read (rclpy's text, or nothing)
            check_overrides(node.get_name(), TABLE, argv, skip={s.name for s in ROS_SPECS})
        except ParamError as e:
            node.destroy_node()
            raise ParamError(node.relabel(str(e))) from None
    prefer_command_line(node, argv)
    warn_unknown_shared(node, argv, TABLE.names())

    for spec in TABLE.specs:
        values[spec.name] = node.declare_parameter(spec.name, spec.default, descriptor(spec)).value
    values.update(overrides or {})
    p = TABLE.resolve(values)
    contract = load_contract()
    topics = [t for t in contract.topics.values() if p["model"] == "all" or p["model"] in t.models]
    out = Path(p["output"] or Path("runs") / datetime.now(timezone.utc).strftime("bag_%Y%m%dT%H%M%S"))
    writer = BagWriter(out, chunk_size=int(p["chunk_size_kib"]) * 1024, flush_period_s=float(p["flush_period_s"]),
                       compression=str(p["compression"])).open()
    writer.custom_data["sea_control.recorder"] = json.dumps({"model": p["model"], "mode": p["mode"],
                                                             "sequence": "dds" if p["executor"] != "events" else "none"})
    node.get_logger().info(f"recording {len(topics)} contract topics to {out}")
    with_info = p["executor"] != "events"
    node._sea_subs = []
    node._sea_ps_subs = {}                                 # per-sample topic -> its subscription (drain: matched publishers)
    node._sea_counts = {}
    node._sea_last = {}                                    # per-sample topic -> highest header.stamp recorded [ns]
    node._sea_t_last = time.monotonic()
    node._sea_drain = {k: p[k] for k in ("drain.final_stamp_ns", "drain.quiet_s", "drain.timeout_s")}
    node._sea_writer = writer                              # drain: nothing to wait for once a write failed

    def lost(e: BagError) -> None:
        """A write failed (disk full, ...): log the reason once; the writer counts the lost messages."""
        if writer.lost == 1:
            node.get_logger().error(f"{e}")

    def note(name: str, data: bytes, per_sample: bool) -> None:
        node._sea_t_last = time.monotonic()
        if per_sample:
            node._sea_last[name] = max(node._sea_last.get(name, -1), _stamp_ns(data))
    for t in topics:
        q = _qos_dict(contract, t, str(p["mode"]), int(p["queue_depth"]))
        cid = writer.add_topic(t.name, t.type, q)
        qos = QoSProfile(
            reliability={"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}[q["reliability"]],
            history={"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}[q["history"]],
            depth=int(q["depth"]),
            durability={"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}[q["durability"]],
        )
        from sea_control.contract import msg_class

        if with_info:
            def take(data: bytes, info: Dict[str, Any], _cid: int = cid, _name: str = t.name,
                     _ps: bool = t.per_sample) -> None:
                try:
                    writer.write(_cid, data, int(info.get("received_timestamp") or time.time_ns()),
                                 int(info.get("source_timestamp") or 0) or None,
                                 int(info.get("publication_sequence_number") or 0))
                except BagError as e:
                    return lost(e)
                node._sea_counts[_name] = node._sea_counts.get(_name, 0) + 1
                note(_name, data, _ps)

            def cb(data: bytes, info: Dict[str, Any], _take: Callable = take, _i: int = len(node._sea_subs)) -> None:
                _take(data, info)
                _take_queued(node._sea_subs[_i], _take)
        else:  # EventsExecutor (rclpy 7.1) cannot deliver MessageInfo: receive time, sequence 0 (not known)
            def cb(data: bytes, _cid: int = cid, _name: str = t.name,  # type: ignore[misc]
                   _ps: bool = t.per_sample) -> None:
                n = node._sea_counts.get(_name, 0) + 1
                try:
                    # until session 16 the recorder's own count stood here, which sea_analyze read as DDS
                    # sequence numbers: "0 missing (DDS seq)" for a real-time bag missing 92 % of its samples
                    writer.write(_cid, data, time.time_ns(), None, 0)
                except BagError as e:
                    return lost(e)
                node._sea_counts[_name] = n
                note(_name, data, _ps)

        node._sea_subs.append(node.create_subscription(msg_class(t.type), t.name, cb, qos, raw=True))
        if t.per_sample:
            node._sea_ps_subs[t.name] = node._sea_subs[-1]
    # wall-clock timers: with use_sim_time (sea_run) a node-clock timer stops with /clock, and the last
    # chunk would wait for the next write, or the close
    from rclpy.clock import Clock, ClockType

    steady = Clock(clock_type=ClockType.STEADY_TIME)
    node.create_timer(max(0.005, float(p["flush_period_s"]) / 2), writer.maybe_flush, clock=steady)
    _diagnostics(node, writer, contract)

    if p["snapshot_parameters"]:
        seen: Set[str] = set()
        pending: Dict[str, Any] = {}

        def ask(full: str) -> None:
            lc = node.create_client(ListParameters, f"{full}/list_parameters")
            gc = node.create_client(GetParameters, f"{full}/get_parameters")
            pending[full] = (lc, gc)

            def got_values(fut: Any, names: List[str]) -> None:
                res = fut.result()
                if res is not None:
                    writer.record_parameters(full.lstrip("/"), {n: _py(v) for n, v in zip(names, res.values)})
                    node.get_logger().info(f"recorded {len(names)} parameters of {full}")

            def got_names(fut: Any) -> None:
                res = fut.result()
                if res is None:
                    return
                names = list(res.result.names)
                gf = gc.call_async(GetParameters.Request(names=names))
                gf.add_done_callback(lambda f: got_values(f, names))

            lc.call_async(ListParameters.Request(depth=0)).add_done_callback(got_names)

        def poll_graph() -> None:
            for name, ns in node.get_node_names_and_namespaces():
                full = (ns.rstrip("/") + "/" + name)
                if name == node.get_name() or full in seen or name.startswith("_"):
                    continue
                srv = f"{full}/get_parameters"
                if srv not in {s for s, _ in node.get_service_names_and_types()}:
                    continue
                seen.add(full)
                ask(full)

        node.create_timer(0.25, poll_graph, clock=steady)
    # the recorder's own parameters are known now; so are those of a params file it was started with
    # (sea_run passes every node's resolved parameters that way): recorded at once, so that even a run
    # shorter than service discovery has them; the service snapshots above merge into them later
    for path in params_files(sys.argv if cli_args is None else cli_args):
        try:
            from sea_control.params import load_params_file
            for sect, vals in load_params_file(path).items():
                if sect not in ("**", "*", "recorder"):
                    writer.record_parameters(sect, vals)
        except Exception as e:  # a params file the node itself could read; never fatal here
            node.get_logger().warn(f"could not record params file {path}: {e}")
    writer.record_parameters("recorder", p)
    node.sea_drain = lambda spin_once: drain(node, spin_once)   # used by sea_run's single process
    return node, writer


def main(argv: Optional[List[str]] = None) -> int:
    """Console script / ``ros2 run sea_control recorder``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    args = list(sys.argv if argv is None else argv)
    from sea_control.nodes.param_guard import ROS_SPECS
    from sea_control.nodes.runner import check_overrides, print_text, start_rclpy, stray_argument, usage_text, wants_help
    from sea_control.params import ParamError

    stray = stray_argument(args)
    if stray:  # as runner.run_nodes refuses them for the other nodes
        print(f"recorder: error: {stray}", file=sys.stderr)
        return 2
    if wants_help(args):
        print_text(usage_text("recorder", TABLE))
        return 0
    try:  # the table's reason for a bad params file or -p value, before rclpy raises its own
        check_overrides("recorder", TABLE, args, skip={s.name for s in ROS_SPECS})   # rclpy's own: checked by the node
    except ParamError as e:
        print(f"recorder: error: {e}", file=sys.stderr)
        return 2

    stop = {"flag": False}

    def on_term(signum: int, frame: Any) -> None:
        stop["flag"] = True

    # SIGINT/SIGTERM/SIGHUP set a flag (rclpy's own handler would shut the context down: no drain possible)
    start = start_rclpy("recorder", args, on_term, "no bag written")
    if start.early_signal is not None:   # during the imports
        return 0
    if start.refused:
        return 2
    old_handlers = start.old_handlers
    node = writer = None
    try:
        from rclpy.exceptions import ParameterException

        try:
            node, writer = make_node()
        except (ParamError, ValueError, BagError, ParameterException) as e:
            print(f"recorder: error: {e}", file=sys.stderr)
            return 2
        except OSError as e:  # output not creatable / writable
            print(f"recorder: error: cannot create the bag: {e.filename}: {e.strerror}: expected a writable new directory",
                  file=sys.stderr)
            return 2
        ex_name = node.get_parameter("executor").value
        if ex_name == "events":
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            from rclpy.executors import SingleThreadedExecutor
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        never = rclpy.task.Future()
        while rclpy.ok() and not stop["flag"]:
            if ex_name == "events":  # its spin() busy-loops and ignores SIGINT; this does neither
                executor.spin_until_future_complete(never, timeout_sec=0.1)
            else:
                executor.spin_once(timeout_sec=0.1)
        if rclpy.ok():
            if ex_name == "events":
                drain(node, lambda t: executor.spin_until_future_complete(never, timeout_sec=t))
            else:
                drain(node, lambda t: executor.spin_once(timeout_sec=t))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if writer is not None:
            writer.close()                                 # never raises: a write failure is in writer.error
            if writer.error is None:
                n = sum(node._sea_counts.values()) if node is not None else 0
                print(f"recorder: wrote {n} messages to {writer.path}", file=sys.stderr)
            else:
                print(f"recorder: error: {writer.failure()}", file=sys.stderr)
        from sea_control.nodes.runner import teardown_watchdog

        teardown_watchdog()  # the bag is closed: only DDS teardown is left (runner.TEARDOWN_TIMEOUT_S)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        teardown_watchdog(False)
        for sg, h in old_handlers.items():
            signal.signal(sg, h)
    return 1 if writer is not None and writer.error is not None else 0


if __name__ == "__main__":
    sys.exit(main())
