"""``main()`` of every sea_control executable: start nodes, spin, stop cleanly.

:func:`run_nodes` creates the nodes of one process on one executor (``events``
or ``single_threaded``, the ``executor`` parameter of
:data:`sea_control.nodes.base.COMMON_SPECS`), installs SIGINT/SIGTERM handlers
before ``rclpy.init`` (so a signal during start-up also ends in a clean stop),
enters SCHED_FIFO once the nodes are built (:mod:`sea_control.nodes.rt_sched`),
and spins as a loop of ``spin_until_future_complete(stop, timeout_sec=0.1)``.
On stop every node's ``shutdown()`` runs, the recorder drains and closes its
bag, and the status is 0 (signal or :func:`~sea_control.nodes.base.request_stop`),
2 for a node that cannot start (one-line reason on stderr), or 1 when a
shutdown failed.
"""
from __future__ import annotations

import gc
import signal
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Type

import rclpy

from sea_control.console import print_text  # re-exported (recorder.main)
from sea_control.nodes import rt_sched
from sea_control.nodes.base import COMMON_SPECS, SeaNode, StartupError
from sea_control.nodes.cli_args import check_overrides, ros_args_overrides
from sea_control.params import ParamError, ParamSpec, ParamTable

#: Longest DDS teardown [s] (destroy_node, rclpy.shutdown) before the process gives up on it.
#: Fast DDS 2.14 can deadlock destroying a participant while remote ones leave at the same moment
#: (seen twice in about 100 stops of test_nodes' graph, whose nodes all stop at once: the main
#: thread spins in DomainParticipant::set_listener, a receive thread waits in onReaderDiscovery for
#: the mutex it holds). The data is safe by then (shutdown() and the recorder's close ran before).
TEARDOWN_TIMEOUT_S = 10.0

__all__ = ["run_nodes", "run_node", "start_rclpy", "RclpyStart", "offline_table", "usage", "usage_text", "wants_help", "stray_argument", "bad_ros_arguments", "check_overrides", "print_text"]


def teardown_watchdog(on: bool = True) -> None:
    """Arm (or disarm) the teardown watchdog: if DDS teardown takes :data:`TEARDOWN_TIMEOUT_S`, every
    thread's traceback goes to stderr ("Timeout (0:00:10)!") and the process exits with status 1.
    faulthandler's watchdog is a C thread: it fires even while the main thread spins in C++ holding the GIL."""
    import faulthandler

    if on:
        faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT_S, exit=True)
    else:
        faulthandler.cancel_dump_traceback_later()


def _destroy(node: Any) -> None:
    """``node.destroy_node()`` under the teardown watchdog (its data is already safe)."""
    teardown_watchdog()
    try:
        node.destroy_node()
    finally:
        teardown_watchdog(False)


def offline_table(cls: Type[SeaNode], early: Optional[Mapping[str, Any]] = None,
                  switches: Optional[List[Tuple[ParamSpec, Any]]] = None) -> ParamTable:
    """The parameter table node class ``cls`` declares (common parameters first), built without ROS.

    ``early``: values of the read-only switches the class reads before building its
    table (``model`` of dob/plant_sim, ``trajectory`` of gait_trajectory); default: their defaults.
    ``switches``, if given, receives each switch read and the value the table was built for.
    """
    early = dict(early or {})
    obj = cls.__new__(cls)
    def declare_early(spec: ParamSpec) -> Any:
        v = spec.coerce(early.get(spec.name, spec.default))
        r = spec.check_range(v, prefix=f"{cls.NODE_NAME}.")
        if r:
            raise ParamError(r)
        if switches is not None:
            switches.append((spec, v))
        return v

    obj.declare_early = declare_early  # type: ignore[method-assign]
    own = obj.make_table()
    return ParamTable(own.section, list(COMMON_SPECS) + list(own.specs), own.checks)


def _range(spec: ParamSpec) -> str:
    if spec.choices:
        return "{" + ", ".join(spec.choices) + "}"
    if spec.min is None and spec.max is None:
        return ""
    if spec.step is not None:
        return spec.range_text().replace(spec.name + " in ", "", 1).replace(spec.name, "x", 1)
    lo = "(" if spec.min_exclusive else "["
    hi = ")" if spec.max_exclusive else "]"
    integer = spec.type is int or (spec.type is list and spec.element_type is int)
    num = (lambda x: f"{int(x)}") if integer else (lambda x: f"{x:g}")   # seed [0, 2147483647], not 2.14748e+09
    return f"{lo}{'' if spec.min is None else num(spec.min)}, {'' if spec.max is None else num(spec.max)}{hi}"


def usage(cls: Type[SeaNode], argv: Sequence[str]) -> str:
    """``--help`` text: how to start the node and every parameter (default, units, range, description)."""
    early = ros_args_overrides(argv, cls.NODE_NAME)["-p"]  # -p model:=rfsea_linkage selects the table it prints
    switches: List[Tuple[ParamSpec, Any]] = []
    text = usage_text(cls.NODE_NAME, offline_table(cls, early, switches))
    for spec, v in switches:  # the table depends on a switch: say for which value, and how to see the others
        others = [c for c in spec.choices or () if c != v]
        if others:
            text += (f"\n(The parameters of {spec.name} {v!r}. For {' or '.join(repr(c) for c in others)}: "
                     f"{cls.NODE_NAME} --help --ros-args -p {spec.name}:={others[0]})")
    return text


def usage_text(name: str, table: ParamTable) -> str:
    """``--help`` text of node ``name`` from its parameter table."""
    lines = [f"usage: {name} [--help] [--ros-args [--params-file FILE] [-p NAME:=VALUE ...] [-r __node:=NEW_NAME]]",
             f"ROS 2 node {name!r} of sea_control (on a ROS install: ros2 run sea_control {name} ...).",
             "Parameters (also set at run time: a change is validated and applied at the next sample; ro = read-only):"]
    rows = [(sp.name, repr(sp.default), sp.units or "-", _range(sp), ("ro " if sp.read_only else "") + sp.description)
            for sp in table.specs]
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    lines += [f"  {r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  {r[4]}" for r in rows]
    return "\n".join(lines)


def _own_args(argv: Sequence[str]) -> List[str]:
    """The program's own arguments: those before ``--ros-args``."""
    argv = list(argv)
    return argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]


def stray_argument(argv: Sequence[str]) -> Optional[str]:
    """Why the program's own arguments (before ``--ros-args``) hold one that is neither ``-h`` nor ``--help``, or None."""
    stray = [a for a in _own_args(argv) if a not in ("-h", "--help")]
    if not stray:
        return None
    return (f"unexpected argument {stray[0]!r}: expected --help, or ROS arguments after --ros-args "
            "(--params-file FILE, -p NAME:=VALUE)")


def bad_ros_arguments(argv: Sequence[str], e: Exception) -> str:
    """The reason for arguments ``rclpy.init`` refused (``e``): rcl's unknown ones named, and what it takes."""
    what = f"unknown ROS argument(s) {str(e).strip('[]')}" if type(e).__name__ == "UnknownROSArgsError" else str(e)
    return (f"bad ROS arguments {list(argv[1:])}: {what}: expected --params-file FILE, -p NAME:=VALUE, "
            "-r FROM:=TO after --ros-args")


def wants_help(argv: Sequence[str]) -> bool:
    """``-h``/``--help`` among the program's arguments: before ``--ros-args``, or after it (neither is a
    ROS argument, so ``NODE --ros-args -p model:=rfsea_linkage --help`` asks for help too, not an error)."""
    args = list(argv)[1:]
    return "-h" in args or "--help" in args


@dataclass
class RclpyStart:
    """What :func:`start_rclpy` did: the handlers it replaced, and why it did not start rclpy (if so)."""

    old_handlers: Dict[int, Any]
    early_signal: Optional[int] = None   # a signal during the imports: nothing started, handlers restored
    refused: bool = False                # rcl refused the arguments: reason on stderr, handlers restored


def start_rclpy(name: str, argv: Sequence[str], handler: Callable[[int, Any], None], what_not_done: str) -> RclpyStart:
    """Install ``handler`` for SIGINT/SIGTERM/SIGHUP, then ``rclpy.init`` (without rclpy's own handlers).

    The handlers go first, so a signal during start-up also ends in a clean stop; a signal caught
    while Python imported numpy, scipy and rclpy (:mod:`sea_control.nodes`) stops here, saying
    ``what_not_done`` (e.g. ``"nothing started"``), and arguments rcl refuses get
    :func:`bad_ros_arguments` on stderr as ``name: error: ...``. Used by :func:`run_nodes` and the
    recorder's ``main``.
    """
    from rclpy.signals import SignalHandlerOptions

    from sea_control.nodes import stop_if_signalled_early

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    early = stop_if_signalled_early(name, old, what_not_done)
    if early is not None:
        return RclpyStart(old, early_signal=early)
    try:
        rclpy.init(args=list(argv), signal_handler_options=SignalHandlerOptions.NO)
    except Exception as e:  # rcl rejected the arguments
        for sig, h in old.items():
            signal.signal(sig, h)
        print(f"{name}: error: {bad_ros_arguments(argv, e)}", file=sys.stderr)
        return RclpyStart(old, refused=True)
    return RclpyStart(old)


def _make_executor(kind: str) -> Any:
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def run_nodes(node_classes: Sequence[Type[SeaNode]], argv: Optional[Sequence[str]] = None, executor: Optional[str] = None,
              extra: Optional[Sequence[Any]] = None, signal_status: bool = False) -> int:
    """Create ``node_classes`` in one process on one executor and spin until stopped.

    ``extra``: factories ``f() -> (node, close)`` of further rclpy nodes (the
    recorder) spun on the same executor; ``close()`` runs after the others stop.
    Returns the process exit status: 0 after SIGINT/SIGTERM/SIGHUP or a node's
    :meth:`request_stop`, 2 when a node cannot start (reason on stderr).
    With ``signal_status`` (``sea_run --single-process``: a run cut short is not a
    success) a signal gives 128 + its number instead of 0.
    """
    argv = list(sys.argv if argv is None else argv)
    stray = stray_argument(argv)
    if node_classes and stray:
        print(f"{node_classes[0].NODE_NAME}: error: {stray}", file=sys.stderr)
        return 2
    if node_classes and wants_help(argv):
        try:
            print_text("\n\n".join(usage(cls, argv) for cls in node_classes))
        except (ParamError, ValueError) as e:
            print(f"{node_classes[0].NODE_NAME}: error: {e}", file=sys.stderr)
            return 2
        return 0
    stop = rclpy.task.Future()

    def _handler(signum: int, _frame: Any) -> None:
        if not stop.done():
            stop.set_result(signal.Signals(signum).name)

    name = getattr(node_classes[0], "NODE_NAME", "sea_control") if node_classes else "sea_control"
    try:  # a malformed params file gets our reason, not rcl's parser trace
        ros_args_overrides(argv, name)
    except ParamError as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        return 2
    start = start_rclpy(name, argv, _handler, "nothing started")
    if start.early_signal is not None:
        return 128 + start.early_signal if signal_status else 0
    if start.refused:
        return 2
    old = start.old_handlers
    nodes: List[SeaNode] = []
    others: List[Any] = []
    status = 0
    try:
        try:
            for cls in node_classes:
                nodes.append(cls(argv=argv))
            for f in extra or ():
                others.append(f())
        except (StartupError, ParamError, ValueError) as e:
            print(f"{getattr(cls, 'NODE_NAME', cls.__name__)}: error: {e}", file=sys.stderr)
            return 2
        kind = executor or str(nodes[0].values["executor"])
        ex = _make_executor(kind)
        for n in nodes:  # rclpy's first log call from a file costs ~40 ms (inspect walks every module):
            n.get_logger().info(f"ready: {n.mode} mode")  # pay it now, not at the first fault mid-run
        # the start-up objects (numpy, scipy, rclpy, the cores' matrices) move to the permanent
        # generation, so no later collection walks them: shorter pauses in the per-sample callbacks
        gc.collect()
        gc.freeze()
        rt_sched.enter_for_nodes(nodes)
        for n in nodes:
            n._stop_future = stop
            ex.add_node(n)
        for n, _ in others:
            ex.add_node(n)
        while not stop.done() and rclpy.ok():
            ex.spin_until_future_complete(stop, timeout_sec=0.1)
        res = stop.result() if stop.done() else None
        if isinstance(res, str) and others:
            # a signal cut the run short: nothing moves while the recorder drains (spun on this executor, a
            # real-time plant's timer ran on for the 5 s drain timeout), and the drain ends on a quiet
            # period, as the run's final stamp never comes (sea_run --processes stops the nodes first)
            for n in nodes:
                ex.remove_node(n)
            for n, _ in others:
                if isinstance(getattr(n, "_sea_drain", None), dict):
                    n._sea_drain["drain.final_stamp_ns"] = -1
        if others:  # the nodes' last messages (the plant's final /diagnostics, published as it stopped) reach
            t_end = time.monotonic() + 0.2   # the recorder's callbacks only through the executor: until session 16
            while time.monotonic() < t_end:  # a drain with nothing lagging ended at once and the bag missed them
                ex.spin_once(timeout_sec=0.02)
        for n, _ in others:  # let the recorder drain what is still queued (sea_control.nodes.recorder.drain)
            d = getattr(n, "sea_drain", None)
            if d is not None:
                d(lambda t: ex.spin_once(timeout_sec=t))
        if isinstance(res, int):
            status = res
        elif isinstance(res, str) and signal_status:
            status = 128 + int(signal.Signals[res])
        for n in nodes:
            n.get_logger().info(f"stopping ({res})")
    finally:
        rt_sched.leave_fifo()  # shutdown and DDS teardown on the time-sharing scheduler
        for n in nodes:
            try:
                n.shutdown()
            except Exception as e:  # a failing shutdown must not hide the others
                print(f"{n.NODE_NAME}: shutdown failed: {e}", file=sys.stderr)
                status = status or 1
            _destroy(n)
        for n, close in others:
            try:
                close()
            except Exception as e:  # the recorder's write failure: reported, the others still close
                print(f"{n.get_name()}: error: {e}", file=sys.stderr)
                status = status or 1
            finally:
                _destroy(n)
        teardown_watchdog()  # DDS teardown only (see TEARDOWN_TIMEOUT_S)
        if rclpy.ok():
            rclpy.shutdown()
        teardown_watchdog(False)
        for sig, h in old.items():
            signal.signal(sig, h)
    return status


def run_node(node_cls: Type[SeaNode], argv: Optional[Sequence[str]] = None) -> int:
    """``main()`` body of one node executable."""
    return run_nodes([node_cls], argv)
