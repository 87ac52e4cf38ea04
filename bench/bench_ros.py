"""Benchmarks of the ROS node graph (issue 4, sec. 8); prints one JSON document.

- ``lockstep``: OSL frequency-response graph (450 Hz) in lockstep, as a ratio to
  real time: separate processes (EventsExecutor and SingleThreaded), all in one
  process, with and without the recorder; beside the offline loop's ratio for the
  same samples, measured in the same run.
- ``realtime``: the same graph in real-time mode with separate processes, at 450 Hz
  and at 1 kHz (nominal.T_s = 1 ms in every section), with the nodes on SCHED_FIFO
  (the default ``realtime.sched_priority`` 50) and on SCHED_OTHER: the fraction of plant steps
  that got a fresh command (computed from the previous measurement), loop latency
  (y_k published -> command k received at the plant) p50/p99/max, watchdog steps;
  why the missed steps missed (plant_sim's ``missed_*``); the 450 Hz cases are
  repeated (``--rt-repeats``) for their run-to-run spread.

Every figure comes from the plant's ``summary:`` log line (sea_control.nodes.plant_sim).
The machine's load average is recorded beside them (other processes compete for the
2 cores), and the VM's steal time over each run (``/proc/stat``: CPU time the hypervisor
gave to other guests; no scheduling inside the VM can win it back). Usage::

    .venv/bin/python bench/bench_ros.py [--quick] [--out bench/bench_ros.json]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List

REPO = Path(__file__).resolve().parents[1]
SCEN = "config/run_osl_frequency_response.yaml"
_did = [120]


def _run(sets: List[str], single: bool = False) -> Dict[str, Any]:
    _did[0] += 1
    env = dict(os.environ, ROS_DOMAIN_ID=str(_did[0]), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    out = Path(tempfile.mkdtemp(prefix="bench_ros_"))
    cmd = [sys.executable, "-m", "sea_control.bringup", SCEN, "--out", str(out)] + (["--single-process"] if single else [])
    for s in sets:
        cmd += ["--set", s]
    load0 = os.getloadavg()[0]
    steal0 = _steal_s()
    r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=900)
    steal = _steal_s() - steal0
    text = r.stderr if single else (out / "logs" / "plant_sim.log").read_text()
    m = re.search(r"summary: (\{.*\})", text)
    if r.returncode != 0 or not m:
        return {"error": f"status {r.returncode}", "stderr": r.stderr[-1500:]}
    s = json.loads(m.group(1))
    s["loadavg_1min"] = [round(load0, 2), round(os.getloadavg()[0], 2)]
    s["vm_steal_s"] = round(steal, 2)
    return s


def _steal_s() -> float:
    """CPU time the hypervisor took from this VM's CPUs so far (``steal`` of /proc/stat) [s]."""
    try:
        with open("/proc/stat") as f:
            return int(f.readline().split()[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def _offline_ratio(duration_s: float) -> float:
    from sea_control.core.freq_id import experiment_schedule, wavelet_signal
    from sea_control.experiments import osl_frequency_response as fr
    from sea_control.experiments.cli import resolve_params
    from sea_control.experiments.osl_loop import OSLLoop
    from sea_control.params import load_params_file
    from sea_control.share import config_path

    cfg = fr.configurations(resolve_params(fr.tables(), load_params_file(config_path("osl_frequency_response"))))["dob_on"]
    ex = cfg["experiment"]
    sched = experiment_schedule(ex)
    loop = OSLLoop.build(cfg, seed=0)
    t0 = time.perf_counter()
    loop.run(duration_s, lambda t: wavelet_signal(t, sched, ex["amplitude_rad"]))
    return duration_s / (time.perf_counter() - t0)


def _keep(s: Dict[str, Any], keys: List[str]) -> Dict[str, Any]:
    return {k: s[k] for k in keys if k in s} if "error" not in s else s


_LS_ROWS = [("processes_events", "separate processes, EventsExecutor"),
            ("processes_single_threaded", "separate processes, SingleThreadedExecutor"),
            ("processes_events_with_recorder", "separate processes, EventsExecutor, + recorder"),
            ("single_process_events", "one process, EventsExecutor"),
            ("single_process_single_threaded", "one process, SingleThreadedExecutor"),
            ("single_process_with_recorder", "one process, EventsExecutor, + recorder")]
_RT_ROWS = [("450hz_processes_events", "450 Hz, EventsExecutor, SCHED_FIFO 50 (default)"),
            ("450hz_processes_events_sched_other", "450 Hz, EventsExecutor, SCHED_OTHER (sched_priority 0)"),
            ("450hz_processes_single_threaded", "450 Hz, SingleThreadedExecutor, SCHED_FIFO 50"),
            ("450hz_processes_events_with_recorder", "450 Hz, EventsExecutor, SCHED_FIFO 50, + recorder (SCHED_OTHER)"),
            ("1khz_processes_events", "1 kHz, EventsExecutor, SCHED_FIFO 50"),
            ("1khz_processes_events_sched_other", "1 kHz, EventsExecutor, SCHED_OTHER")]
#: the graph's nodes without the recorder, and the per-node switch to the time-sharing scheduler
_GRAPH = ["plant_sim", "gait_trajectory", "fsf_controller", "dob"]
_NODES = f"sea_run.nodes=[{','.join(_GRAPH)}]"
_OTHER = [f"{n}.realtime.sched_priority=0" for n in _GRAPH]


def markdown(res: Dict[str, Any]) -> str:
    """The README tables of one benchmark result (``python bench/bench_ros.py --markdown bench/bench_ros.json``)."""
    ms = lambda v: f"{1e3 * v:.2f}"
    load = lambda r: "-".join(f"{x:g}" for x in r.get("loadavg_1min", []))
    out = [f"| lockstep, OSL graph at 450 Hz ({res['lockstep_sim_s']:g} s of samples) | real-time ratio | plant loop latency p50 / p99 [ms] | load avg (1 min) |",
           "|---|---|---|---|"]
    for k, label in _LS_ROWS:
        r = res["lockstep_450hz"].get(k, {})
        out.append(f"| {label} | " + (f"**{r['real_time_ratio']:.2f}x** | {ms(r['latency_p50_s'])} / {ms(r['latency_p99_s'])} | {load(r)} |"
                                      if "real_time_ratio" in r else f"error: {r.get('error')} | | |"))
    out.append(f"| offline loop (`OSLLoop.run`, same samples) | **{res['offline_loop_real_time_ratio']:.1f}x** | | |")
    out += ["", f"| real time, separate processes ({res['realtime_s']:g} s) | fresh commands | missed: window short / chain slow / never came | watchdog steps | loop latency p50 / p99 / max [ms] | plant period p99 / max [ms] | load avg | VM steal [s] |",
            "|---|---|---|---|---|---|---|---|"]
    rt = res["realtime"]
    for k, label in _RT_ROWS:
        r = rt.get(k, {})
        miss = " / ".join(str(r.get(f"missed_{m}", "-")) for m in ("window_short", "chain_slow", "never_came"))
        out.append(f"| {label} | " + (f"**{100 * r['fresh_fraction']:.2f} %** | {miss} | {r['watchdog_steps']} | {ms(r['latency_p50_s'])} / "
                                      f"{ms(r['latency_p99_s'])} / {ms(r['latency_max_s'])} | {ms(r['period_p99_s'])} / "
                                      f"{ms(r['period_max_s'])} | {load(r)} | {r.get('vm_steal_s', '-')} |" if "fresh_fraction" in r else f"error: {r.get('error')} | | | | | | |"))
    for key, label in (("450hz_processes_events", "SCHED_FIFO 50 (default)"), ("450hz_processes_events_sched_other", "SCHED_OTHER")):
        a = rt.get(key + "_fresh_all")
        if a:
            reps = ", ".join(f"{100 * r['fresh_fraction']:.2f} ({r.get('vm_steal_s', '-')} s steal)"
                             for r in [rt.get(key, {})] + rt.get(key + "_repeats", []) if "fresh_fraction" in r)
            out += ["", f"450 Hz, EventsExecutor, {label}, {a['runs']} runs of {res['realtime_s']:g} s: fresh commands min "
                        f"{100 * a['min']:.2f} %, median {100 * a['median']:.2f} %, max {100 * a['max']:.2f} % (runs: {reps} %)."]
    return "\n".join(out)


def main(argv: List[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (10 s real time) instead of 60 s")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    ap.add_argument("--rt-repeats", type=int, default=3,
                    help="extra 450 Hz real-time runs, for the run-to-run spread of the fresh fraction")
    ap.add_argument("--markdown", default=None, metavar="JSON", help="print the README tables of a result file and exit")
    a = ap.parse_args(argv)
    if a.markdown:
        print(markdown(json.loads(Path(a.markdown).read_text())))
        return 0
    ls_s = 10.0 if a.quick else 20.0
    rt_s = 10.0 if a.quick else 60.0
    K_LS = ["real_time_ratio", "samples", "wall_s", "latency_p50_s", "latency_p99_s", "loadavg_1min"]
    K_RT = ["samples", "fresh_fraction", "watchdog_steps", "latency_p50_s", "latency_p99_s", "latency_max_s",
            "period_p50_s", "period_p99_s", "period_max_s", "missed_deadlines", "missed_window_short", "missed_chain_slow",
            "missed_never_came", "scheduler", "loadavg_1min", "vm_steal_s"]
    res: Dict[str, Any] = {"bench": "bench_ros", "cpu_count": os.cpu_count(), "lockstep_sim_s": ls_s, "realtime_s": rt_s}
    d = f"sea_run.duration_s={ls_s}"
    res["offline_loop_real_time_ratio"] = _offline_ratio(ls_s)
    lock = {
        "processes_events": _run([d, _NODES]),
        "processes_single_threaded": _run([d, _NODES,
                                           "sea_run.executor=single_threaded"]),
        "processes_events_with_recorder": _run([d]),
        "single_process_events": _run([d, _NODES], single=True),
        "single_process_single_threaded": _run([d, _NODES,
                                                "sea_run.executor=single_threaded"], single=True),
        "single_process_with_recorder": _run([d], single=True),
    }
    res["lockstep_450hz"] = {k: _keep(v, K_LS) for k, v in lock.items()}
    res["lockstep_targets"] = {"processes_ratio_min": 1.5, "single_process_ratio_min": 5.0}
    rt = f"sea_run.duration_s={rt_s}"
    T1k = [f"{s}.nominal.T_s=0.001" for s in ("plant_sim", "fsf_controller", "dob")]
    g = [rt, "sea_run.mode=realtime", _NODES]
    res["realtime"] = {
        "450hz_processes_events": _keep(_run(g), K_RT),
        "450hz_processes_events_sched_other": _keep(_run(g + _OTHER), K_RT),
        "450hz_processes_single_threaded": _keep(_run(g + ["sea_run.executor=single_threaded"]), K_RT),
        "450hz_processes_events_with_recorder": _keep(_run([rt, "sea_run.mode=realtime"]), K_RT),
        "1khz_processes_events": _keep(_run(g + T1k), K_RT),
        "1khz_processes_events_sched_other": _keep(_run(g + T1k + _OTHER), K_RT),
    }
    for key, sets in (("450hz_processes_events", g), ("450hz_processes_events_sched_other", g + _OTHER)):
        reps = [_keep(_run(sets), K_RT) for _ in range(a.rt_repeats)]
        res["realtime"][key + "_repeats"] = reps
        fr = [r["fresh_fraction"] for r in [res["realtime"][key]] + reps if "fresh_fraction" in r]
        res["realtime"][key + "_fresh_all"] = {"runs": len(fr), "min": min(fr), "median": sorted(fr)[len(fr) // 2],
                                               "max": max(fr), "at_or_above_target": sum(f >= 0.995 for f in fr)} if fr else {}
    res["realtime_target_fresh_fraction"] = 0.995
    txt = json.dumps(res, indent=2)
    print(txt)
    if a.out:
        Path(a.out).write_text(txt + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
