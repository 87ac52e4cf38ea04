"""sea_replay on a bag recorded from a real lockstep RFSEA run.

- with the recorded parameters the replayed /rfsea/state_estimate equals the recorded one to 1e-9
  relative (the documented tolerance; it is bit-identical in practice) and every other topic is
  copied byte for byte;
- a new forgetting factor changes the estimates and the new bag analyses and compares;
- bad --set values are rejected with a reason (exit 2).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import SHORT_RF, sea_run_bag  # noqa: E402

from sea_control.bagio import BagReader  # noqa: E402

PY = sys.executable
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    return sea_run_bag("config/run_rfsea_mass_estimation.yaml", SHORT_RF, tmp_path_factory.getbasetemp())


def _replay(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "sea_control.analysis.replay", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=300)


def _signals(bag: Path, topic: str):
    from sea_control.contract import read_signals
    return {k: np.asarray(v) for k, v in read_signals(bag, [topic])[topic].items()}


def test_replay_with_recorded_parameters_reproduces_estimates(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "same"
    r = _replay(str(bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    a, b = _signals(bag, "/rfsea/state_estimate"), _signals(out, "/rfsea/state_estimate")
    assert len(a["m_hat"]) == len(b["m_hat"]) > 1000
    for k in ("m_hat", "theta_hat", "theta_ddot_hat", "tau_L_hat", "estimation_active"):
        np.testing.assert_allclose(b[k], a[k], rtol=1e-9, atol=1e-12, err_msg=k)
    ra, rb = BagReader(bag), BagReader(out)
    for t in ("/rfsea/measurement", "/rfsea/reference", "/rfsea/force_command"):
        assert [m.data for m in ra.messages([t])] == [m.data for m in rb.messages([t])], t
    assert json.loads(rb.metadata["custom_data"]["sea_control.replay"])["changes"] == {"state_estimator": {}}
    # encoded by the node's own codec: an unchanged replay is the recording byte for byte (rclpy's
    # serializer left its padding uninitialised: no two replays were identical, and rosbags refused them)
    t = "/rfsea/state_estimate"
    assert _first_per_stamp(ra, t) == [m.data for m in rb.messages([t])]
    rep = json.loads(r.stdout)
    assert rep["samples_written"] == {t: len(_first_per_stamp(ra, t))} and rep["samples_not_recomputed"] == {t: 0}, rep
    assert rep["recorded_outputs_dropped"] == {t: 0}, rep
    assert rep["mode"] == "lockstep", rep


def _first_per_stamp(reader: BagReader, topic: str) -> list:
    """The recorded messages of ``topic``, the first of each header stamp: a loaded host's lockstep run may
    hold a resend of a sample (seen in CI: two of them), which the replay writes once."""
    from sea_control.nodes.cdr import stamp_of

    seen, out = set(), []
    for m in reader.messages([topic]):
        k = stamp_of(m.data)
        if k not in seen:
            seen.add(k)
            out.append(m.data)
    return out


def _copy_bag(src: Path, dst: Path, drop: tuple = (), params: dict = None, every: tuple = (), dup: tuple = ()) -> Path:
    """``src`` rewritten by the real writer: topics in ``drop`` left out, recorded parameters updated;
    ``every = (topic, n)`` leaves out every n-th message of that topic (lost samples); ``dup = (topic, i)``
    writes its i-th message twice (a lockstep resend)."""
    from sea_control.bagio import BagWriter

    r = BagReader(src)
    w = BagWriter(dst).open()
    try:
        cids = {n: w.add_topic(n, t.msgtype, (t.qos or [{}])[0]) for n, t in r.topics.items() if n not in drop}
        for node, vals in r.parameters.items():
            w.record_parameters(node, {**vals, **(params or {}).get(node, {})})
        seen, nd = 0, 0
        for m in r.messages():
            if every and m.topic == every[0]:
                seen += 1
                if seen % every[1] == 0:
                    continue
            if m.topic in cids:
                w.write(cids[m.topic], m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
                if dup and m.topic == dup[0]:
                    nd += 1
                    if nd == dup[1] + 1:
                        w.write(cids[m.topic], m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    finally:
        w.close()
    return dst


def test_replay_refuses_a_realtime_bag_and_one_without_the_outputs(bag: Path, tmp_path: Path) -> None:
    """A real-time recording is not reproduced by a sample-by-sample replay (the live node fed lagged
    inputs their latest value and dropped incomplete samples: 5.7 % recorded, 79 % replayed, exit 0):
    refused unless --allow-realtime, which the report then states. A bag without the replayed node's
    outputs gave a bag with none of them and exit 0: refused."""
    rt = _copy_bag(bag, tmp_path / "rt", params={"state_estimator": {"mode": "realtime"}})
    r = _replay(str(rt), "--out", str(tmp_path / "rt_out"))
    assert r.returncode == 2 and "recorded in real time" in r.stderr and "--allow-realtime" in r.stderr, r.stderr
    assert not (tmp_path / "rt_out").exists()
    r = _replay(str(rt), "--allow-realtime", "--out", str(tmp_path / "rt_out"))
    assert r.returncode == 0 and "not a reproduction" in json.loads(r.stdout)["mode"], r.stderr
    assert "warning" not in r.stderr and set(json.loads(r.stdout)["recorded_outputs_dropped"].values()) == {0}, r.stderr
    # a resent sample (two copies of one stamp) is written once and is not a loss: no warning
    d = _copy_bag(bag, tmp_path / "dup", params={"state_estimator": {"mode": "realtime"}}, dup=("/rfsea/state_estimate", 5))
    r = _replay(str(d), "--allow-realtime", "--out", str(tmp_path / "dup_out"))
    rep = json.loads(r.stdout)
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr
    assert rep["recorded_duplicates_dropped"] == {"/rfsea/state_estimate": 1 + BagReader(bag).topics["/rfsea/state_estimate"].count
                                                  - len(_first_per_stamp(BagReader(bag), "/rfsea/state_estimate"))}, rep
    assert rep["recorded_outputs_dropped"] == {"/rfsea/state_estimate": 0}, rep
    # lost input samples (real time): their recorded outputs are not copied, and the replay says so
    lossy = _copy_bag(bag, tmp_path / "rt_lossy", params={"state_estimator": {"mode": "realtime"}},
                      every=("/rfsea/reference", 100))
    r = _replay(str(lossy), "--allow-realtime", "--out", str(tmp_path / "lossy_out"))
    rep, t = json.loads(r.stdout), "/rfsea/state_estimate"
    lost = BagReader(bag).topics["/rfsea/reference"].count // 100
    assert r.returncode == 0 and rep["samples_not_recomputed"][t] == lost > 0, (r.stderr, rep)
    assert rep["recorded_outputs_dropped"][t] == (BagReader(lossy).topics[t].count - rep["samples_written"][t]
                                                  - rep["recorded_duplicates_dropped"][t]) == lost, rep
    assert BagReader(tmp_path / "lossy_out").topics[t].count == rep["samples_written"][t]
    assert f"warning: {lost} recorded {t} messages are not in the new bag" in r.stderr, r.stderr
    no = _copy_bag(bag, tmp_path / "no_est", drop=("/rfsea/state_estimate",))
    r = _replay(str(no), "--out", str(tmp_path / "no_out"))
    assert r.returncode == 2 and "the bag has no recorded /rfsea/state_estimate" in r.stderr, r.stderr


def test_new_forgetting_factor_changes_estimates_and_compares(bag: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "new.yaml"
    cfg.write_text("state_estimator:\n  ros__parameters:\n    mass_estimator.lam: 0.98\n")
    out = tmp_path / "lam098"
    r = _replay(str(bag), "--config", str(cfg), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert BagReader(out).parameters["state_estimator"]["mass_estimator.lam"] == 0.98
    a, b = _signals(bag, "/rfsea/state_estimate"), _signals(out, "/rfsea/state_estimate")
    assert np.max(np.abs(a["m_hat"] - b["m_hat"])) > 1e-3
    np.testing.assert_array_equal(a["theta_hat"], b["theta_hat"])  # the Kalman part is unchanged
    c = subprocess.run([PY, "-m", "sea_control.analysis.cli", "--compare", str(bag), str(out), "--out",
                        str(tmp_path / "cmp"), "--no-plots"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert c.returncode == 0, c.stderr
    runs = json.loads((tmp_path / "cmp" / "summary.json").read_text())["runs"]
    assert runs[0]["metrics"]["rls_err_pct"] != runs[1]["metrics"]["rls_err_pct"]
    assert "rls_err_pct" in c.stdout
    # the replayed bag says what it is (its header looked like a live run's); the recorded one does not
    assert runs[0]["replay"] is None and runs[1]["replay"]["source"] == str(bag)
    assert runs[1]["replay"]["changes"] == {"state_estimator": {"mass_estimator.lam": 0.98}}
    assert (f"a sea_replay of {bag} (state_estimator recomputed open loop; changes: state_estimator: "
            "mass_estimator.lam=0.98") in c.stdout, c.stdout[:2000]
    assert "NOTE:" not in c.stdout and json.loads((tmp_path / "cmp" / "summary.json").read_text())["caveats"] == []


def test_replay_accepts_the_params_file_sea_run_wrote(bag: Path, tmp_path: Path) -> None:
    """The run's own params.yaml (with ROS's use_sim_time in every node section) is a valid --config."""
    cfg = bag.parent / "params.yaml"
    assert "use_sim_time" in cfg.read_text()
    out = tmp_path / "own_params"
    r = _replay(str(bag), "--config", str(cfg), "--out", str(out))
    assert r.returncode == 0, r.stderr
    a, b = _signals(bag, "/rfsea/state_estimate"), _signals(out, "/rfsea/state_estimate")
    np.testing.assert_allclose(b["m_hat"], a["m_hat"], rtol=1e-9, atol=1e-12)
    # a params.yaml written before session 18 holds state_estimator's mass_estimator.method: rls (removed, it
    # was ignored): still a valid --config; another value is refused (it never chose the estimator)
    import yaml

    doc = yaml.safe_load(cfg.read_text())
    for method, ok in (("rls", True), ("lms", False)):
        doc["state_estimator"]["ros__parameters"]["mass_estimator.method"] = method
        old = tmp_path / f"old_{method}.yaml"
        old.write_text(yaml.safe_dump(doc))
        r = _replay(str(bag), "--config", str(old), "--out", str(tmp_path / f"old_{method}"))
        assert (r.returncode == 0) == ok and "Traceback" not in r.stderr, r.stderr
        assert ok or "unknown parameter(s) mass_estimator.method" in r.stderr, r.stderr


def test_bad_values_rejected_with_reason(bag: Path, tmp_path: Path) -> None:
    r = _replay(str(bag), "--set", "state_estimator.mass_estimator.lam=1.5", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "mass_estimator.lam" in r.stderr and "Traceback" not in r.stderr
    r = _replay(str(bag), "--set", "state_estimator.no_such=1", "--out", str(tmp_path / "y"))
    assert r.returncode == 2 and "no_such" in r.stderr and "mass_estimator.lam," in r.stderr, r.stderr  # the names offered
    # the live node's own settings change nothing in a replay: refused (it was recorded as a "change", session 18)
    r = _replay(str(bag), "--set", "state_estimator.mode=realtime", "--out", str(tmp_path / "m"))
    assert r.returncode == 2 and "state_estimator.mode has no effect in a replay" in r.stderr, r.stderr
    r = _replay(str(bag), "--set", "state_estimator.stale_timeout_s=3.0", "--out", str(tmp_path / "m2"))
    assert r.returncode == 2 and "stale_timeout_s has no effect in a replay" in r.stderr, r.stderr
    r = _replay(str(bag), "--nodes", "plant_sim", "--out", str(tmp_path / "z"))
    assert r.returncode == 2 and "cannot replay plant_sim" in r.stderr
    # changes that would be silently ignored (bad-input review, session 5)
    r = _replay(str(bag), "--set", "impedance_controller.impedance.K_d=1", "--out", str(tmp_path / "a"))
    assert r.returncode == 2 and "impedance_controller is not replayed" in r.stderr
    cfg = tmp_path / "typo.yaml"
    cfg.write_text("state_estimatr:\n  ros__parameters:\n    mass_estimator.lam: 0.98\n")
    r = _replay(str(bag), "--config", str(cfg), "--out", str(tmp_path / "b"))
    assert r.returncode == 2 and "section 'state_estimatr' is not a sea_control node" in r.stderr
    assert "did you mean 'state_estimator'?" in r.stderr
    # an experiment's own params file (sections experiment, arm_controller, ...) is a valid --config
    r = _replay(str(bag), "--config", "config/rfsea_mass_estimation.yaml", "--out", str(tmp_path / "d"))
    assert r.returncode == 0, r.stderr
    r = _replay(str(bag), "--nodes", "", "--out", str(tmp_path / "c"))
    assert r.returncode == 2 and "--nodes is empty" in r.stderr
    r = _replay(str(bag), "--out", "/proc/no/such/bag")
    assert r.returncode == 2 and "--out /proc/no/such/bag" in r.stderr and "Traceback" not in r.stderr
    r = _replay(str(bag), "--out", "/proc/x")     # its parent exists: was refused only after the whole replay
    assert r.returncode == 2 and "cannot be created under /proc" in r.stderr and "{" not in r.stdout, r.stderr
    (tmp_path / "exists").mkdir()                  # refused before the replay is computed, not after it
    r = _replay(str(bag), "--out", str(tmp_path / "exists"))
    assert r.returncode == 2 and "exists already" in r.stderr and "{" not in r.stdout, r.stderr


def test_replay_refuses_joints_in_another_order(tmp_path: Path) -> None:
    """The replay's decoder reads each JointState's names: the contract's joints in another order would
    feed the estimator swapped arrays, so the bag is refused naming the topic, the stamp and both orders."""
    from conftest_bags import joint_state_bytes

    from sea_control.analysis.replay import _columns
    from sea_control.bagio import BagError, BagWriter
    from sea_control.contract import load_contract

    t = load_contract().topic("/rfsea/measurement")
    sizes = {f: len(v.symbols) for f, v in t.fields.items()}
    for name, joints in (("good", t.joints), ("swapped", t.joints[::-1])):
        w = BagWriter(tmp_path / name).open()
        try:
            cid = w.add_topic(t.name, t.type)
            for k in range(3):
                arrs = {f: [float(k)] * sizes.get(f, 0) for f in ("position", "velocity", "effort")}
                w.write(cid, joint_state_bytes(k * 1000, joints, arrs["position"], arrs["velocity"], arrs["effort"]), k)
        finally:
            w.close()
    assert sorted(_columns(BagReader(tmp_path / "good"), [t.name])[t.name]) == [0, 1000, 2000]
    assert len(t.joints) == 2, t.joints
    with pytest.raises(BagError, match=rf"{t.name} stamp 0: JointState.name is .*: expected .*, in this order"):
        _columns(BagReader(tmp_path / "swapped"), [t.name])


def test_replay_refuses_a_message_that_is_not_a_joint_state(tmp_path: Path) -> None:
    """A per-sample message cut short (or not a JointState at all) is a BagError naming the topic, which
    sea_replay prints as one line, not a struct.error traceback."""
    from conftest_bags import joint_state_bytes

    from sea_control.analysis.replay import _columns
    from sea_control.bagio import BagError, BagWriter
    from sea_control.contract import load_contract

    t = load_contract().topic("/rfsea/measurement")
    sizes = {f: len(v.symbols) for f, v in t.fields.items()}
    arrs = {f: [1.0] * sizes.get(f, 0) for f in ("position", "velocity", "effort")}
    good = joint_state_bytes(0, t.joints, arrs["position"], arrs["velocity"], arrs["effort"])
    for name, data in (("cut", good[:len(good) - 12]), ("bytes", b"\x00\x01\x00\x00" + bytes(6))):
        w = BagWriter(tmp_path / name).open()
        try:
            cid = w.add_topic(t.name, t.type)
            w.write(cid, good, 0)
            w.write(cid, data, 1)
        finally:
            w.close()
        with pytest.raises(BagError, match=rf"^{t.name}: a message is not a valid sensor_msgs/msg/JointState \("):
            _columns(BagReader(tmp_path / name), [t.name])
