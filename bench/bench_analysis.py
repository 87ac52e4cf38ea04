"""Benchmark: ``sea_analyze`` streaming speed and peak memory on a long 1 kHz bag. Prints JSON.

    .venv/bin/python bench/bench_analysis.py [--minutes 10] [--keep DIR]

The bag is written by the real writer (sea_control.bagio.BagWriter) with the
RFSEA graph's per-sample topics (6 JointState topics + /clock per sample, 1 kHz).
Each topic's message is serialised once by rclpy; per sample the stamp and the
float values are written into that CDR layout (same bytes rclpy would produce,
without paying rclpy per message). The analysis runs in a child process
(``sea_control.analysis.cli.analyse``, the same code as ``sea_analyze``), so
its peak RSS is measured alone.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from typing import List, Optional
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def make_bag(path: Path, minutes: float, rate_hz: float = 1000.0) -> int:
    import struct

    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from sea_control.analysis.signals import _layout
    from sea_control.bagio import BagWriter
    from sea_control.contract import load_contract

    c = load_contract()
    topics = [t for t in c.for_model("rfsea_linkage") if t.per_sample]
    dt_ns = int(round(1e9 / rate_hz))
    w = BagWriter(path).open()
    n = 0
    try:
        w.record_parameters("plant_sim", {"model": "rfsea_linkage", "nominal.T_s": 1.0 / rate_hz})
        tmpl = []
        for t in topics:
            msg = t.pack({s: 0.0 for s in t.symbols()}, 0)
            data = bytearray(serialize_message(msg))
            lay = _layout(bytes(data))
            arrays = [(4 + ((o + 4 - 4 + 7) & ~7), struct.Struct(f"<{n}d")) for o, n in lay[5] if n]
            tmpl.append((w.add_topic(t.name, t.type, c.qos_profiles[t.qos]), data, arrays))
        clock_id = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", c.qos_profiles["clock"])
        cb = bytearray(serialize_message(Clock()))
        t0 = time.time_ns()
        for k in range(int(minutes * 60 * rate_hz)):
            stamp = k * dt_ns
            sec, nsec = divmod(stamp, 10**9)
            struct.pack_into("<iI", cb, 4, sec, nsec)
            w.write(clock_id, bytes(cb), t0 + stamp, sequence=k + 1)
            for cid, data, arrays in tmpl:
                struct.pack_into("<iI", data, 4, sec, nsec)
                for start, st in arrays:
                    st.pack_into(data, start, *([0.001 * k] * (st.size // 8)))
                w.write(cid, bytes(data), t0 + stamp + 1000, sequence=k + 1)
            n += 1 + len(tmpl)
    finally:
        w.close()
    return n


CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
from sea_control.analysis.cli import analyse
s, _ = analyse(sys.argv[1], progress=False)
dt = time.perf_counter() - t0
print(json.dumps({"wall_s": dt, "messages": s["recovery"]["messages_recovered"],
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "topics": {n: t["count"] for n, t in s["topics"].items()}}))
"""


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--keep", default=None, help="write the bag here and keep it")
    ap.add_argument("--bag", default=None, help="analyse this existing bench bag (written by --keep) instead")
    args = ap.parse_args(argv)
    tmp = Path(args.bag or args.keep or Path(tempfile.mkdtemp()) / "bench_bag")
    t0 = time.perf_counter()
    if args.bag:
        from sea_control.bagio import BagReader
        n = BagReader(tmp).recovery.messages
    else:
        n = make_bag(tmp, args.minutes)
    t_write = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in tmp.iterdir())
    r = subprocess.run([sys.executable, "-c", CHILD, str(tmp)], capture_output=True, text=True,
                       cwd=str(Path(__file__).resolve().parents[1]))
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr)
        return 1
    res = json.loads(r.stdout)
    out = {"bench": "bench_analysis", "bag_minutes": args.minutes, "rate_hz": 1000.0, "messages": n,
           "bag_mib": round(size / 2**20, 1), "write_s": round(t_write, 2),
           "write_messages_per_s": round(n / t_write), "analyse_wall_s": round(res["wall_s"], 2),
           "analyse_messages_per_s": round(res["messages"] / res["wall_s"]),
           "analyse_peak_rss_mib": round(res["peak_rss_mib"], 1),
           "realtime_factor": round(args.minutes * 60 / res["wall_s"], 1),
           "target": "a 10-minute 1 kHz bag in well under a minute"}
    if args.bag:
        out.pop("write_s"), out.pop("write_messages_per_s")
    print(json.dumps(out, indent=1))
    if not (args.keep or args.bag):
        import shutil
        shutil.rmtree(tmp.parent, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
