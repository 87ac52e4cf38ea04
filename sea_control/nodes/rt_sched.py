"""Real-time scheduling of a node process: SCHED_FIFO for its threads, with a runaway guard.

No rclpy import. :func:`enter_fifo` moves every thread of the calling process
(the executor thread *and* the DDS receive threads, which wake the executor on
each message) to ``SCHED_FIFO`` at one priority, so the per-sample chain
plant -> FSF -> DOB -> plant is not queued behind time-sharing work on a
loaded machine. ``run_nodes`` calls it (through :func:`enter_for_nodes`) once
the process's nodes are built: DDS participant, publishers, subscriptions and
timers created, the first log line written, ``gc.freeze()`` done; before the
executor's first spin, so the discovery of the other nodes and the plant's
priming already run on FIFO (no stall in any run of the benchmarks or the test
suite). Applied from the process's first instruction instead (``chrt -f 50
sea_run ...``), two of four processes spun at 100 % CPU during start-up here
and starved the machine for minutes.

The guard: ``RLIMIT_RTTIME`` (CPU time a real-time thread may take without
blocking) is set to ``guard_s``, its hard limit to twice that. A thread that
runs that long without blocking sends the process SIGXCPU; the handler
(:func:`install_guard`, installed before FIFO is entered) puts every thread back
on ``SCHED_OTHER`` and reports it. Python runs the handler on the main thread
at its next bytecode (within the executor's 0.1 s wait), so a runaway callback
costs one core for about ``guard_s`` instead of freezing the machine; the kernel
kills the process at the hard limit if even that fails. What it catches: a thread
that never blocks, i.e. a runaway executor callback or native (DDS) thread. A
spinning Python *worker* thread escapes it while the main thread keeps waking,
because every GIL hand-off blocks the worker and restarts its count (measured);
the nodes run no Python worker threads. :func:`leave_fifo` runs
before shutdown.

Measured here (``bench/bench_ros.py``, OSL graph at 450 Hz, 4 processes on 2
cores, 60 s): 99.71-99.99 % fresh commands with every thread on ``SCHED_FIFO`` 50,
99.47-99.72 % on ``SCHED_OTHER`` in the same benchmark run (77.7-99.7 % on a
noisier host); FIFO on the executor thread only: 99.50 %.
On a real Jazzy install the user needs the ``rtprio`` right (e.g. a line
``@realtime - rtprio 98`` in ``/etc/security/limits.conf`` and membership of
that group), as for ros2_control's controller manager; without it
:func:`enter_fifo` returns the reason and the node stays on ``SCHED_OTHER``.

Examples
--------
>>> enter_fifo(0)
(False, 'realtime.sched_priority is 0: time-sharing scheduler (SCHED_OTHER)')
"""
from __future__ import annotations

import os
import signal
from typing import Any, Callable, List, Optional, Sequence, Tuple

_state: dict = {"priority": 0}  # the SCHED_FIFO priority this process is on (0: SCHED_OTHER)


def _threads() -> List[int]:
    """Thread ids of this process (Linux: ``/proc/self/task``)."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def _set_all(policy: int, priority: int) -> Tuple[int, Optional[str]]:
    """Set ``policy``/``priority`` on every thread; ``(n_threads, first_error)``.

    Repeated until no new thread appears: one that a not-yet-moved thread creates
    during a pass inherits the old policy and is caught by the next pass."""
    done: set = set()
    err = None
    for _ in range(5):
        todo = [t for t in _threads() if t not in done]
        if not todo:
            break
        for tid in todo:
            done.add(tid)
            try:
                os.sched_setscheduler(tid, policy, os.sched_param(priority))
            except ProcessLookupError:  # the thread ended meanwhile
                continue
            except OSError as e:
                err = err or f"{e.strerror or e} (thread {tid})"
    return len(set(_threads()) & done), err


def enter_fifo(priority: int, guard_s: float = 1.0) -> Tuple[bool, str]:
    """Put every thread of this process on ``SCHED_FIFO`` at ``priority`` (1-98).

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority; 0 leaves the process on SCHED_OTHER.
    guard_s : float
        ``RLIMIT_RTTIME`` soft limit [s]: CPU time a thread may use without
        blocking before the guard demotes the process (hard limit 2 * guard_s).

    Returns
    -------
    (ok, message) : (bool, str)
        ``ok`` False with the reason when the process stays on SCHED_OTHER.
    """
    if priority <= 0:
        return False, "realtime.sched_priority is 0: time-sharing scheduler (SCHED_OTHER)"
    if not hasattr(os, "sched_setscheduler") or not hasattr(os, "SCHED_FIFO"):
        return False, "SCHED_FIFO is not available on this platform: time-sharing scheduler"
    try:
        import resource

        us = int(guard_s * 1e6)
        hard = resource.getrlimit(resource.RLIMIT_RTTIME)[1]
        new_hard = 2 * us if hard == resource.RLIM_INFINITY else min(hard, 2 * us)
        soft = min(us, new_hard // 2)  # below the hard limit, or SIGKILL comes without SIGXCPU
        if soft <= 0:
            raise ValueError(f"hard limit {hard} us leaves no room for a soft limit")
        resource.setrlimit(resource.RLIMIT_RTTIME, (soft, new_hard))
    except (ImportError, AttributeError, ValueError, OSError) as e:
        return False, f"cannot set the runaway guard RLIMIT_RTTIME ({e}): SCHED_FIFO not entered"
    n, err = _set_all(os.SCHED_FIFO, priority)
    if err is not None:
        _set_all(os.SCHED_OTHER, 0)
        return False, (f"SCHED_FIFO priority {priority} refused: {err}; grant the rtprio right (limits.conf "
                       f"'@realtime - rtprio 98') or set realtime.sched_priority:=0. Staying on SCHED_OTHER")
    _state["priority"] = priority
    return True, f"SCHED_FIFO priority {priority} on {n} threads (runaway guard {guard_s:g} s)"


def leave_fifo() -> None:
    """Every thread back on SCHED_OTHER (before shutdown, and by the guard)."""
    if _state["priority"] > 0 and hasattr(os, "SCHED_OTHER"):
        _set_all(os.SCHED_OTHER, 0)
        _state["priority"] = 0


def in_fifo() -> bool:
    """True while this process is on SCHED_FIFO (set by :func:`enter_fifo`)."""
    return _state["priority"] > 0


def install_guard(on_runaway: Callable[[str], Any]) -> None:
    """SIGXCPU handler: demote the process and call ``on_runaway(reason)``."""
    if not hasattr(signal, "SIGXCPU"):
        return

    def _handler(_signum: int, _frame: Any) -> None:
        was = _state["priority"]
        leave_fifo()
        on_runaway(f"a thread ran {'' if was else 'again '}past the RLIMIT_RTTIME guard on SCHED_FIFO "
                   f"{was}: back on SCHED_OTHER for the rest of the run")

    signal.signal(signal.SIGXCPU, _handler)


def enter_for_nodes(nodes: Sequence[Any]) -> None:
    """Real-time mode: SCHED_FIFO at the highest ``realtime.sched_priority`` of the
    process's nodes (``sea_control.nodes.base.SeaNode``, in ``run_nodes`` once they are
    built, before the first spin). The result is logged (a warning when refused) and set as every node's
    ``scheduler`` (in its ``/diagnostics``); the guard raises a ``missed_deadline`` fault."""
    rt = [n for n in nodes if n.mode == "realtime"]
    if not rt:
        return
    prio = max(int(n.values["realtime.sched_priority"]) for n in rt)

    def _runaway(reason: str) -> None:
        for n in rt:
            n.scheduler = reason
            n.fault("missed_deadline", reason)

    ok, msg = False, ""
    if prio > 0:
        try:  # the guard first: a SIGXCPU must never meet the default action (terminate)
            install_guard(_runaway)
        except ValueError as e:  # signal handlers can only be installed from the main thread
            msg = f"SCHED_FIFO not entered: the runaway guard needs the main thread ({e}); staying on SCHED_OTHER"
    if not msg:
        ok, msg = enter_fifo(prio)
    for n in rt:
        n.scheduler = msg
    (rt[0].get_logger().info if ok or prio == 0 else rt[0].get_logger().warning)(msg)
