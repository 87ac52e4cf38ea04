"""Helpers for the bag/recorder/analysis tests: real rclpy-serialised messages, real bags.

Imported by test_bagio*.py, test_recorder*.py, test_analysis*.py, test_replay*.py.
ROS domains 150-199 are this area's (other areas use 100-140). The bags of the shortened runs the
test_analysis_*.py modules share are conftest.py's fixtures ``fr_bag`` and ``rf_bag`` (:func:`sea_run_bag`).
"""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path
from typing import Dict, Iterable, List, Sequence

from sea_control.bagio import BagReader, BagWriter

_DOMAINS = itertools.count(150 + (os.getpid() % 10) * 5)


def ros_env(domain: int | None = None) -> Dict[str, str]:
    """Environment for a ROS subprocess on its own domain (150-199), localhost discovery only."""
    env = dict(os.environ)
    d = next(_DOMAINS) if domain is None else domain
    env["ROS_DOMAIN_ID"] = str(150 + (d - 150) % 50)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def joint_state_bytes(stamp_ns: int, names: Sequence[str], position=(), velocity=(), effort=(), frame_id: str = "") -> bytes:
    """A sensor_msgs/msg/JointState serialised by rclpy (the bytes a raw subscription delivers)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(stamp_ns), 10**9)
    m.header.frame_id = frame_id
    m.name = list(names)
    m.position = [float(v) for v in position]
    m.velocity = [float(v) for v in velocity]
    m.effort = [float(v) for v in effort]
    return serialize_message(m)


def write_signal_bag(path: Path, topics: Dict[str, Dict[str, List[List[float]]]], dt_ns: int,
                     names: Dict[str, Sequence[str]], params: Dict[str, dict] | None = None,
                     chunk_size: int = 64 * 1024, skip: Dict[str, Iterable[int]] | None = None) -> Path:
    """Write a bag with the real writer: ``topics[name][field][k]`` is the row of sample k.

    ``skip[name]`` lists sample indices not written (to simulate drops).
    """
    w = BagWriter(path, chunk_size=chunk_size).open()
    try:
        cids = {t: w.add_topic(t, "sensor_msgs/msg/JointState", {"depth": 100}) for t in topics}
        for node, p in (params or {}).items():
            w.record_parameters(node, p)
        n = max(len(next(iter(f.values()))) for f in topics.values())
        skip = {t: set(s) for t, s in (skip or {}).items()}
        seq = {t: 0 for t in topics}
        for k in range(n):
            for t, fields in topics.items():
                seq[t] += 1
                if k in skip.get(t, ()):
                    continue
                data = joint_state_bytes(k * dt_ns, names[t], fields.get("position", [[]] * n)[k],
                                         fields.get("velocity", [[]] * n)[k], fields.get("effort", [[]] * n)[k])
                w.write(cids[t], data, 10**18 + k * dt_ns, sequence=seq[t])
    finally:
        w.close()
    return path


def _publish_main(argv: List[str]) -> int:
    """``python test/conftest_bags.py publish TOPIC[,TOPIC..] N RATE_HZ [DEPTH]``: paced JointState publisher.

    Waits until every topic has a subscriber, publishes N messages per topic at
    RATE_HZ (header.stamp = wall time of publication, position = [k]), waits
    for acknowledgements, prints ``published N`` and exits.
    """
    import time

    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    topics, n, rate = argv[0].split(","), int(argv[1]), float(argv[2])
    depth = int(argv[3]) if len(argv) > 3 else 100
    rclpy.init()
    node = Node("test_publisher")
    qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, t, qos) for t in topics]
    t0 = time.monotonic()
    while any(p.get_subscription_count() == 0 for p in pubs):
        rclpy.spin_once(node, timeout_sec=0.01)
        if time.monotonic() - t0 > 20:
            print("no subscriber", flush=True)
            return 1
    time.sleep(0.3)
    print("start", flush=True)
    period = 1.0 / rate
    t_next = time.monotonic()
    for k in range(n):
        for p in pubs:
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
            m.name = ["knee_motor"]
            m.position = [float(k)]
            p.publish(m)
        t_next += period
        dt = t_next - time.monotonic()
        if dt > 0:
            time.sleep(dt)
    for p in pubs:
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
    print(f"published {n}", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["publish"]:
        sys.exit(_publish_main(sys.argv[2:]))


_RUNS: Dict[tuple, Path] = {}


def sea_run_bag(scenario: str, sets: Sequence[str], root: Path) -> Path:
    """Bag of a real ``sea_run`` (separate processes, lockstep), run once per (scenario, sets) per session."""
    key = (scenario, tuple(sets))
    if key not in _RUNS or not _RUNS[key].exists():
        out = root / f"run{len(_RUNS)}"
        cmd = [sys.executable, "-m", "sea_control.bringup", scenario, "--out", str(out)]
        for s in sets:
            cmd += ["--set", s]
        repo = Path(__file__).resolve().parents[1]
        r = subprocess.run(cmd, cwd=repo, capture_output=True, text=True, timeout=300, env=ros_env())
        assert r.returncode == 0, r.stderr[-3000:]
        _RUNS[key] = Path(r.stdout.strip().splitlines()[-1])
    return _RUNS[key]


#: the shortened RFSEA run shared by test_analysis_*.py and test_replay (a load change included)
SHORT_RF = ["experiment.loads_increasing=[2.5,5.0]", "experiment.initial_move_s=2.0", "experiment.period_s=1.0",
            "experiment.cycles_per_load=1", "experiment.calibration=false"]

#: the shortened OSL frequency-response run of test_analysis_frequency_response.py (conftest.py's ``fr_bag``)
SHORT_FR = ["experiment.f_hi_hz=6.0", "experiment.per_decade=1", "experiment.repetitions=1",
            "experiment.cycles=3.0", "experiment.min_wavelet_s=0.0", "experiment.pause_s=0.3"]
#: a bag's metrics against the offline run's: the same computation on the same samples
RTOL = 1e-9


def analyze(*args: str) -> subprocess.CompletedProcess:
    """``sea_analyze *args`` (``python -m sea_control.analysis.cli``) from the repository, 300 s at most."""
    repo = Path(__file__).resolve().parents[1]
    return subprocess.run([sys.executable, "-m", "sea_control.analysis.cli", *args], cwd=repo, capture_output=True,
                          text=True, timeout=300)


def rewrite_bag(src: Path, dst: Path, drop=(), retype=None, keep=None, mangle=None, params=None, append=()) -> Path:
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
