"""The ROS 2 nodes (thin adapters around the cores; see docs/readme/ros_nodes.md).

Started as an executable (a console script named like a node, ``ros2 run sea_control
<node>``, or ``python -m sea_control.nodes.<node>``), the package catches SIGINT, SIGTERM and
SIGHUP from its first import on: the imports of numpy, scipy and rclpy take about a second,
and a signal then gave a KeyboardInterrupt traceback (or, for SIGTERM, an exit 143 with an
empty log). The node's own handlers replace these before anything starts and read
:func:`early_signal`: a node signalled during start-up stops cleanly without starting.
Imported as a library (tests, ``sea_run``, ``sea_replay``), nothing is installed.
"""
from __future__ import annotations

import os
import signal
import sys
from typing import Any, List, Mapping, Optional

#: the executables of the package's nodes (setup.py's NODES)
EXECUTABLES = ("plant_sim", "state_estimator", "dob", "fsf_controller", "impedance_controller", "gait_trajectory",
               "recorder")
_EARLY: List[int] = []


def _as_executable() -> bool:
    a0 = sys.argv[0] if sys.argv else ""
    return a0 == "-m" or os.path.basename(a0) in EXECUTABLES   # "-m": runpy imports the packages of the module first


def node_class(name: str) -> Optional[type]:
    """The class of executable ``name`` (``sea_control.nodes.<name>``, the class whose ``NODE_NAME`` is
    ``name``); None if the module has none at its top level (the recorder: its ``TABLE`` instead)."""
    import importlib

    mod = importlib.import_module(f"sea_control.nodes.{name}")
    return next((c for c in vars(mod).values() if isinstance(c, type) and c.__dict__.get("NODE_NAME") == name), None)


def early_signal() -> Optional[int]:
    """The first SIGINT/SIGTERM/SIGHUP caught before the node installed its own handlers, or None."""
    return _EARLY[0] if _EARLY else None


def stop_if_signalled_early(name: str, old_handlers: Mapping[int, Any], what: str) -> Optional[int]:
    """The signal of :func:`early_signal`, after putting ``old_handlers`` back and saying on stderr
    that ``name`` stops (``what``: what it did not do, e.g. ``"nothing started"``); None if there was none."""
    early = early_signal()
    if early is None:
        return None
    for sig, h in old_handlers.items():
        signal.signal(sig, h)
    print(f"{name}: stopping ({signal.Signals(early).name} during start-up): {what}", file=sys.stderr)
    return early


if _as_executable():
    for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_sig, lambda signum, _frame: _EARLY.append(signum))
