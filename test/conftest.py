"""Shared fixtures for the ROS tests: one ROS_DOMAIN_ID per test, localhost discovery.

Domain ids 100-140 belong to the node-suite tests (the recorder/analysis tests
use 150-199). Each test that asks for ``ros_domain`` gets the next id of the
range, offset by the pytest process id so that two concurrent runs rarely
collide, and the environment of the test (and of every subprocess it starts)
has ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""
from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path
from typing import Any, Callable, Iterator, List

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
