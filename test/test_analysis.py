"""sea_analyze on bags recorded from real (shortened) lockstep runs of the node graph, and on damaged bags.

- the frequency-response bag reproduces the offline experiment's Table III numbers (1e-9 relative);
- the walking bag reproduces the offline impedance RMSE (34)-(37) and tracking RMSE (1e-9);
- the RFSEA bag reproduces the offline run's window-end RLS error;
- report.html / summary.json / PNG+SVG are produced; --compare works;
- bad bags: truncated (analysed, with the loss reported), missing topics, wrong types, foreign, junk:
  exit 2 with a one-line reason and no traceback.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import SHORT_RF, joint_state_bytes, ros_env, sea_run_bag  # noqa: E402

from sea_control.bagio import BagReader, BagWriter  # noqa: E402

PY = sys.executable
REPO = Path(__file__).resolve().parents[1]
RTOL = 1e-9
SHORT_FR = ["experiment.f_hi_hz=6.0", "experiment.per_decade=1", "experiment.repetitions=1",
            "experiment.cycles=3.0", "experiment.min_wavelet_s=0.0", "experiment.pause_s=0.3"]


def _sea_run(scenario: str, sets, out: Path) -> Path:
    cmd = [PY, "-m", "sea_control.bringup", scenario, "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300, env=ros_env())
    assert r.returncode == 0, r.stderr[-3000:]
    return Path(r.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def fr_bag(tmp_path_factory) -> Path:
    return _sea_run("config/run_osl_frequency_response.yaml", SHORT_FR, tmp_path_factory.mktemp("fr") / "run")


@pytest.fixture(scope="module")
def rf_bag(tmp_path_factory) -> Path:
    return sea_run_bag("config/run_rfsea_mass_estimation.yaml", SHORT_RF, tmp_path_factory.getbasetemp())


def _analyze(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "sea_control.analysis.cli", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=300)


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
    r = _analyze(str(fr_bag), "--out", str(out))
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
    bag = _rewrite(fr_bag, tmp_path / "lossy", keep=lambda t, i: t != "/osl/measurement" or i not in lost)
    out = tmp_path / "an"
    r = _analyze(str(bag), "--out", str(out), "--no-plots")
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
    cut = _rewrite(fr_bag, tmp_path / "cut", keep=lambda t, i: not t.startswith("/osl/") or i < 900)   # 2 s
    out = tmp_path / "an"
    r = _analyze(str(cut), "--out", str(out))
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
    r = _analyze(str(cut), "--out", str(bad), "--no-plots")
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


def test_incomplete_run_says_whether_it_stopped_early_or_lost_samples() -> None:
    """Coverage below the run's length: a bag whose samples span the whole run lost the rest in transport
    (a real-time run, best effort); one that ends early stopped early. (Both said "stopped early".)"""
    from sea_control.analysis.caveats import incomplete

    lossy = {"samples_expected": 27000, "samples_recorded": 20570, "samples_spanned": 27000, "complete": False}
    short = {"samples_expected": 27000, "samples_recorded": 20570, "samples_spanned": 20570, "complete": False}
    assert "the run reached its last sample; the others were lost in transport" in incomplete(lossy)
    assert "the run or the recorder stopped early" in incomplete(short)
    assert incomplete({**lossy, "complete": True}) is None
    damaged = incomplete(lossy, {"complete": False, "chunks_damaged": 1})   # a lockstep bag with a bad chunk
    assert "lost with the damaged chunk(s) of the bag file" in damaged and "transport" not in damaged, damaged


def test_replay_of_an_osl_bag_says_why_not(fr_bag: Path, tmp_path: Path) -> None:
    """sea_replay on the README's OSL bag: one line, exit 2, saying which bags it replays and why not this."""
    r = subprocess.run([PY, "-m", "sea_control.analysis.replay", str(fr_bag), "--out", str(tmp_path / "re")], cwd=REPO,
                       capture_output=True, text=True, timeout=120, env=ros_env())
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "no recorded parameters of state_estimator" in r.stderr and "rfsea_linkage bag" in r.stderr, r.stderr
    assert "closed loop" in r.stderr and not (tmp_path / "re").exists(), r.stderr


def test_rfsea_bag_reproduces_offline_errors_and_compare(rf_bag: Path, tmp_path: Path) -> None:
    from sea_control.experiments import rfsea_mass_estimation as me
    from sea_control.experiments.cli import resolve_params
    from sea_control.experiments.rfsea_scenario import window_end_errors
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    out = tmp_path / "an"
    r = _analyze(str(rf_bag), "--out", str(out), "--format", "markdown")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["experiment"] == "rfsea_mass_estimation" and s["configuration"] == "increasing"
    params = resolve_params(me.tables(), load_params_file(config_path("rfsea_mass_estimation")), parse_set_args(SHORT_RF))
    cfg, imp, ex = me._setup(params)
    sc = me._scenario(ex, list(ex["loads_increasing"]))
    w = me.simulate(params, sc, 0, cfg, imp, estimate=True)
    ref = window_end_errors(w["t"], w["m_hat"], w["m_true"], w["active"], sc.T0 + 0.01)
    assert s["metrics"]["rls_err_pct"] == pytest.approx(ref["mean_pct"], rel=RTOL)
    assert s["metrics"]["window_end"]["rel_pct"] == pytest.approx(ref["rel_pct"], rel=RTOL)
    assert s["paper"]["rls_err_pct"] == 1.726 and "| rls_err_pct |" in r.stdout
    assert (out / "mass.png").exists()
    # compare the bag with itself: two columns, overlaid plots
    cmp_out = tmp_path / "cmp"
    r = _analyze("--compare", str(rf_bag), str(rf_bag), "--out", str(cmp_out))
    assert r.returncode == 0, r.stderr
    c = json.loads((cmp_out / "summary.json").read_text())
    assert len(c["runs"]) == 2 and (cmp_out / "mass.svg").exists()
    assert c["caveats"] == [] and "NOTE:" not in r.stdout


def test_compare_of_unlike_runs_says_so(fr_bag: Path, rf_bag: Path, tmp_path: Path) -> None:
    """An OSL bag beside an RFSEA bag: a merged table and exit 0, with no word that they differ."""
    r = _analyze("--compare", str(fr_bag), str(rf_bag), "--out", str(tmp_path / "cmp"), "--no-plots")
    assert r.returncode == 0, r.stderr
    c = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    assert any(x.startswith("the runs are of different experiments") for x in c["caveats"]), c["caveats"]
    assert any(x.startswith("the runs are of different models") for x in c["caveats"]), c["caveats"]
    assert r.stdout.startswith("NOTE: the runs are of different experiments"), r.stdout[:500]


def test_walking_bag_reproduces_offline_impedance_rmse(tmp_path: Path) -> None:
    from sea_control.experiments import osl_walking_perturbation as mod
    from sea_control.experiments.cli import resolve_params
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    sets = ["experiment.strides=4"]   # the default: strides 2 and 3 compared
    bag = sea_run_bag("config/run_osl_walking_perturbation.yaml", sets, tmp_path)
    out = tmp_path / "an"
    r = _analyze(str(bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["experiment"] == "osl_walking_perturbation" and s["paper"]["impedance_rmse_nm"] == 4.17
    params = resolve_params(mod.tables(), load_params_file(config_path("osl_walking_perturbation")), parse_set_args(sets))
    off = mod.walking_run(mod.configurations(params)["dob_on"], seed=0)
    for k in ("impedance_rmse_nm", "angle_tracking_rmse_deg", "torque_tracking_rmse_nm"):
        assert s["metrics"][k] == pytest.approx(off[k], rel=RTOL, abs=1e-12), k
    assert s["metrics"]["strides_used"] == [2, 3] and "caveats" not in s["metrics"]
    # a gap (lost or damaged samples) is named; it said "holds 3 complete strides ...: expected at least 2"
    spn = int(round(1.2 / (1 / 450)))
    gap = _rewrite(bag, tmp_path / "gap", keep=lambda t, i: not (t == "/osl/measurement" and 1380 <= i <= 1383))
    r = _analyze(str(gap), "--out", str(tmp_path / "gap_an"), "--no-plots")   # run statistics only, status 3
    assert r.returncode == 3 and "Traceback" not in r.stderr, (r.returncode, r.stderr[-2000:])
    why = "misses 4 samples of /osl/measurement (the first gap k = "   # k = i + the samples before
    assert why in r.stderr and f"NO osl_walking_perturbation METRICS: the walking bag {why}" in r.stdout, r.stdout[:1500]
    g = json.loads((tmp_path / "gap_an" / "summary.json").read_text())
    assert why in g["metrics_unavailable"] and g["metrics"] == {} and g["topics"]["/osl/measurement"]["k_missing"] == 4
    # a bag cut after 3 strides compares strides 0 and 1 (the start-up): said in the header
    cut = _rewrite(bag, tmp_path / "cut", keep=lambda t, i: not t.startswith("/osl/") or i < 3 * spn + 10)
    r = _analyze(str(cut), "--out", str(tmp_path / "cut_an"), "--no-plots")
    assert r.returncode == 0, r.stderr
    assert "the bag holds 3 of the run's 4 strides: strides [0, 1] compared, not the run's [2, 3]" in r.stdout, r.stdout[:1500]
    # ... and stride 0 is the fade-in from rest: not an impedance measurement, said
    assert "not an impedance measurement: gait_trajectory.fade_in_s = 0.6 s reaches into stride 0" in r.stdout, r.stdout[:1500]
    assert (out / "time.png").exists()
    # a run without the perturbation: (37) compares two unperturbed strides; no impedance figure
    nop = _rewrite(bag, tmp_path / "nopulse", params={"gait_trajectory": {"pulse.enable": False}})
    r = _analyze(str(nop), "--out", str(tmp_path / "nop_an"), "--no-plots")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "nop_an" / "summary.json").read_text())["metrics"]
    assert m["impedance_rmse_nm"] is None and m["angle_tracking_rmse_deg"] == s["metrics"]["angle_tracking_rmse_deg"]
    assert any("not an impedance measurement: gait_trajectory.pulse.enable = false" in c for c in m["caveats"]), m


def _rewrite(src: Path, dst: Path, drop=(), retype=None, keep=None, mangle=None, params=None, append=()) -> Path:
    """A real bag rewritten by the real writer without ``drop`` topics / with ``retype`` {topic: type};
    ``params`` {node: {name: value}} updates the recorded parameters;
    ``keep(topic, i)`` False drops the i-th message of a topic (as best-effort transport does);
    ``mangle(topic, i, data)`` returns the bytes written instead;
    ``append`` ((topic, msgtype, data), ...) are written after the bag's messages, 1 ms apart."""
    rd = BagReader(src)
    w = BagWriter(dst).open()
    try:
        cids = {n: w.add_topic(n, (retype or {}).get(n, t.msgtype), t.qos[0] if t.qos else {})
                for n, t in rd.topics.items() if n not in drop}
        for node, p in rd.parameters.items():
            w.record_parameters(node, {**p, **(params or {}).get(node, {})})
        seen: dict = {}
        t_last = 0
        for m in rd.messages():
            i = seen[m.topic] = seen.get(m.topic, -1) + 1
            t_last = max(t_last, m.log_time_ns)
            if m.topic in cids and (keep is None or keep(m.topic, i)):
                data = m.data if mangle is None else mangle(m.topic, i, m.data)
                w.write(cids[m.topic], data, m.log_time_ns, m.publish_time_ns, m.sequence)
        for j, (topic, msgtype, data) in enumerate(append, 1):
            if topic not in cids:
                cids[topic] = w.add_topic(topic, msgtype, {})
            w.write(cids[topic], data, t_last + j * 1_000_000)
    finally:
        w.close()
    return dst


def _clean_error(r: subprocess.CompletedProcess, *needles: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout[-500:], r.stderr[-2000:])
    assert "Traceback" not in r.stderr and r.stderr.startswith("sea_analyze: error: ")
    assert len(r.stderr.strip().splitlines()) == 1
    for n in needles:
        assert n in r.stderr, r.stderr


def test_truncated_bag_is_analysed_with_loss_reported(rf_bag: Path, tmp_path: Path) -> None:
    bag = tmp_path / "cut"
    shutil.copytree(rf_bag, bag)
    f = next(bag.glob("*.mcap"))
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * 0.8)])  # what a killed recorder leaves: no summary, a partial chunk
    out = tmp_path / "an"
    r = _analyze(str(bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    rec = s["recovery"]
    assert not rec["complete"] and rec["bytes_lost"] > 0 and rec["messages_recovered"] > 0
    assert "TRUNCATED" in r.stdout
    full = BagReader(rf_bag).topics["/rfsea/state_estimate"].count
    assert 0 < s["topics"]["/rfsea/state_estimate"]["count"] < full
    assert s["metrics"]["window_end"]["rel_pct"]  # the analysis is still produced
    assert "TRUNCATED" in (out / "report.html").read_text()


def test_an_undecodable_diagnostics_or_parameter_event_is_skipped_and_counted(rf_bag: Path, tmp_path: Path) -> None:
    """One damaged message of a secondary topic ended sea_analyze with rclpy's RMWError traceback (exit 1).
    It is skipped and counted (topics.<name>.undecodable, and in the topic table), the rest analysed.

    Both topics every run: the middle /diagnostics message is cut, and a real serialised ParameterEvent
    (dob's f_q_hz = 80) and a copy of it cut in half are appended to /parameter_events (the recorder
    catches the nodes' start-up events in some runs only). The whole one is read: it is the last entry
    of ``parameter_changes``, the cut one is not."""
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
    from rclpy.serialization import serialize_message

    # the middle /diagnostics message (there are 1 per node per wall-clock second: fewer on a fast host;
    # the fifth, cut until session 17, did not exist in a compat-stage run)
    n_diag = BagReader(rf_bag).topics["/diagnostics"].count
    assert n_diag >= 1
    cut = lambda t, i, d: d[: len(d) // 2] if (t, i) == ("/diagnostics", n_diag // 2) else d
    ev = serialize_message(ParameterEvent(node="/dob", changed_parameters=[Parameter(
        name="f_q_hz", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=80.0))]))
    pe = "rcl_interfaces/msg/ParameterEvent"
    bag = _rewrite(rf_bag, tmp_path / "cut_diag", mangle=cut, append=(("/parameter_events", pe, ev),
                                                                       ("/parameter_events", pe, ev[: len(ev) // 2])))
    out = tmp_path / "an"
    r = _analyze(str(bag), "--out", str(out), "--no-plots")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert _analyze(str(rf_bag), "--out", str(tmp_path / "ref"), "--no-plots").returncode == 0
    ref = json.loads((tmp_path / "ref" / "summary.json").read_text())
    n_ref = ref["topics"].get("/parameter_events", {}).get("count", 0)
    for t, count in (("/diagnostics", ref["topics"]["/diagnostics"]["count"]), ("/parameter_events", n_ref + 2)):
        assert s["topics"][t]["undecodable"] == 1 and s["topics"][t]["count"] == count, (t, s["topics"].get(t))
    ch = s["parameter_changes"]
    assert len(ch) == len(ref["parameter_changes"]) + 1, ch
    assert {k: ch[-1][k] for k in ("node", "name", "value")} == {"node": "/dob", "name": "f_q_hz", "value": 80.0}, ch[-1]
    assert s["metrics"]["rls_err_pct"] == ref["metrics"]["rls_err_pct"]
    assert "1 undecodable" in r.stdout


def test_a_bag_cut_inside_an_estimation_window_has_no_window_end_there(rf_bag: Path, tmp_path: Path) -> None:
    """A bag that ends inside an estimation window (2.2-2.8 s) counted its last, mid-window estimate as a
    window end and printed it as rls_err_pct beside the paper's (7.07 % against the real first 2.14 %)."""
    full = _analyze(str(rf_bag), "--out", str(tmp_path / "full"), "--no-plots")
    assert full.returncode == 0, full.stderr
    ends = json.loads((tmp_path / "full" / "summary.json").read_text())["metrics"]["window_end"]["rel_pct"]
    bag = _rewrite(rf_bag, tmp_path / "cut", keep=lambda t, i: t.startswith("/parameter") or i < 2500)   # 2.5 s
    r = _analyze(str(bag), "--out", str(tmp_path / "an"), "--no-plots")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "an" / "summary.json").read_text())["metrics"]
    assert len(ends) >= 2 and m["window_cut_dropped"] is True, (ends, m)
    assert m["window_end"]["rel_pct"] == [] and m["rls_err_pct"] is None, m["window_end"]
    assert "ends inside an estimation window" in r.stdout and "window_cut_dropped" not in r.stdout, r.stdout[:2000]


def test_a_cut_per_sample_message_and_non_finite_values_are_counted_not_fatal(rf_bag: Path, tmp_path: Path) -> None:
    """One cut /rfsea/state_estimate message refused the whole analysis (a damaged chunk or joints in
    another order are skipped and counted); NaN values turned metrics into '-' while the header said the
    bag was intact. Now the message is skipped and counted (its sample missing), and NaN/inf are counted
    per symbol and named in the header."""
    from sea_control.contract import load_contract
    from sea_control.nodes.sampling import codec

    c = codec(load_contract().topic("/rfsea/state_estimate"))

    def mangle(t: str, i: int, d: bytes) -> bytes:
        if t != "/rfsea/state_estimate":
            return d
        if i == 100:
            return d[:40]
        if i in (200, 201):
            k, vals = c.decode(d)
            return c.encode({**vals, "m_hat": float("nan")}, k)
        return d
    bag = _rewrite(rf_bag, tmp_path / "m", mangle=mangle)
    r = _analyze(str(bag), "--out", str(tmp_path / "an"), "--no-plots")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    s = json.loads((tmp_path / "an" / "summary.json").read_text())
    t = s["topics"]["/rfsea/state_estimate"]
    assert t["undecodable"] == 1 and t["k_missing"] == 1 and t["non_finite"] == {"m_hat": 2}, t
    assert "NaN/inf values (samples): /rfsea/state_estimate m_hat 2" in r.stdout and "1 undecodable" in r.stdout


def test_default_out_of_a_dot_bag_and_of_dotted_names(tmp_path: Path) -> None:
    """``sea_analyze .`` inside a bag directory gave a ValueError traceback; ``run.1`` and ``run.2``
    both wrote ``run_analysis`` (the second replaced the first). Only a .mcap suffix is dropped now."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    for name in ("run.1", "run.2"):
        w = BagWriter(tmp_path / name).open()
        try:
            cid = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", {"depth": 1})
            for k in range(5):
                c = Clock()
                c.clock.nanosec = k
                w.write(cid, serialize_message(c), 10**9 + k)
        finally:
            w.close()
        r = _analyze(str(tmp_path / name), "--no-plots")
        assert r.returncode == 0, r.stderr
        assert (tmp_path / f"{name}_analysis" / "summary.json").exists(), r.stdout[-300:]
    r = subprocess.run([PY, "-m", "sea_control.analysis.cli", ".", "--no-plots"], cwd=tmp_path / "run.1",
                       env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert (tmp_path / "run.1_analysis" / "summary.json").exists()


def test_missing_topic_wrong_type_foreign_and_junk_bags(rf_bag: Path, tmp_path: Path) -> None:
    _clean_error(_analyze(str(_rewrite(rf_bag, tmp_path / "miss", drop=("/rfsea/state_estimate",)))),
                 "missing topics: /rfsea/state_estimate")
    _clean_error(_analyze(str(_rewrite(rf_bag, tmp_path / "wrong", retype={"/rfsea/reference": "std_msgs/msg/Float64MultiArray"}))),
                 "wrong message types", "/rfsea/reference is std_msgs/msg/Float64MultiArray")
    foreign = tmp_path / "foreign"
    w = BagWriter(foreign).open()
    try:
        cid = w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for k in range(50):
            w.write(cid, joint_state_bytes(k * 10**7, ["wheel_left", "wheel_right"], [k, -k]), k * 10**7)
    finally:
        w.close()
    _clean_error(_analyze(str(foreign)), "not a sea_control bag", "/joint_states")
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    _clean_error(_analyze(str(tmp_path / "junk.mcap")))
    _clean_error(_analyze(str(tmp_path / "nothing_here")), "does not exist")


def test_extract_decodes_rclpy_bytes_counts_gaps_and_duplicates(tmp_path: Path) -> None:
    """The batch decoder on rclpy-serialised messages (uninitialised padding bytes), a layout change,
    a re-sent sample and a dropped one: values, k, missing and duplicate counts."""
    from sea_control.analysis.signals import extract
    from sea_control.contract import load_contract

    c = load_contract()
    t = c.topic("/osl/measurement")
    names = list(t.joints)
    dt = 2_222_222
    rng = np.random.default_rng(0)
    vals = rng.normal(size=(20000, 4))
    w = BagWriter(tmp_path / "b", chunk_size=8 * 1024).open()
    try:
        cid = w.add_topic(t.name, t.type)
        ks = [k for k in range(20000) if k != 777] + [5000]   # 777 dropped, 5000 re-sent at the end
        for j, k in enumerate(ks):
            frame = "" if k % 3000 else "base_link"            # another layout now and then (same joints)
            w.write(cid, joint_state_bytes(k * dt, names, vals[k, :2], vals[k, 2:], frame_id=frame), j)
    finally:
        w.close()
    sig, stats, _ = extract(BagReader(tmp_path / "b"), c, dt, progress=False)
    s = sig[t.name]
    expect = [k for k in range(20000) if k != 777]
    assert s.k.tolist() == expect
    np.testing.assert_array_equal(s.values["phi_a"], vals[expect, 0])
    np.testing.assert_array_equal(s.values["phi_j_dot"], vals[expect, 3])
    st = stats[t.name].summary()
    assert st["count"] == 20000 and st["k_missing"] == 1 and st["k_duplicates"] == 1 and st["k_gaps_first"] == [[776, 778]]


def test_joints_in_another_order_are_not_read_swapped(tmp_path: Path) -> None:
    """A JointState whose names are the contract's in another order is not decoded (its arrays would
    be read swapped): a topic with only such messages is refused naming the joints; a stray one
    among good ones is dropped, and its sample counts as missing."""
    from sea_control.analysis.signals import extract
    from sea_control.bagio import BagError
    from sea_control.contract import load_contract

    c = load_contract()
    t = c.topic("/osl/measurement")
    dt = 2_222_222
    for name, swapped in (("all", set(range(100))), ("one", {40})):
        w = BagWriter(tmp_path / name).open()
        try:
            cid = w.add_topic(t.name, t.type)
            for k in range(100):
                nm = t.joints[::-1] if k in swapped else t.joints
                w.write(cid, joint_state_bytes(k * dt, nm, [k, 2 * k], [3 * k, 4 * k]), k)
        finally:
            w.close()
        if name == "all":
            with pytest.raises(BagError, match=r"expected joints \['knee_motor', 'environment_motor'\] in this order.*"
                                                r"the joint names are \['environment_motor', 'knee_motor'\]"):
                extract(BagReader(tmp_path / name), c, dt, progress=False)
            continue
        sig, stats, _ = extract(BagReader(tmp_path / name), c, dt, progress=False)
        s = sig[t.name]
        assert 40 not in s.k.tolist() and len(s.k) == 99
        np.testing.assert_array_equal(s.values["phi_j"], 2 * s.k)


def test_progress_bar_on_a_terminal_only(rf_bag: Path, tmp_path: Path) -> None:
    import os
    import pty

    cmd = [PY, "-m", "sea_control.analysis.cli", str(rf_bag), "--out", str(tmp_path / "a"), "--no-plots"]
    master, slave = pty.openpty()
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            b = os.read(master, 4096)
        except OSError:
            break
        if not b:
            break
        chunks.append(b)
    p.wait(timeout=120)
    os.close(master)
    tty_err = b"".join(chunks).decode(errors="replace")
    assert p.returncode == 0 and "100.0%" in tty_err and "messages" in tty_err
    r = _analyze(str(rf_bag), "--out", str(tmp_path / "b"), "--no-plots")
    assert r.returncode == 0 and "%" not in r.stderr  # not a terminal: no bar


def test_timing_histogram_keeps_its_scale_and_counts_the_outliers(tmp_path: Path) -> None:
    """A lockstep run's start-up wait (seconds) once squeezed every bar of the timing plot into its
    first bin (docs/img, session 8): the axis now ends at 3 x p99 and the legend counts what lies
    outside it, with the extreme value, and the non-finite samples."""
    from sea_control.analysis import plots

    rng = np.random.default_rng(0)
    lat = np.r_[rng.gamma(4.0, 0.2e-3, 20000), 2.0]            # s; one 2 s wait
    per = np.r_[rng.normal(2.2e-3, 0.1e-3, 20000), np.nan, -1.5]
    lo, hi = plots.hist_range([lat * 1e3])
    assert lo == 0.0 and hi == pytest.approx(3.0 * np.percentile(lat * 1e3, 99))
    fin = per[np.isfinite(per)] * 1e3
    lo, hi = plots.hist_range([fin])                            # the -1.5 s sample is cut at -3 x p99 of |x|
    assert lo == pytest.approx(-3.0 * np.percentile(np.abs(fin), 99)) and hi == pytest.approx(fin.max())
    files = plots.timing([{"loop": {"latency_s": lat, "period_s": per}}], [{"bag": "b", "configuration": "c"}], tmp_path)
    svg = next(f for f in files if f.suffix == ".svg").read_text()
    assert "1 beyond the axis, max 2000 ms" in svg
    assert "1 below the axis, min -1500 ms" in svg and "1 not finite" in svg
    assert svg.count("beyond the axis") == 1                   # the period has no high outlier
