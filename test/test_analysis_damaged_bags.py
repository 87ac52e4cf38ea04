"""sea_analyze on damaged bags and damaged messages (``rf_bag``, conftest.py, rewritten; and small bags
written here):

- a truncated bag (a killed recorder) is analysed, with the loss reported; the coverage says whether
  a short run stopped early, lost samples in transport or lost a damaged chunk;
- an undecodable /diagnostics or /parameter_events message, a cut per-sample message and NaN/inf
  values are skipped and counted, not fatal;
- missing topics, wrong types, a foreign bag, junk and a missing path: exit 2 with a one-line reason
  and no traceback;
- the batch decoder on rclpy bytes counts gaps and duplicates, and joints in another order are not
  read swapped.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import analyze, joint_state_bytes, rewrite_bag  # noqa: E402

from sea_control.bagio import BagReader, BagWriter  # noqa: E402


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
    r = analyze(str(bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    rec = s["recovery"]
    assert not rec["complete"] and rec["bytes_lost"] > 0 and rec["messages_recovered"] > 0
    assert "TRUNCATED" in r.stdout
    full = BagReader(rf_bag).topics["/rfsea/state_estimate"].count
    assert 0 < s["topics"]["/rfsea/state_estimate"]["count"] < full
    assert s["metrics"]["window_end"]["rel_pct"]  # the analysis is still produced
    assert "TRUNCATED" in (out / "report.html").read_text()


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
    bag = rewrite_bag(rf_bag, tmp_path / "cut_diag", mangle=cut, append=(("/parameter_events", pe, ev),
                                                                       ("/parameter_events", pe, ev[: len(ev) // 2])))
    out = tmp_path / "an"
    r = analyze(str(bag), "--out", str(out), "--no-plots")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert analyze(str(rf_bag), "--out", str(tmp_path / "ref"), "--no-plots").returncode == 0
    ref = json.loads((tmp_path / "ref" / "summary.json").read_text())
    n_ref = ref["topics"].get("/parameter_events", {}).get("count", 0)
    for t, count in (("/diagnostics", ref["topics"]["/diagnostics"]["count"]), ("/parameter_events", n_ref + 2)):
        assert s["topics"][t]["undecodable"] == 1 and s["topics"][t]["count"] == count, (t, s["topics"].get(t))
    ch = s["parameter_changes"]
    assert len(ch) == len(ref["parameter_changes"]) + 1, ch
    assert {k: ch[-1][k] for k in ("node", "name", "value")} == {"node": "/dob", "name": "f_q_hz", "value": 80.0}, ch[-1]
    assert s["metrics"]["rls_err_pct"] == ref["metrics"]["rls_err_pct"]
    assert "1 undecodable" in r.stdout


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
    bag = rewrite_bag(rf_bag, tmp_path / "m", mangle=mangle)
    r = analyze(str(bag), "--out", str(tmp_path / "an"), "--no-plots")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    s = json.loads((tmp_path / "an" / "summary.json").read_text())
    t = s["topics"]["/rfsea/state_estimate"]
    assert t["undecodable"] == 1 and t["k_missing"] == 1 and t["non_finite"] == {"m_hat": 2}, t
    assert "NaN/inf values (samples): /rfsea/state_estimate m_hat 2" in r.stdout and "1 undecodable" in r.stdout


def test_missing_topic_wrong_type_foreign_and_junk_bags(rf_bag: Path, tmp_path: Path) -> None:
    _clean_error(analyze(str(rewrite_bag(rf_bag, tmp_path / "miss", drop=("/rfsea/state_estimate",)))),
                 "missing topics: /rfsea/state_estimate")
    _clean_error(analyze(str(rewrite_bag(rf_bag, tmp_path / "wrong", retype={"/rfsea/reference": "std_msgs/msg/Float64MultiArray"}))),
                 "wrong message types", "/rfsea/reference is std_msgs/msg/Float64MultiArray")
    foreign = tmp_path / "foreign"
    w = BagWriter(foreign).open()
    try:
        cid = w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for k in range(50):
            w.write(cid, joint_state_bytes(k * 10**7, ["wheel_left", "wheel_right"], [k, -k]), k * 10**7)
    finally:
        w.close()
    _clean_error(analyze(str(foreign)), "not a sea_control bag", "/joint_states")
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    _clean_error(analyze(str(tmp_path / "junk.mcap")))
    _clean_error(analyze(str(tmp_path / "nothing_here")), "does not exist")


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
