"""A lockstep run loses no message at its end (real nodes, real DDS).

In ``test_equivalence.py``'s separate-process runs, about one run in three to four, the bag
lacked the last 1-157 ``/osl/measurement`` messages: the plant's process ended with them not
yet acknowledged by the recorder, and they died with its writer. The test provokes the case
on purpose, so that it fails every time on the code before the fix.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Dict, List

from conftest import PY, REPO


def _start(name: str, args: List[str]) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", f"sea_control.nodes.{name}", "--ros-args"] + args, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_for_line(p: subprocess.Popen, text: str, lines: List[str], timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        line = p.stdout.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return
    raise AssertionError(f"no {text!r} in the output: {''.join(lines)[-3000:]}")


class _ClockProbe:
    """A best-effort ``/clock`` reader (it holds no writer back), started before the graph."""

    def __init__(self) -> None:
        import rclpy
        from rosgraph_msgs.msg import Clock

        from sea_control.contract import qos_profile

        rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
        self.node = rclpy.create_node("clock_probe")
        self.seen = -1
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos_profile("/clock"))

    def _on_clock(self, m: object) -> None:
        self.seen = max(self.seen, m.clock.sec * 10**9 + m.clock.nanosec)

    def wait_for(self, stamp_ns: int, timeout: float = 60.0) -> None:
        """Until /clock reaches ``stamp_ns``: once the plant has stepped, every node has published
        sample 0, so every output has matched its subscribers (the recorder's among them)."""
        import rclpy

        t_end = time.monotonic() + timeout
        while self.seen < stamp_ns and time.monotonic() < t_end:
            rclpy.spin_once(self.node, timeout_sec=0.01)
        assert self.seen >= stamp_ns, f"/clock at {self.seen} ns after {timeout} s"

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown()


def test_measurements_outlive_the_plant_until_the_recorder_has_them(tmp_path: Path, ros_domain: int):
    """The recorder is stopped (SIGSTOP) from the plant's first step to 1 s after the end of the
    lockstep run, so that it can take nothing meanwhile: the plant keeps its process, and the
    samples the recorder has not acknowledged, until it has; the bag holds every sample of
    every per-sample topic (before the fix it lacked all measurements the recorder had not
    taken when it was stopped)."""
    from sea_control.bringup import resolve_run, write_params
    from sea_control.contract import load_contract, read_signals, sample_index, sample_stamp_ns

    run, nodes = resolve_run("config/run_osl_frequency_response.yaml", ["sea_run.duration_s=2.0"], tmp_path)
    params = write_params(nodes, tmp_path / "params.yaml")
    n, T_s = int(nodes["plant_sim"]["n_steps"]), float(nodes["plant_sim"]["nominal.T_s"])
    probe = _ClockProbe()
    procs: Dict[str, subprocess.Popen] = {}
    for name in ("recorder", "gait_trajectory", "fsf_controller", "dob"):
        procs[name] = _start(name, ["--params-file", str(params)] + (["-p", "drain.timeout_s:=30.0"] if name == "recorder" else []))
    plant = _start("plant_sim", ["--params-file", str(params)])
    lines: List[str] = []
    rec = procs["recorder"]
    try:
        probe.wait_for(sample_stamp_ns(1, T_s))
        os.kill(rec.pid, signal.SIGSTOP)
        try:
            _wait_for_line(plant, "lockstep run complete", lines)
            time.sleep(1.0)
        finally:
            os.kill(rec.pid, signal.SIGCONT)
        out = "".join(lines) + plant.communicate(timeout=60)[0]
        assert plant.returncode == 0, out[-3000:]
        rec.send_signal(signal.SIGINT)
        rec_out = rec.communicate(timeout=60)[0]
        assert rec.returncode == 0 and "drain timeout" not in rec_out, rec_out[-3000:]
    finally:
        probe.close()
        for p in [plant] + list(procs.values()):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.communicate(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()
    topics = [t.name for t in load_contract().for_model("osl_testbed") if t.per_sample]
    s = read_signals(Path(nodes["recorder"]["output"]), topics)
    have = {t: sorted(sample_index(x, T_s) for x in s[t]["stamp_ns"]) for t in topics}
    assert {t: len(v) for t, v in have.items()} == {t: n for t in topics}, (out[-1500:], rec_out[-1500:])
    assert all(v == list(range(n)) for v in have.values())
