"""Console output of the command-line tools, safe when its reader goes away.

``sea_experiment NAME | head``, ``sea_analyze BAG | head`` and ``NODE --help | head``
close the pipe before all is written: that is not an error. :func:`print_text`
prints and flushes; on a broken pipe the rest goes nowhere (stdout is pointed at
``/dev/null``, so the interpreter's final flush does not raise either) and the
caller's exit status stands. No rclpy import.
"""
from __future__ import annotations

import os
import sys


def print_text(text: str) -> None:
    """Print ``text`` to stdout and flush; a reader that closed the pipe early is not an error.

    >>> print_text("table")
    table
    """
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:  # the rest goes nowhere, and the interpreter's final flush must not raise either
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
