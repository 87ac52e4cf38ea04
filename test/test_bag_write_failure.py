"""A write failure (disk full, file size limit) never takes the bag with it.

The failure is real: the writing process runs under ``RLIMIT_FSIZE`` with
``SIGXFSZ`` ignored, so the kernel refuses every byte past the limit with
EFBIG ("File too large"), as a full disk refuses them with ENOSPC. Checked:

- :class:`~sea_control.bagio.BagWriter`: the first failure is kept in
  ``error`` (what, where, what survived), later writes raise ``BagError``
  and are counted in ``lost``, ``close`` does not raise (twice), and the
  MCAP file keeps every chunk flushed before, which ``BagReader`` recovers;
  ``metadata.yaml`` carries the reason in ``custom_data``;
- the ``recorder`` node under a real 4.5 kHz publisher: it keeps running, reports
  ``fault.write_error`` (the messages lost) on /diagnostics at ERROR with the reason, and on SIGINT exits 1 with a one-line
  reason; its bag is readable.
"""
from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import ros_env  # noqa: E402

from sea_control.bagio import BagReader  # noqa: E402

PY = sys.executable
HERE = Path(__file__).parent
LIMIT = 100_000  # bytes: the largest file the writing process may have


def _limited() -> None:
    """preexec_fn: past LIMIT bytes a write fails with EFBIG instead of killing the process."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT, LIMIT))


WRITER = textwrap.dedent("""
    import json, sys
    from sea_control.bagio import BagError, BagWriter
    w = BagWriter(sys.argv[1], chunk_size=4096, flush_period_s=1e9, compression="none").open()
    cid = w.add_topic("/x", "std_msgs/msg/Float64", {"depth": 10})
    ok, errors = 0, []
    for k in range(5000):                       # 5000 * 12 B of payload: far past the limit
        try:
            w.write(cid, b"\\x00\\x01\\x00\\x00" + k.to_bytes(8, "little"), 1000 + k, sequence=k + 1)
            ok += 1
        except BagError as e:
            errors.append(str(e))
            if len(errors) == 3:
                break
    w.close()
    w.close()                                   # idempotent, even after a failure
    print(json.dumps({"ok": ok, "errors": errors, "error": w.error, "lost": w.lost, "failure": w.failure()}))
""")


def test_writer_keeps_the_chunks_flushed_before_a_failure(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    p = subprocess.run([PY, "-c", WRITER, str(bag)], capture_output=True, text=True, timeout=60, preexec_fn=_limited)
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads(p.stdout.strip().splitlines()[-1])
    assert "File too large" in res["error"] and str(bag) in res["error"], res["error"]
    assert res["errors"] == [res["error"]] * 3 and res["lost"] == 3, res
    assert res["failure"] == f"{res['error']}; {res['ok']} messages were written before, 3 lost after", res["failure"]
    r = BagReader(bag)
    assert not r.recovery.complete and "no summary/footer" in r.recovery.describe(), r.recovery.describe()
    ks = [int.from_bytes(m.data[4:], "little") for m in r.messages(["/x"])]
    per_chunk = 4096 // 12 + 2                  # messages of one chunk (12 B each, plus record overhead: fewer)
    assert ks == list(range(len(ks))), "recovered messages out of order or with gaps"
    assert res["ok"] - 2 * per_chunk <= len(ks) <= res["ok"], (len(ks), res["ok"])
    assert (bag / f"{bag.name}.mcap").stat().st_size <= LIMIT
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["sea_control.write_error"] == res["error"]


def _recorder_status_after_failure(timeout_s: float) -> dict:
    """The first recorder /diagnostics status at level ERROR (this process on the test's domain), as a dict."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from sea_control.contract import qos_profile

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    got: dict = {}
    try:
        node = rclpy.create_node("diag_probe", context=ctx)

        def cb(msg: DiagnosticArray) -> None:
            for st in msg.status:
                level = st.level[0] if isinstance(st.level, bytes) else int(st.level)   # a ROS byte: bytes here
                if st.name == "recorder" and level == 2 and not got:
                    got.update({"message": st.message, **{kv.key: kv.value for kv in st.values}})
        node.create_subscription(DiagnosticArray, "/diagnostics", cb, qos_profile("/diagnostics"))
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        t_end = time.monotonic() + timeout_s
        while not got and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    return got


def test_recorder_survives_a_write_failure_and_exits_1_with_the_reason(tmp_path: Path, monkeypatch) -> None:
    env = ros_env()
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        monkeypatch.setenv(k, env[k])
    bag = tmp_path / "bag"
    rec = subprocess.Popen([PY, "-m", "sea_control.nodes.recorder", "--ros-args", "-p", f"output:={bag}",
                            "-p", "model:=osl_testbed", "-p", "compression:=none"], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, preexec_fn=_limited)
    try:
        from test_recorder import _publisher  # the real publisher process of the recorder tests
        pub = _publisher(env, "/osl/measurement,/osl/motor_command,/osl/reference", 3000, 1500.0, 1000)
        pout, _ = pub.communicate(timeout=90)
        assert "published 3000" in pout, pout
        status = _recorder_status_after_failure(20.0)   # published once a second
        assert rec.poll() is None, "the recorder died on the write failure"
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.communicate()
    assert rec.returncode == 1, out
    assert "File too large" in status.get("message", ""), status
    assert int(status["fault.write_error"]) > 0, status
    err = [ln for ln in out.splitlines() if ln.startswith("recorder: error:")]
    assert len(err) == 1 and "File too large" in err[0] and str(bag) in err[0] and "lost after" in err[0], out
    r = BagReader(bag)
    assert not r.recovery.complete
    n = {t: i.count for t, i in r.topics.items()}
    assert min(n["/osl/measurement"], n["/osl/motor_command"], n["/osl/reference"]) > 100, n   # what came before
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "File too large" in meta["custom_data"]["sea_control.write_error"]


@pytest.mark.parametrize("single", [True, False], ids=["single_process", "processes"])
def test_sea_run_fails_when_its_bag_does(tmp_path: Path, monkeypatch, single: bool) -> None:
    """A run whose recorder could not write its bag is a failed run, in both layouts, with the reason."""
    env = ros_env()
    out = tmp_path / "run"
    cmd = [PY, "-m", "sea_control.bringup", "config/run_osl_walking_perturbation.yaml", "--out", str(out),
           "--set", "plant_sim.n_steps=1500"] + (["--single-process"] if single else [])
    p = subprocess.run(cmd, cwd=HERE.parent, env=env, capture_output=True, text=True, timeout=240, preexec_fn=_limited)
    log = p.stderr if single else p.stderr + (out / "logs" / "recorder.log").read_text()
    assert p.returncode == (1 if single else 4), log[-3000:]
    assert "sea_run: run failed" in p.stderr, p.stderr[-2000:]
    assert "recorder: error:" in log and "File too large" in log and " lost after" in log, log[-3000:]
    if not single:
        assert "sea_run: recorder exited with status 1: the bag is incomplete" in p.stderr, p.stderr[-2000:]
    r = BagReader(out / "bag")
    assert not r.recovery.complete and r.topics["/osl/measurement"].count > 100, r.recovery.describe()
