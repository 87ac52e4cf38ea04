"""Any-run statistics: loop timing from receive times, and faults reported on ``/diagnostics``.

Loop latency of sample k = receive time of the command stamped k minus
receive time of the measurement stamped k (both at the recorder, wall clock),
i.e. measurement -> estimator/controller -> command through the graph.
Period = interval between consecutive measurements. Faults: the last
``/diagnostics`` status of every node (its ``fault.*`` counters, loop-timing
values and level), as published by :mod:`sea_control.nodes.diag`.
"""
from __future__ import annotations

from typing import Any, Dict, List, Mapping, Tuple

import numpy as np

from sea_control.analysis.signals import Signals, TopicStats

LOOPS = {"osl_testbed": ("/osl/measurement", "/osl/motor_command"),
         "rfsea_linkage": ("/rfsea/measurement", "/rfsea/motor_command")}


def _pcts(x: np.ndarray) -> Dict[str, float]:
    if x.size == 0:
        return {"n": 0, "p50_s": None, "p99_s": None, "max_s": None, "mean_s": None}
    return {"n": int(x.size), "p50_s": float(np.percentile(x, 50)), "p99_s": float(np.percentile(x, 99)),
            "max_s": float(x.max()), "mean_s": float(x.mean())}


def loop_timing(model: str, sig: Mapping[str, Signals]) -> Tuple[Dict[str, Any], Dict[str, np.ndarray]]:
    """(summary, arrays for the histogram) of the measurement -> command loop of ``model``."""
    meas_t, cmd_t = LOOPS.get(model, ("", ""))
    if meas_t not in sig or cmd_t not in sig:
        return {"loop": None, "note": f"needs {meas_t} and {cmd_t}"}, {}
    m, c = sig[meas_t], sig[cmd_t]
    k, im, ic = np.intersect1d(m.k, c.k, assume_unique=False, return_indices=True)
    lat = (c.recv_ns[ic] - m.recv_ns[im]) * 1e-9
    per = np.diff(m.recv_ns) * 1e-9
    return ({"loop": f"{meas_t} -> {cmd_t}", "latency": _pcts(lat), "period": _pcts(per),
             "samples_with_command": int(k.size), "samples_measured": int(m.k.size)},
            {"latency_s": lat, "period_s": per})


def diagnostics_faults(msgs: List[Tuple[int, Any]]) -> Dict[str, Any]:
    """Per node: last level, message and values; ``total_faults`` sums the last ``fault.*`` counters."""
    nodes: Dict[str, Dict[str, Any]] = {}
    for _, arr in msgs:
        for st in getattr(arr, "status", []):
            vals = {kv.key: kv.value for kv in st.values}
            level = st.level if isinstance(st.level, int) else int.from_bytes(bytes(st.level), "little")
            n = nodes.setdefault(st.name, {"max_level": 0})
            n.update({"level": level, "message": st.message, "values": vals})
            n["max_level"] = max(n["max_level"], level)
    total = 0
    faults: Dict[str, Dict[str, int]] = {}
    for name, n in nodes.items():
        for key, v in n["values"].items():
            if key.startswith("fault."):
                try:
                    c = int(float(v))
                except ValueError:
                    continue
                if c:
                    faults.setdefault(name, {})[key[6:]] = c
                    total += c
    return {"nodes": nodes, "faults": faults, "total_faults": total,
            "nodes_with_errors": sorted(n for n, d in nodes.items() if d["max_level"] >= 2)}


def topic_table(stats: Mapping[str, TopicStats], types: Mapping[str, str]) -> Dict[str, Dict[str, Any]]:
    return {n: {"type": types.get(n, ""), **s.summary()} for n, s in sorted(stats.items())}
