"""How the recorder knows it has everything, and how it keeps up: :func:`drain` on stop, batched takes.

Split from :mod:`sea_control.nodes.recorder` (which re-exports these names). The node attributes
read here (``_sea_drain``, ``_sea_last``, ``_sea_t_last``, ``_sea_ps_subs``, ``_sea_writer``) are
set by :func:`sea_control.nodes.recorder.make_node`.
"""
from __future__ import annotations

import struct
import sys
import time
from typing import Any, Callable, Dict, List


def _stamp_ns(data: bytes) -> int:
    """``header.stamp`` [ns] of a raw CDR message whose first field is a std_msgs/Header (-1 if too short)."""
    if len(data) < 12:
        return -1
    sec, nsec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)  # after the 4-byte encapsulation
    return int(sec) * 1_000_000_000 + int(nsec)


def lagging(node: Any) -> List[str]:
    """Per-sample topics not yet recorded up to ``drain.final_stamp_ns`` (or all, before a quiet period):
    those recorded so far and those with a matched publisher but nothing recorded yet. A topic whose
    publishers are gone is not waited for once ``drain.quiet_s`` passed without a message (a run cut
    short: sea_run stops the nodes first, and the final stamp never comes)."""
    final = int(node._sea_drain["drain.final_stamp_ns"])
    quiet = time.monotonic() - node._sea_t_last >= float(node._sea_drain["drain.quiet_s"])
    if final < 0:
        return [] if quiet else sorted(node._sea_last)
    published = {t for t, sub in node._sea_ps_subs.items() if sub.get_publisher_count() > 0}
    return sorted(t for t in set(node._sea_last) | published
                  if node._sea_last.get(t, -1) < final and (t in published or not quiet))


def drain(node: Any, spin_once: Callable[[float], None]) -> List[str]:
    """Spin until :func:`lagging` is empty or ``drain.timeout_s``; returns (and reports) what still lags.

    Called on stop, before the bag is closed: the recorder may be behind the
    graph (under load it has a backlog when the plant ends), and a fixed wait
    lost the last sample's messages. After a write failure nothing more can be
    recorded, so it returns at once.
    """
    writer = getattr(node, "_sea_writer", None)
    if writer is not None and writer.error is not None:
        return []
    until = time.monotonic() + float(node._sea_drain["drain.timeout_s"])
    while lagging(node) and time.monotonic() < until:
        spin_once(0.05)
    late = lagging(node)
    if late:
        print(f"recorder: drain timeout after {node._sea_drain['drain.timeout_s']} s: "
              f"{', '.join(f'{t} (last {node._sea_last.get(t, -1)} ns)' for t in late)} not complete", file=sys.stderr)
    return late


#: Messages a subscription callback takes from its own queue after the one the executor gave it
#: (SingleThreadedExecutor). One executor wake-up per message costs about 1 ms of Python on a slow
#: host: at 1 kHz the recorder then fell behind (600 ms of received messages not yet written at a
#: SIGKILL, test_recorder.py); taken in batches it keeps up. The timers still run between batches.
QUEUE_BATCH = 50


def _take_queued(sub: Any, take: Callable[[bytes, Dict[str, Any]], None]) -> None:
    """Up to :data:`QUEUE_BATCH` messages already queued on ``sub``, with their MessageInfo, to ``take``."""
    from rclpy.exceptions import InvalidHandle

    for _ in range(QUEUE_BATCH):
        try:
            with sub.handle:
                got = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:   # destroyed at shutdown
            return
        if got is None:
            return
        take(*got)
