"""Loop-timing statistics and fault counters behind every node's ``/diagnostics``.

No rclpy import: :class:`LoopStats` and :class:`Faults` are plain Python, and
:func:`to_status_values` turns them into the ``(key, value)`` strings of a
``diagnostic_msgs/DiagnosticStatus``.

Examples
--------
>>> s = LoopStats(capacity=8)
>>> for i in range(5):
...     missed = s.record(period_s=0.002, latency_s=1e-4 * (i + 1))
>>> missed
False
>>> round(s.summary()["latency_p50_s"], 6), s.summary()["samples"]
(0.0003, 5)
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Deque, Dict, List, Tuple

from sea_control.contract import sample_stamp_ns

#: compute_error: a core refused a sample (e.g. a measurement the linkage cannot close); nothing was published for it.
#: bad_input: a message that does not decode to the contract's layout (field lengths, joint names and their order),
#:   or a publisher of another message type on an input topic (SeaNode.watch_input_types)
FAULTS = ("stale_input", "non_finite_input", "saturation", "rejected_parameter", "missed_deadline", "compute_error",
          "bad_input", "unstable_loop")


def _pct(sorted_vals: List[float], q: float) -> float:
    if not sorted_vals:
        return float("nan")
    i = min(len(sorted_vals) - 1, max(0, int(round(q * (len(sorted_vals) - 1)))))
    return sorted_vals[i]


@dataclass
class LoopStats:
    """Ring buffers of the last ``capacity`` loop periods and latencies [s].

    ``deadline_s`` > 0 counts a missed deadline whenever a latency exceeds it.
    """

    capacity: int = 4096
    deadline_s: float = 0.0
    samples: int = 0
    missed: int = 0
    _period: Deque[float] = field(default_factory=deque)
    _latency: Deque[float] = field(default_factory=deque)

    def record(self, period_s: float | None = None, latency_s: float | None = None) -> bool:
        """Add one sample; True if it missed its deadline."""
        self.samples += 1
        miss = False
        if period_s is not None:
            self._period.append(period_s)
            if len(self._period) > self.capacity:
                self._period.popleft()
        if latency_s is not None:
            self._latency.append(latency_s)
            if len(self._latency) > self.capacity:
                self._latency.popleft()
            if self.deadline_s > 0 and latency_s > self.deadline_s:
                self.missed += 1
                miss = True
        return miss

    def summary(self) -> Dict[str, float]:
        p = sorted(self._period)
        lat = sorted(self._latency)
        return {
            "samples": self.samples,
            "period_p50_s": _pct(p, 0.5),
            "period_p99_s": _pct(p, 0.99),
            "period_max_s": p[-1] if p else float("nan"),
            "latency_p50_s": _pct(lat, 0.5),
            "latency_p99_s": _pct(lat, 0.99),
            "latency_max_s": lat[-1] if lat else float("nan"),
            "missed_deadlines": self.missed,
        }


@dataclass
class Faults:
    """Counts of each fault kind plus the last message of each."""

    counts: Dict[str, int] = field(default_factory=lambda: {k: 0 for k in FAULTS})
    last: Dict[str, str] = field(default_factory=dict)

    def raise_(self, kind: str, message: str) -> None:
        if kind not in self.counts:
            raise KeyError(f"unknown fault kind {kind!r}: expected one of {', '.join(FAULTS)}")
        self.counts[kind] += 1
        self.last[kind] = message

    def level(self) -> int:
        """0 OK, 1 WARN (recoverable faults seen), 2 ERROR (a stale, non-finite or undecodable input, a refused
        sample, a loop predicted unstable)."""
        if (self.counts["stale_input"] or self.counts["non_finite_input"] or self.counts["compute_error"]
                or self.counts["bad_input"] or self.counts["unstable_loop"]):
            return 2
        if any(self.counts.values()):
            return 1
        return 0

    def message(self) -> str:
        bad = [f"{k}={v} ({self.last.get(k, '')})" for k, v in self.counts.items() if v]
        return "OK" if not bad else "; ".join(bad)


def to_status_values(stats: LoopStats, faults: Faults) -> List[Tuple[str, str]]:
    """``(key, value)`` pairs for a DiagnosticStatus (times in seconds)."""
    out = [(k, repr(float(v)) if isinstance(v, float) else str(v)) for k, v in stats.summary().items()]
    out += [(f"fault.{k}", str(v)) for k, v in faults.counts.items()]
    return out


class MissLedger:
    """Real time: plant_sim's missed steps, each classified once its fate is known.

    A step k+1 that found no command of sample k is *noted* (when y_k went out, which commands had
    come); when the late commands all come, it is ``window_short`` if the graph took no longer than
    T_s from y_k (tick k+1 came less than a period after y_k went out), else ``chain_slow``; one still
    missing 4 samples later is ``never_came`` (a node dropped sample k).

    >>> m = MissLedger(T_s=0.01)
    >>> m.note(0, t_pub=0.0, got=[False, True]); m.late(0, 0, t_arr=0.005); m.kind["window_short"]
    1
    >>> for k in range(6):
    ...     m.note(k * 10_000_000, t_pub=0.0, got=[False])
    >>> m.kind["never_came"]
    1
    """

    def __init__(self, T_s: float) -> None:
        self.T_s = T_s
        self.kind: Dict[str, int] = {"window_short": 0, "chain_slow": 0, "never_came": 0}
        self._missed: Dict[int, Tuple[float, List[bool]]] = {}

    def note(self, stamp: int, t_pub: float, got: List[bool]) -> None:
        """Sample ``stamp`` [ns] missed its step; ``got``: per command topic, whether it had come."""
        horizon = stamp - 4 * sample_stamp_ns(1, self.T_s)
        for s in [s for s in self._missed if s < horizon]:
            del self._missed[s]
            self.kind["never_came"] += 1
        self._missed[stamp] = (t_pub, got)

    def late(self, i: int, stamp: int, t_arr: float) -> None:
        """Command topic ``i`` of sample ``stamp`` came at ``t_arr`` [s, wall]; nothing if that sample is not noted."""
        if stamp not in self._missed:
            return
        t_pub, got = self._missed[stamp]
        got[i] = True
        if all(got):
            del self._missed[stamp]
            self.kind["window_short" if t_arr - t_pub <= self.T_s else "chain_slow"] += 1

