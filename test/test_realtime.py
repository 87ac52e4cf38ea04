"""Real-time mode through the node graph (issue 4, sec. 3): the dataflow of a sample.

A real-time run of the OSL graph in separate processes, recorded. Every
recorded knee command must have been computed from one sample end to end:
the DOB's V_a(k) = V_des(k) - V^_d(k) with the FSF's V_des of the *same*
stamp (the DOB waits for it; before this was enforced, it combined whatever
V_des had arrived last, usually the previous sample's, which adds a sample
of delay the FSF was not designed for). The reference the FSF uses for
sample k is published one sample ahead by gait_trajectory and must carry
stamp k: every recorded /osl/reference message must hold exactly the values
of the trajectory source at its stamp, the source rebuilt here from the
params file of the run, as gait_trajectory builds it (sources.build). The
walking scenario is used because its reference moves every sample (the
frequency-response schedule's /osl/reference is identically zero, so a
value/stamp shift would not show). The fraction of fresh steps is a
benchmark (bench/bench_ros.py), not asserted here beyond "the loop ran".
"""
from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from conftest import PY, REPO


def _rebuilt_source(params: Path) -> Any:
    """gait_trajectory's source, built as GaitNode.configure builds it from the run's params file."""
    from sea_control.nodes import sources
    from sea_control.nodes.cli_args import node_section

    argv = ["--ros-args", "--params-file", str(params)]
    sec = node_section(argv, "gait_trajectory")
    traj = str(sec["trajectory"])
    table = sources.table(traj)
    values = table.resolve(base={k: v for k, v in sec.items() if k in table})
    return sources.build(traj, values, lambda name: node_section(argv, name))


def test_realtime_dataflow_same_sample(tmp_path: Path, ros_domain: int) -> None:
    from sea_control.contract import read_signals, sample_index

    out = tmp_path / "run"
    r = subprocess.run([PY, "-m", "sea_control.bringup", "config/run_osl_walking_perturbation.yaml", "--out", str(out),
                        "--set", "sea_run.mode=realtime", "--set", "sea_run.duration_s=4.0"],
                       cwd=REPO, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    log = (out / "logs" / "plant_sim.log").read_text()
    assert "real-time priming" in log and "real-time start" in log
    summary = json.loads(re.search(r"summary: (\{.*\})", log).group(1))
    assert summary["samples"] == 1800
    # the loop ran; the figure itself is benchmarked (bench/bench_ros.py). Typically 0.97-1.0 here, but a
    # fresh-clone CI run on this 2-core host once measured 0.48 (session 9), so the floor is only 0.2
    assert summary["fresh_fraction"] > 0.2, summary
    # the missed steps are accounted for: each one is classified once its fate is known
    missed = summary["samples"] - round(summary["fresh_fraction"] * summary["samples"])
    kinds = sum(summary[f"missed_{m}"] for m in ("window_short", "chain_slow", "never_came"))
    assert kinds <= missed <= kinds + 5, summary  # the last few may still be pending at the end
    # every node of the graph went to SCHED_FIFO 50 once up (default realtime.sched_priority), or said why not
    probe = subprocess.run([PY, "-c", "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))"], capture_output=True)
    for node in ("plant_sim", "gait_trajectory", "fsf_controller", "dob"):
        text = (out / "logs" / f"{node}.log").read_text()
        assert ("SCHED_FIFO priority 50 on " in text) if probe.returncode == 0 else ("refused" in text), (node, text[-1500:])
    assert summary["scheduler"].startswith("SCHED_FIFO priority 50") == (probe.returncode == 0), summary["scheduler"]
    s = read_signals(out / "bag", ["/osl/voltage_desired", "/osl/motor_command", "/osl/reference"])
    vd = dict(zip(s["/osl/voltage_desired"]["stamp_ns"], s["/osl/voltage_desired"]["V_des"]))
    mc = s["/osl/motor_command"]
    pairs = [(vd[st], va, dh) for st, va, dh in zip(mc["stamp_ns"], mc["V_a"], mc["V_d_hat"]) if st in vd]
    # floors consistent with the fresh-fraction floor above: a fresh step means the motor command and the
    # V_des of its stamp were both sent; the best-effort recorder may drop some of them under load, so half
    # of that floor (0.1 * 1800 = 180) is asked for, not more than the loop is required to deliver
    floor = 0.1 * summary["samples"]
    assert len(pairs) > floor, (len(pairs), len(mc["stamp_ns"]))
    V_des, V_a, V_d_hat = (np.array(c) for c in zip(*pairs))
    # exact: the DOB subtracts its estimate from the V_des of the same sample, every time
    np.testing.assert_array_equal(V_a, V_des - V_d_hat)
    # V_des changes from sample to sample (otherwise the check above could not tell samples apart)
    assert np.count_nonzero(np.diff(V_des)) > 0.5 * len(V_des)
    # gait_trajectory's reference lead: every recorded reference, stamped k, holds the source's values of
    # sample k (not those of k - 1 re-stamped, nor of k + 1), each stamp once
    ref = s["/osl/reference"]
    stamps = np.array(ref["stamp_ns"])
    assert len(stamps) > floor and np.all(np.diff(stamps) > 0), stamps[:10]
    src = _rebuilt_source(out / "params.yaml")
    ks = [sample_index(int(st), src.T_s) for st in stamps]
    for name in ("phi_a_des", "phi_j_des", "phi_a_dot_des", "phi_j_dot_des", "V_ff"):
        got = np.array(ref[name])
        np.testing.assert_array_equal(got, [src.at(k)[name] for k in ks], err_msg=name)
        # the reference moves every sample, so a shift by one sample cannot match
        assert np.count_nonzero(np.diff(got)) > 0.9 * len(got), name
