"""sea_run stopped from outside (bad-input review, session 5).

- SIGTERM to sea_run ends the run as Ctrl-C does: the plant and the controllers stop first, then
  the recorder drains what is in flight, so the bag is closed and readable, no node is left running, and the status is 128 + 15 (the run was cut short);
- the same in ``--single-process``;
- a recorder stopped mid-run makes the run fail (status 6) instead of a silent, partial bag.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import List

import pytest

from conftest import PY, REPO

SCENARIO = "config/run_rfsea_mass_estimation.yaml"  # 36 200 samples: long enough to stop mid-run


def _children(pid: int) -> List[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                continue
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "sea_control.bringup", SCENARIO, "--out", str(out), *extra], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_recording(out: Path, p: subprocess.Popen, timeout: float = 120.0) -> None:
    """Until the bag holds some samples (its MCAP file has grown past 200 kB)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        assert p.poll() is None, p.communicate()[1][-2000:]
        files = list((out / "bag").glob("*.mcap")) if (out / "bag").exists() else []
        if files and files[0].stat().st_size > 200_000:
            return
        time.sleep(0.2)
    p.kill()
    raise AssertionError("the run never started recording")


def _bag_readable(out: Path) -> int:
    from mcap.reader import make_reader

    from sea_control.bagio import BagReader

    (f,) = list((out / "bag").glob("*.mcap"))
    with open(f, "rb") as fh:
        summary = make_reader(fh).get_summary()  # the footer and summary exist: the writer closed it
    assert summary is not None and summary.statistics is not None
    n = sum(1 for _ in BagReader(out / "bag").messages(["/rfsea/measurement"]))
    assert n == summary.statistics.channel_message_counts[
        next(c.id for c in summary.channels.values() if c.topic == "/rfsea/measurement")]
    return n


@pytest.mark.parametrize("mode", ["processes", "single_process"])
def test_sigterm_stops_the_run_cleanly_and_reports_it(tmp_path: Path, ros_domain: int, mode: str) -> None:
    out = tmp_path / "run"
    p = _start(out, *(["--single-process"] if mode == "single_process" else []))
    _wait_recording(out, p)
    kids = _children(p.pid)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert f"stopped by SIGTERM (status 143): the run was cut short; its bag (closed, readable) is {out / 'bag'}" in err, err
    assert mode == "single_process" or kids, "the node processes were not found"
    assert not [k for k in kids if _alive(k)], f"nodes left running: {kids}"
    n = _bag_readable(out)
    assert 0 < n < 36_200  # cut short, and what was recorded is there
    # the plant stopped first, so the recorder did not wait out its drain timeout for samples that
    # would never come (until session 16: "drain timeout after 5.0 s", a real-time plant running on)
    rec_log = (out / "logs" / "recorder.log").read_text() if mode == "processes" else err
    assert "drain timeout" not in rec_log, rec_log[-2000:]


def test_terminal_hangup_to_the_whole_group_still_stops_in_order(tmp_path: Path, ros_domain: int) -> None:
    """SIGHUP to sea_run's whole process group (a closed terminal): the nodes run in sessions of
    their own, so only sea_run gets it and stops them in order (review, session 5: every node
    used to die at once and the bag had no footer). The node processes are found (sea_run's children,
    each leading a session of its own) before the signal, and none is left running after it."""
    out = tmp_path / "run"
    p = subprocess.Popen([PY, "-m", "sea_control.bringup", SCENARIO, "--out", str(out)], cwd=REPO,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_recording(out, p)
    kids = _children(p.pid)
    try:
        assert kids, "the node processes were not found"   # else "no nodes left running" below holds for nothing
        assert [k for k in kids if os.getsid(k) != k] == [], "a node runs in sea_run's session: the SIGHUP reaches it"
    except AssertionError:
        p.terminate()   # sea_run stops its nodes in order
        p.communicate(timeout=120)
        raise
    os.killpg(p.pid, signal.SIGHUP)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signal.SIGHUP, err[-2000:]
    assert not [k for k in kids if _alive(k)], f"nodes left running: {kids}"
    assert 0 < _bag_readable(out) < 36_200


def test_recorder_stopped_mid_run_fails_the_run(tmp_path: Path, ros_domain: int) -> None:
    out = tmp_path / "run"
    p = _start(out)
    _wait_recording(out, p)
    rec = None
    for k in _children(p.pid):
        try:
            if "sea_control.nodes.recorder" in (Path("/proc") / str(k) / "cmdline").read_bytes().decode(errors="replace"):
                rec = k
        except OSError:
            pass
    assert rec is not None
    os.kill(rec, signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 6, err[-2000:]
    assert "recorder stopped before the end of the run (status 0): the bag is incomplete" in err
    assert 0 < _bag_readable(out) < 36_200
    # sea_analyze says so too, although the recorded samples are contiguous
    r = subprocess.run([PY, "-m", "sea_control.analysis.cli", str(out / "bag"), "--no-plots", "--out", str(tmp_path / "an")],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "INCOMPLETE RUN" in r.stdout and "of 36200 samples recorded" in r.stdout
    cov = json.loads((tmp_path / "an" / "summary.json").read_text())["coverage"]
    assert cov["complete"] is False and 0 < cov["samples_recorded"] < cov["samples_expected"] == 36_200


@pytest.mark.parametrize("sig, cmd, mapped", [
    (signal.SIGINT, ["plant_sim", "--ros-args", "--params-file", "config/osl_testbed.yaml"], "numpy"),
    (signal.SIGTERM, ["recorder", "--ros-args", "-p", "output:={out}"], "_yaml")])   # then it imports rclpy
def test_a_signal_during_the_imports_is_a_clean_stop(tmp_path: Path, ros_domain: int, sig: int, cmd: List[str],
                                                     mapped: str) -> None:
    """A signal in a node's first second (Python importing numpy, scipy, rclpy) gave a KeyboardInterrupt
    traceback, or for SIGTERM exit 143 with an empty log. Sent here once a C extension the node imports
    early is mapped into the process (the package's early handlers are in by then, the node's own not
    yet): exit 0, one line, nothing started (the recorder wrote no bag)."""
    import sys as _sys

    exe = str(Path(_sys.executable).parent / cmd[0])
    out = tmp_path / "bag"
    args = [a.format(out=out) for a in cmd[1:]]
    p = subprocess.Popen([exe, *args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))   # as from a terminal
    t_end = time.monotonic() + 30
    while time.monotonic() < t_end and p.poll() is None:
        try:
            if mapped in (Path("/proc") / str(p.pid) / "maps").read_text():
                break
        except OSError:
            pass
        time.sleep(0.002)
    p.send_signal(sig)
    text = p.communicate(timeout=60)[0]
    assert p.returncode == 0 and "Traceback" not in text, (p.returncode, text[-2000:])
    assert f"stopping ({signal.Signals(sig).name} during start-up)" in text, text[-2000:]
    assert not out.exists()
