"""sea_analyze on the bag of a real shortened lockstep run of the OSL frequency response (``fr_bag``,
conftest.py; made once per session):

- the bag reproduces the offline experiment's Table III numbers (1e-9 relative), with its fault
  counters (read again by rosbags), coverage, loop timing and self-contained report;
- a bag that lost a fifth of a topic is analysed (least-squares phasors) and the loss is said; one cut
  before the first wavelet ends gets its run statistics (status 3); a summary that cannot be written
  and a closed stdout pipe are handled;
- sea_replay says in one line why it does not replay an OSL bag; --compare of the OSL and the RFSEA
  bag says that they differ.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import RTOL, SHORT_FR, analyze, rewrite_bag, ros_env  # noqa: E402

from sea_control.bagio import BagReader  # noqa: E402

PY = sys.executable
REPO = Path(__file__).resolve().parents[1]


def _offline_fr():
    """The offline experiment's own dob_on configuration, run by its own ``frequency_response``."""
    from sea_control.experiments import osl_frequency_response as mod
    from sea_control.experiments.cli import resolve_params
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    params = resolve_params(mod.tables(), load_params_file(config_path("osl_frequency_response")), parse_set_args(SHORT_FR))
    return mod.frequency_response(mod.configurations(params)["dob_on"], seed=0)


def _last_status(bag: Path) -> dict:
    """``{node: {key: value}}``: each node's last /diagnostics status, read by rosbags
    (rclpy pads its CDR, which rosbags' strict reader refuses: its per-type decoder reads the message)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    last: dict = {}
    with Reader(bag) as rb:
        conns = [c for c in rb.connections if c.topic == "/diagnostics"]
        assert conns, "the bag has no /diagnostics"
        md = ts.get_msgdef(conns[0].msgtype)
        for _, _, raw in rb.messages(conns):
            arr, _ = md.deserialize_cdr_le(raw[4:], 0, md.cls, ts)
            for st in arr.status:
                last[st.name] = {kv.key: kv.value for kv in st.values}
    return last


def _last_fault_counters(bag: Path) -> dict:
    """``{node: {kind: count}}`` (counts > 0) from each node's last /diagnostics status (:func:`_last_status`)."""
    out: dict = {}
    for node, vals in _last_status(bag).items():
        for key, v in vals.items():
            if key.startswith("fault.") and int(float(v)) > 0:
                out.setdefault(node, {})[key[len("fault."):]] = int(float(v))
    return out


def test_frequency_response_bag_reproduces_offline_table3(fr_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "an"
    r = analyze(str(fr_bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["schema"] == "sea_analyze/1" and s["experiment"] == "osl_frequency_response"
    assert s["configuration"] == "dob_on" and s["recovery"]["complete"]
    cov = s["coverage"]  # every sample of the run is in the bag
    assert cov["complete"] and cov["samples_recorded"] == cov["samples_expected"] == s["parameters"]["plant_sim"]["n_steps"]
    off = _offline_fr()
    for band in ("0.5", "0.5-5", "0.5-50"):
        for k, v in off[band].items():
            assert s["metrics"]["table3"][band][k] == pytest.approx(v, rel=RTOL), (band, k)
    # the paper's Table III beside ours, in the table and the summary
    assert s["paper"]["table3"]["0.5"]["magnitude_rmspe_pct"] == 7.2
    assert "table3.0.5.magnitude_rmspe_pct" in r.stdout and "7.2" in r.stdout
    # the fault counters, read by an independent reader (rosbags): the last fault.* values per node
    # the plant's final /diagnostics status (published at its last sample, so deterministic) is the one
    # sea_analyze read: the fault comparison below is not {} == {} by a status nobody read (this short
    # run has no faults)
    plant = _last_status(fr_bag)["plant_sim"]
    assert plant["samples"] == str(s["parameters"]["plant_sim"]["n_steps"]) and "fault.saturation" in plant, plant
    assert s["diagnostics"]["nodes"]["plant_sim"]["values"] == plant
    faults = _last_fault_counters(fr_bag)
    assert s["diagnostics"]["faults"] == faults
    assert s["diagnostics"]["total_faults"] == sum(c for f in faults.values() for c in f.values())
    # the header names the fault kinds, summed over the nodes: "faults 404 (saturation 404)"
    kinds = {}
    for counts in faults.values():
        for k, c in counts.items():
            kinds[k] = kinds.get(k, 0) + c
    detail = ", ".join(f"{k} {c}" for k, c in sorted(kinds.items()))
    assert f"; faults {s['diagnostics']['total_faults']}" + (f" ({detail})" if detail else "") + ";" in r.stdout, r.stdout
    # every sample k = 0..n-1 of every per-sample topic recorded, compared by the sample index k of the
    # stamps (the contract's), not by message count: in lockstep the plant re-sends y_k after
    # lockstep.resend_s without progress (a loaded machine) and the consumers republish their cached
    # outputs, so a topic may legitimately hold a duplicate of some k (seen once: 3331 vs 3330 messages)
    n = BagReader(fr_bag).parameters["plant_sim"]["n_steps"]
    for t in ("/osl/measurement", "/osl/reference", "/osl/motor_command", "/osl/environment_command"):
        st = s["topics"][t]
        assert (st["k_first"], st["k_last"], st["k_missing"]) == (0, n - 1, 0), (t, st)
        assert st["count"] - st["k_duplicates"] == n, (t, st)
    assert s["loop_timing"]["samples_with_command"] == n and s["loop_timing"]["latency"]["p99_s"] > 0
    for f in ("bode.png", "bode.svg", "time.png", "timing.png", "report.html"):
        assert (out / f).stat().st_size > 1000, f
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and 'src="bode' not in html  # self-contained


def test_frequency_response_with_lost_samples_is_analysed_not_refused(fr_bag: Path, tmp_path: Path) -> None:
    """A real-time run loses samples (best-effort QoS): the phasors are least-squares fits on the sample
    times, so Table III is still computed from the samples received (it was refused: "the phasor fit needs
    every sample"), and the table says so."""
    rng = np.random.default_rng(1)
    lost = set(np.flatnonzero(rng.random(200_000) < 0.2).tolist())    # a fifth of /osl/measurement, at random
    bag = rewrite_bag(fr_bag, tmp_path / "lossy", keep=lambda t, i: t != "/osl/measurement" or i not in lost)
    out = tmp_path / "an"
    r = analyze(str(bag), "--out", str(out), "--no-plots")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    n = s["parameters"]["plant_sim"]["n_steps"]
    miss = s["metrics"]["samples_missing"]
    assert 0.15 * n < miss < 0.25 * n and s["topics"]["/osl/measurement"]["k_missing"] == miss
    assert f"least-squares fits over the samples received ({miss} missing)" in r.stdout
    # the other topics hold every sample, so the run is "complete"; the header names the loss (it said
    # "all N samples of the run" alone, README walk-through of a real-time bag)
    assert f"all {n} samples of the run on its best-covered topic; lost in transport (samples): /osl/measurement {miss};" in r.stdout, r.stdout[:800]
    # the lossless run's Table III: fits on 80 % of the samples stay within a point (% or deg) of it. Not
    # closer: with random gaps the friction harmonics are no longer orthogonal to the fundamental over the
    # window, so they leak into the fit (measured here: 0.76 point at most, in the [0.5, 5] magnitude)
    full = _offline_fr()
    diffs = {(band, k): s["metrics"]["table3"][band][k] - v for band in ("0.5", "0.5-5", "0.5-50") for k, v in full[band].items()}
    print("lossy - lossless Table III:", {f"{b}.{k}": round(d, 3) for (b, k), d in diffs.items()})
    assert max(abs(d) for d in diffs.values()) < 1.0, diffs


def test_a_run_too_short_for_its_metrics_gets_its_run_statistics(fr_bag: Path, tmp_path: Path) -> None:
    """A frequency-response run cut before its first wavelet ends (Ctrl-C, or ``sea_run.duration_s``
    shorter than 12.5 s) identifies no frequency. Until session 18 sea_analyze then exited 2 and wrote
    nothing, not even the counts, timing and faults it promises for any run: now status 3, those, and
    the reason. Also: a summary.json that cannot be written is a one-line error (it was a traceback
    after the analysis), and a closed pipe (``| head``) ends quietly."""
    cut = rewrite_bag(fr_bag, tmp_path / "cut", keep=lambda t, i: not t.startswith("/osl/") or i < 900)   # 2 s
    out = tmp_path / "an"
    r = analyze(str(cut), "--out", str(out))
    assert r.returncode == 3 and "Traceback" not in r.stderr, (r.returncode, r.stderr[-2000:])
    # (about 2 s: the first 900 messages, a lockstep resend or two among them)
    m = re.search(r"NO osl_frequency_response METRICS: the bag ends at t = (\d+\.\d\d) s, before the first wavelet ends "
                  r"\(0\.5 Hz, t = (\d+\.\d\d) s\)", r.stdout)
    assert m and 1.5 < float(m.group(1)) <= 2.0 < float(m.group(2)), r.stdout[:1500]
    assert "no experiment metrics for" in r.stderr and "(status 3)" in r.stderr, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["metrics"] == {} and s["paper"] == {} and "before the first wavelet ends" in s["metrics_unavailable"]
    assert s["topics"]["/osl/measurement"]["count"] == 900 and s["loop_timing"]["latency"]["n"] > 800, s["loop_timing"]
    assert (out / "report.html").exists() and "diagnostics" in s
    # the full bag is not affected: no metrics_unavailable, status 0 (test above); a write failure:
    bad = tmp_path / "bad_out"
    (bad / "summary.json").mkdir(parents=True)
    r = analyze(str(cut), "--out", str(bad), "--no-plots")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert r.stderr.startswith(f"sea_analyze: error: cannot write the analysis to {bad}"), r.stderr
    # a reader that went away (``| head`` after its lines; here before the first): no BrokenPipeError
    # traceback, no "cannot write the analysis", the summary written all the same, and the status kept (3
    # here); with stdout block-buffered as on a terminal-less runner (PYTHONUNBUFFERED unset: the error
    # came at the interpreter's final flush, status 120)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    p = subprocess.Popen([PY, "-m", "sea_control.analysis.cli", str(cut), "--out", str(tmp_path / "pipe"), "--no-plots"],
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(timeout=300) == 3 and "Traceback" not in err and "BrokenPipe" not in err, err[-2000:]
    assert err.startswith("sea_analyze: no experiment metrics for") and (tmp_path / "pipe" / "summary.json").exists()


def test_replay_of_an_osl_bag_says_why_not(fr_bag: Path, tmp_path: Path) -> None:
    """sea_replay on the README's OSL bag: one line, exit 2, saying which bags it replays and why not this."""
    r = subprocess.run([PY, "-m", "sea_control.analysis.replay", str(fr_bag), "--out", str(tmp_path / "re")], cwd=REPO,
                       capture_output=True, text=True, timeout=120, env=ros_env())
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "no recorded parameters of state_estimator" in r.stderr and "rfsea_linkage bag" in r.stderr, r.stderr
    assert "closed loop" in r.stderr and not (tmp_path / "re").exists(), r.stderr


def test_compare_of_unlike_runs_says_so(fr_bag: Path, rf_bag: Path, tmp_path: Path) -> None:
    """An OSL bag beside an RFSEA bag: a merged table and exit 0, with no word that they differ."""
    r = analyze("--compare", str(fr_bag), str(rf_bag), "--out", str(tmp_path / "cmp"), "--no-plots")
    assert r.returncode == 0, r.stderr
    c = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    assert any(x.startswith("the runs are of different experiments") for x in c["caveats"]), c["caveats"]
    assert any(x.startswith("the runs are of different models") for x in c["caveats"]), c["caveats"]
    assert r.stdout.startswith("NOTE: the runs are of different experiments"), r.stdout[:500]
