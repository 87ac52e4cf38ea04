"""A lockstep run loses no message at its start or its end (real nodes, real DDS).

Both ends lost messages in ``test_equivalence.py``'s separate-process runs, about one run
in three: the bag lacked the first 200-1242 ``/osl/voltage_desired`` messages (the FSF's
publisher had not yet matched the recorder's subscription when it published sample 0; a
volatile reliable writer sends a reader only what it writes after the match), or the last
1-157 ``/osl/measurement`` messages (the plant's process ended with them not yet
acknowledged by the recorder, and they died with its writer). These tests provoke each
case on purpose, so that they fail every time on the code before the fix. Session 7 added
two more: an extra subscriber matched first must not open a node's start gate, and every
sample-driven node, stopped as ``ros2 launch`` stops it, keeps its unacknowledged outputs
until its subscribers have them.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Dict, List

import pytest

from conftest import PY, REPO, wait_for_line


def _start(name: str, args: List[str]) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", f"sea_control.nodes.{name}", "--ros-args"] + args, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


_OTHER_TYPE = """
import os, rclpy
from std_msgs.msg import String
rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
node = rclpy.create_node("other_type_echo")
node.create_subscription(String, "/osl/motor_command", lambda m: None, 10)
print("ready", flush=True)
rclpy.spin(node)
"""


@pytest.mark.parametrize("extra_subscriber", ["", "compatible", "incompatible", "other-type"],
                         ids=["alone", "with-topic-echo", "with-incompatible-echo", "with-other-type"])
def test_first_output_waits_until_its_subscriber_has_matched(ros_domain: int, extra_subscriber: str):
    """dob computes sample 0 before its expected subscriber (plant_sim) subscribes to its output:
    the command is held, and a subscription that matches 1 s later still receives it (before the
    fix it was never sent to it). ``with-topic-echo``: another node (as ``ros2 topic echo`` would)
    subscribes before sample 0, and that match must not open the gate (it did until session 7:
    the gate counted matches, not whose). ``with-incompatible-echo``: its subscription asks for
    transient-local durability, which dob's volatile writer cannot offer, and ``with-other-type``
    subscribes with another message type: neither ever matches, and neither may hold the gate
    (without the QoS and type filters they would, for the gate's 5 s grace)."""
    import rclpy
    from sensor_msgs.msg import JointState

    from sea_control.contract import load_contract, qos_profile
    from sea_control.nodes.sampling import codec

    c = load_contract()
    qos = qos_profile("/osl/motor_command")
    proc = _start("dob", ["-p", "lockstep.expect_nodes:=[plant_sim]"])  # plant_sim subscribes to /osl/motor_command
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("plant_sim")
    echo = rclpy.create_node("topic_echo")
    got: List[int] = []
    echoed: List[int] = []
    other = None
    if extra_subscriber == "other-type":  # in its own process: one participant takes one type per topic
        other = subprocess.Popen([PY, "-c", _OTHER_TYPE], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wait_for_line(other, "ready", 60.0)
    elif extra_subscriber:
        from rclpy.qos import DurabilityPolicy, QoSProfile

        eq = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL) if extra_subscriber == "incompatible" else qos
        echo.create_subscription(JointState, "/osl/motor_command", lambda m: echoed.append(m.header.stamp.nanosec), eq)

    def spin(until, timeout: float) -> None:
        t_end = time.monotonic() + timeout
        while not until() and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
            rclpy.spin_once(echo, timeout_sec=0.0)

    try:
        ins = {"/osl/measurement": {"phi_a": 0.0, "phi_j": 0.0, "phi_a_dot": 0.0, "phi_j_dot": 0.0},
               "/osl/voltage_desired": {"V_des": 1.0}}
        pubs = {t: node.create_publisher(JointState, t, qos_profile(t)) for t in ins}
        spin(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 30)
        if extra_subscriber:  # dob's publisher is known to the graph before it computes sample 0
            spin(lambda: echo.count_publishers("/osl/motor_command") >= 1, 30)
            time.sleep(0.5)
        for t, vals in ins.items():
            pubs[t].publish(codec(c.topic(t)).encode(vals, 0))
        time.sleep(1.0)  # dob has computed sample 0 by now, with its expected subscriber absent
        node.create_subscription(JointState, "/osl/motor_command", lambda m: got.append(m.header.stamp.nanosec), qos)
        spin(lambda: bool(got) and (bool(echoed) or extra_subscriber != "compatible"), 10)
    finally:
        echo.destroy_node()
        node.destroy_node()
        rclpy.shutdown()
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=15)[0]
        if other is not None:
            other.kill()
            other.communicate()
    assert proc.returncode == 0, out[-2000:]
    assert got == [0], (got, out[-2000:])
    assert echoed == ([0] if extra_subscriber == "compatible" else []), (echoed, out[-2000:])
    held = re.search(r"first sample\(s\) held ([0-9.]+) s", out)
    assert held, out[-2000:]
    assert float(held.group(1)) < 4.0 and "opening the start gate" not in out, out[-2000:]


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
            wait_for_line(plant, "lockstep run complete", 60.0, lines)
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


# The subscriber takes its backlog in batches (raw bytes, the queue drained per wake-up, one executor):
# rclpy.spin_once(node) per message (it adds and removes the node each call) took 3000 messages in
# more than SHUTDOWN_ACK_S on a slow host (session 15 CI: 2162 received), which is the test's own
# speed, not what it checks.
_SUBSCRIBER = """
import os, signal, sys, rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from sea_control.contract import qos_profile
from sea_control.nodes.cdr import stamp_of
rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
node = rclpy.create_node("plant_sim")
got = set()
def cb(data):
    got.add(stamp_of(data))
    while True:
        with sub.handle:
            more = sub.handle.take_message(sub.msg_type, sub.raw)
        if more is None:
            return
        got.add(stamp_of(more[0]))
sub = node.create_subscription(JointState, "/osl/motor_command", cb, qos_profile("/osl/motor_command"), raw=True)
ex = SingleThreadedExecutor()
ex.add_node(node)
stop = []
signal.signal(signal.SIGINT, lambda *a: stop.append(1))
print("ready", flush=True)
while not stop:
    ex.spin_once(timeout_sec=0.05)
print("received", len(got), flush=True)
"""


def test_outputs_outlive_a_stopped_node_until_acknowledged(ros_domain: int):
    """dob publishes 3000 commands while their subscriber is stopped (SIGSTOP), so that they cannot all
    reach it, and dob itself is stopped (SIGINT) at once, as ``ros2 launch`` stops every node together.
    dob's shutdown waits (SHUTDOWN_ACK_S at most) until the subscriber, resumed 0.3 s later, has
    acknowledged them: it receives all 3000. Before session 7 dob exited at once and they died with
    its writer."""
    import rclpy
    from sensor_msgs.msg import JointState

    from sea_control.contract import load_contract, qos_profile, sample_stamp_ns
    from sea_control.nodes.sampling import codec

    n = 3000
    c = load_contract()
    sub = subprocess.Popen([PY, "-c", _SUBSCRIBER], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    dob = _start("dob", ["-p", "lockstep.expect_nodes:=[plant_sim]"])
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    feeder = rclpy.create_node("feeder")
    lines: List[str] = []
    try:
        wait_for_line(sub, "ready", 60.0, lines)
        ins = {"/osl/measurement": {"phi_a": 0.0, "phi_j": 0.0, "phi_a_dot": 0.0, "phi_j_dot": 0.0},
               "/osl/voltage_desired": {"V_des": 1.0}}
        pubs = {t: feeder.create_publisher(JointState, t, qos_profile(t)) for t in ins}
        seen = set()
        feeder.create_subscription(JointState, "/osl/motor_command", lambda m: seen.add(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec),
                                   qos_profile("/osl/motor_command"))
        t_end = time.monotonic() + 30
        while (any(p.get_subscription_count() < 1 for p in pubs.values())
               or feeder.count_publishers("/osl/motor_command") < 1) and time.monotonic() < t_end:
            rclpy.spin_once(feeder, timeout_sec=0.1)
        time.sleep(1.0)                      # dob's publisher has matched plant_sim's subscription
        os.kill(sub.pid, signal.SIGSTOP)
        try:
            codecs = {t: codec(c.topic(t)) for t in ins}
            for k in range(n):
                for t, vals in ins.items():
                    pubs[t].publish(codecs[t].encode(vals, sample_stamp_ns(k, 1.0 / 450)))
            t_end = time.monotonic() + 60    # until dob has published them all (the feeder sees them)
            while len(seen) < n and time.monotonic() < t_end:
                rclpy.spin_once(feeder, timeout_sec=0.05)
            assert len(seen) == n, f"dob published {len(seen)} of {n}"
            dob.send_signal(signal.SIGINT)
            time.sleep(0.3)
        finally:
            os.kill(sub.pid, signal.SIGCONT)
        dob_out = dob.communicate(timeout=30)[0]
        time.sleep(1.0)
        sub.send_signal(signal.SIGINT)
        sub_out = "".join(lines) + sub.communicate(timeout=30)[0]
    finally:
        feeder.destroy_node()
        rclpy.shutdown()
        for p in (dob, sub):
            if p.poll() is None:
                p.kill()
                p.communicate()
    assert dob.returncode == 0, dob_out[-2000:]
    assert f"received {n}" in sub_out, (sub_out[-1000:], dob_out[-2000:])


def test_gate_counts_only_the_subscriptions_that_can_match(ros_domain: int):
    """SubscriberGate.can_match on a real graph: of a JointState publisher's listed subscriptions on
    its topic, a compatible one counts; one asking for transient-local durability (the writer is
    volatile) and one of another message type do not. Taking the QoS from ``Publisher.qos_profile``
    instead of the graph counted none at all (an unset deadline is 0 ns there, which
    ``qos_check_compatible`` calls an error against the subscription's infinite one)."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState

    from sea_control.contract import qos_profile
    from sea_control.nodes.base import wall
    from sea_control.nodes.match_gate import SubscriberGate

    topic, qos = "/osl/motor_command", qos_profile("/osl/motor_command")
    other = subprocess.Popen([PY, "-c", _OTHER_TYPE], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    nodes = [rclpy.create_node(n) for n in ("dob", "topic_echo", "late_joiner", "plant_sim")]
    try:
        wait_for_line(other, "ready", 60.0)
        pub_node, echo, late, expected = nodes
        pub = pub_node.create_publisher(JointState, topic, qos)
        echo.create_subscription(JointState, topic, lambda m: None, qos)
        late.create_subscription(JointState, topic, lambda m: None, QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        gate = SubscriberGate(pub_node, pub, topic, ["plant_sim"], "sensor_msgs/msg/JointState", extra_grace_s=60.0)

        def settle(names: List[str], n_matched: int) -> list:
            """Until the graph lists exactly ``names`` (node names known) and ``n_matched`` have matched."""
            t_end = time.monotonic() + 30
            while time.monotonic() < t_end:
                for n in nodes:
                    rclpy.spin_once(n, timeout_sec=0.01)
                info = pub_node.get_subscriptions_info_by_topic(topic)
                if sorted(e.node_name for e in info) == names and pub.get_subscription_count() >= n_matched:
                    return info
            raise AssertionError(f"graph: {[(e.node_name, e.topic_type) for e in info]}, matched {pub.get_subscription_count()}")

        info = settle(["late_joiner", "other_type_echo", "topic_echo"], 1)
        assert gate.can_match(info) == 1
        assert not gate.open(wall())                 # plant_sim is not listed, whatever the count
        expected.create_subscription(JointState, topic, lambda m: None, qos)
        info = settle(["late_joiner", "other_type_echo", "plant_sim", "topic_echo"], 2)
        assert gate.can_match(info) == 2
        assert gate.open(wall())
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.shutdown()
        other.kill()
        other.communicate()


def test_a_node_stopped_with_held_outputs_says_so(ros_domain: int):
    """dob computes sample 0, but its expected subscriber (plant_sim) never comes, so the start gate
    never opens: stopped, dob names the sample it never published and the gate that held it."""
    import rclpy
    from sensor_msgs.msg import JointState

    from sea_control.contract import load_contract, qos_profile
    from sea_control.nodes.sampling import codec

    c = load_contract()
    proc = _start("dob", ["-p", "lockstep.expect_nodes:=[plant_sim]"])
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    feeder = rclpy.create_node("feeder")
    try:
        ins = {"/osl/measurement": {"phi_a": 0.0, "phi_j": 0.0, "phi_a_dot": 0.0, "phi_j_dot": 0.0},
               "/osl/voltage_desired": {"V_des": 1.0}}
        pubs = {t: feeder.create_publisher(JointState, t, qos_profile(t)) for t in ins}
        t_end = time.monotonic() + 30
        while any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < t_end:
            rclpy.spin_once(feeder, timeout_sec=0.1)
        for t, vals in ins.items():
            pubs[t].publish(codec(c.topic(t)).encode(vals, 0))
        time.sleep(1.0)
    finally:
        feeder.destroy_node()
        rclpy.shutdown()
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=15)[0]
    assert proc.returncode == 0, out[-2000:]
    assert "stopped with 1 computed sample(s) never published" in out and "expected plant_sim" in out, out[-2000:]
