"""Shared fixtures for the ROS tests: one ROS_DOMAIN_ID per test, localhost discovery.

Domain ids 100-140 belong to the node-suite tests (the recorder/analysis tests
use 150-199). Each test that asks for ``ros_domain`` gets the next id of the
range, offset by the pytest process id so that two concurrent runs rarely
collide, and the environment of the test (and of every subprocess it starts)
has ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.

Also here: ``start_node`` (a node executable as a subprocess), ``read_line`` / ``wait_for_line``
(a subprocess's output line within a deadline, not a blocking ``readline``), and the bags of the
shortened runs that the test_analysis_*.py modules share (``fr_bag``, ``rf_bag``; made once per session).
"""
from __future__ import annotations

import itertools
import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, List, Optional, Tuple

import pytest

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
_ids = itertools.count()
LO, HI = 100, 140


def next_domain_id() -> int:
    return LO + (os.getpid() + next(_ids)) % (HI - LO + 1)


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> int:
    did = next_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return did


@pytest.fixture
def make_node(ros_domain: int, monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[..., Any]]:
    """``make_node(NodeClass, *ros_args)``: the node built as its executable would build it (argv
    ``[name, --ros-args, *ros_args]``) on a context of its own; destroyed and shut down afterwards."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    monkeypatch.chdir(REPO)  # the params files' relative paths
    contexts: List[Any] = []
    nodes: List[Any] = []

    def make(cls: Any, *ros_args: str) -> Any:
        argv = [cls.NODE_NAME, "--ros-args", *ros_args]
        ctx = Context()
        rclpy.init(args=argv, context=ctx, domain_id=ros_domain, signal_handler_options=SignalHandlerOptions.NO)
        contexts.append(ctx)
        nodes.append(cls(argv=argv, context=ctx))
        return nodes[-1]

    try:
        yield make
    finally:
        try:
            for n in nodes:
                n.destroy_node()
        finally:
            for ctx in contexts:
                rclpy.shutdown(context=ctx)


def spin_until(nodes: List[Any], cond: Callable[[], bool], timeout_s: float = 20.0) -> bool:
    """Spin ``nodes`` (each on an executor of its own context, in turns) until ``cond()`` or ``timeout_s``
    [s] of wall time; returns ``cond()``. The nodes are taken off their executors afterwards."""
    import time

    from rclpy.executors import SingleThreadedExecutor

    exes = []
    for n in nodes:
        e = SingleThreadedExecutor(context=n.context)
        e.add_node(n)
        exes.append(e)
    try:
        t_end = time.monotonic() + timeout_s
        while not cond() and time.monotonic() < t_end:
            for e in exes:
                e.spin_once(timeout_sec=0.02)
        return cond()
    finally:
        for e, n in zip(exes, nodes):
            e.remove_node(n)
            e.shutdown()


def start_node(name: str, args: List[str]) -> subprocess.Popen:
    """``python -m sea_control.nodes.<name> --ros-args *args`` from the repository, stdout and stderr on one
    text pipe (the environment of the test: the ``ros_domain`` fixture's domain), with Python's faulthandler
    on, so that :func:`communicate_or_dump` can show where a process that does not stop is stuck."""
    p = subprocess.Popen([PY, "-m", f"sea_control.nodes.{name}", "--ros-args"] + args, cwd=REPO,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         env={**os.environ, "PYTHONFAULTHANDLER": "1"})
    _STARTED.append(p)
    return p


#: the processes of :func:`start_node` of the running test (killed after it, see _no_stray_nodes)
_STARTED: List[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _no_stray_nodes() -> Iterator[None]:
    """After each test, kill what :func:`start_node` started and the test left running (a failed assert
    before its own clean-up): a stray node lives on in the test's ROS domain, and a later test that draws
    the same domain sees it (session 19: a stray fsf_controller of a failed test_colcon kept a lockstep run
    going that should have timed out, and a stray state_estimator's /diagnostics failed another test)."""
    yield
    while _STARTED:
        p = _STARTED.pop()
        if p.poll() is None:
            p.kill()
            p.communicate()


def communicate_or_dump(p: subprocess.Popen, timeout: float, what: str) -> str:
    """``p.communicate(timeout)``'s output; if ``p`` (started by :func:`start_node`) has not exited by then,
    fail with what it printed and every thread's Python stack (SIGABRT: faulthandler's dump), not only
    "timed out" (session 19: plant_sim once logged "lockstep start" and then nothing for 60 s, twice
    under a loaded host, with no clue left where)."""
    try:
        return p.communicate(timeout=timeout)[0]
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGABRT)
        try:
            out = p.communicate(timeout=20)[0]
        except subprocess.TimeoutExpired:
            p.kill()
            out = p.communicate()[0]
        pytest.fail(f"{what}: not exited within {timeout} s; its output, then its threads' stacks (SIGABRT):\n{out[-12000:]}")


_EOF = "its output ended (end of file: it closed stdout or exited)"


def _next_line(p: subprocess.Popen, t_end: float) -> Tuple[Optional[str], str, str]:
    """(the next line of ``p.stdout``, "", "") if it is whole before ``time.monotonic()`` reaches ``t_end``,
    else (None, why not, the part of a line read).

    The pipe's file descriptor is read directly, a byte at a time, and never past the newline: what the
    process printed after the line stays in the pipe for a later ``p.communicate()``. (So ``p.stdout``,
    the file object, must not have been read before: what its buffer held would be missed.)"""
    fd = p.stdout.fileno()
    buf = bytearray()
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while True:
            left = t_end - time.monotonic()
            if left <= 0:
                return None, "no whole line in time", buf.decode(errors="replace")
            if not sel.select(left):
                continue
            b = os.read(fd, 1)
            if not b:
                return None, _EOF, buf.decode(errors="replace")
            buf += b
            if b == b"\n":
                return buf.decode(errors="replace"), "", ""


def _no_line(p: subprocess.Popen, expected: str, timeout: float, why: str, printed: str) -> AssertionError:
    """The failure of a wait for ``expected``: ``p`` is killed if it still runs, and the message names the
    expected line, why none came, everything the process printed and its return code."""
    if why == _EOF:  # at the end of its output a process is exiting: its status, if it comes
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
    killed = p.poll() is None
    if killed:
        p.kill()
    try:
        rest = p.communicate(timeout=10)[0] or ""
    except subprocess.TimeoutExpired:
        rest = "(its output could not be read to the end in 10 s)"
    if isinstance(rest, bytes):
        rest = rest.decode(errors="replace")
    cmd = " ".join(str(a) for a in p.args) if isinstance(p.args, (list, tuple)) else str(p.args)
    status = (f"still running, killed here (return code {p.returncode})" if killed
              else f"it exited with return code {p.returncode}")
    out = (printed + rest)[-3000:]
    return AssertionError(f"expected {expected} from `{cmd[:300]}` within {timeout:g} s: {why}; {status}. "
                          f"It printed (last 3000 characters):\n{out if out.strip() else '(nothing)'}")


def read_line(p: subprocess.Popen, timeout: float, expected: str) -> str:
    """The next line the subprocess ``p`` prints on its stdout pipe (a ``text`` or bytes pipe), read within
    ``timeout`` [s]: unlike ``p.stdout.readline()``, a process that prints nothing does not block the test
    until pytest-timeout. ``expected`` says which line the caller waits for; without a whole line in time,
    or at the end of the output, the test fails naming it, what the process printed and its return code
    (the process is killed if it still runs)."""
    line, why, partial = _next_line(p, time.monotonic() + timeout)
    if line is None:
        raise _no_line(p, expected, timeout, why, partial)
    return line


def wait_for_line(p: subprocess.Popen, text: str, timeout: float, lines: Optional[List[str]] = None) -> str:
    """Read the lines of ``p`` (appended to ``lines``) until one holds ``text``, within ``timeout`` [s] for
    all of them; that line. Fails as :func:`read_line` does, the lines read before included."""
    lines = [] if lines is None else lines
    t_end = time.monotonic() + timeout
    while True:
        line, why, partial = _next_line(p, t_end)
        if line is None:
            raise _no_line(p, f"a line holding {text!r}", timeout, why, "".join(lines) + partial)
        lines.append(line)
        if text in line:
            return line


@pytest.fixture(scope="session")
def fr_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Bag of a real shortened ``sea_run`` of the OSL frequency response (conftest_bags.SHORT_FR)."""
    from conftest_bags import SHORT_FR, sea_run_bag

    return sea_run_bag("config/run_osl_frequency_response.yaml", SHORT_FR, tmp_path_factory.getbasetemp())


@pytest.fixture(scope="session")
def rf_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Bag of a real shortened ``sea_run`` of the RFSEA mass estimation (conftest_bags.SHORT_RF, a load change)."""
    from conftest_bags import SHORT_RF, sea_run_bag

    return sea_run_bag("config/run_rfsea_mass_estimation.yaml", SHORT_RF, tmp_path_factory.getbasetemp())
