"""Faults of running nodes (real nodes, real DDS): a diverging simulation ends the run with the reason;
in real time without a controller every step is a watchdog step with the safe command; a sample the
state estimator cannot compute, or a NaN input of the dob, is a counted fault and not computed, not a
crash.
"""
from __future__ import annotations

import os
import signal
import time
from typing import Any, Callable, Dict, List, Tuple

import pytest

from conftest import start_node


def test_diverging_simulation_ends_the_run_with_the_reason(ros_domain: int) -> None:
    """An in-range parameter the RFSEA substep cannot carry: plant_sim stops (status 3) saying why."""
    p = start_node("plant_sim", ["-p", "model:=rfsea_linkage", "-p", "mode:=realtime", "-p", "n_steps:=3000",
                             "-p", "nominal.B_m:=1.0", "-p", "theta_0:=0.3", "-p", "load.masses:=[5.0]",
                             "-p", "watchdog.timeout_s:=0.005"])
    out = p.communicate(timeout=60)[0]
    assert p.returncode == 3, out
    assert "the simulation diverged at t =" in out and "raise plant_sim.substeps" in out, out


@pytest.mark.parametrize("action", ["zero_voltage", "damping"])
def test_realtime_watchdog_without_controller(ros_domain: int, make_node: Callable[..., Any], action: str) -> None:
    """Real time, no controller: every step after the first is a watchdog step (``action``), run ends;
    the stale_input fault (k > 0 only: 199 of 200 steps) is logged naming the action.

    The action itself is observed in process on a moving plant: a PlantSim node (real-time mode, its
    timer not spun) whose plant was spun up by 40 steps at 6 V, ticked by hand with no command ever
    received. Each watchdog step must step the plant with ``safe_command(action)``: V_a = 0 for
    zero_voltage, -gain * phi_a_dot(y_k) for damping (gain 0.5 V s/rad here). A twin OSLAdapter built
    from the node's values and stepped with that voltage must match the node's plant exactly; the
    two actions give different voltages here (|phi_a_dot| > 0.1 rad/s), so one in place of the other fails."""
    import json
    import re

    from sea_control.nodes.plant_sim import PlantSim
    from sea_control.nodes.plants import OSLAdapter

    gain = 0.5
    node = make_node(PlantSim, "-p", "mode:=realtime", "-p", "watchdog.timeout_s:=0.005", "-p", f"watchdog.action:={action}",
                     "-p", f"watchdog.damping_v_s_per_rad:={gain}")
    twin = OSLAdapter(node.values)
    for _ in range(40):
        for a in (node.plant, twin):
            a.step({"V_a": 6.0, "theta_j_cmd": 0.0})
    node._realtime_tick()  # no lockstep.expect_nodes: publishes y_0 and starts
    assert node.started and node.k == 0
    for k in range(20):
        y = dict(node.y)
        assert abs(y["phi_a_dot"]) > 0.1, y
        twin.step({"V_a": 0.0 if action == "zero_voltage" else -gain * y["phi_a_dot"], "theta_j_cmd": 0.0})
        node._realtime_tick()
        assert node.plant.measure() == twin.measure(), (k, node.plant.measure(), twin.measure())
    assert node.k == 20 and node.watchdog_steps == 20

    p = start_node("plant_sim", ["-p", "mode:=realtime", "-p", "n_steps:=200", "-p", "watchdog.timeout_s:=0.005",
                             "-p", f"watchdog.action:={action}"])
    out = p.communicate(timeout=60)[0]
    assert p.returncode == 0, out
    s = json.loads(re.search(r"summary: (\{.*\})", out).group(1))
    assert s["samples"] == 200 and s["fresh_fraction"] == 0.0
    assert s["watchdog_steps"] == 200 and s["faults"]["stale_input"] == 199, s
    assert f"stale_input: command older than 0.005 s: watchdog {action}" in out, out


def _probe(name: str, args: List[str], inputs: List[str], output: str, samples: List[Tuple[int, Dict[str, Dict[str, float]]]],
           fault: str) -> Tuple[Dict[str, str], List[int], str, int]:
    """Start node ``name``, feed it ``samples`` (per sample: topic -> values; stamps 0, 1, ... x its
    T_s), and spin until it published something and its /diagnostics show ``fault`` (10 s at most).
    Returns (its last diagnostics values, the stamps [ns] of its ``output`` messages, its output, status)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from sea_control.contract import load_contract, qos_profile
    from sea_control.nodes.sampling import codec

    c = load_contract()
    proc = start_node(name, args + ["-p", "diagnostics_period_s:=0.2"])
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node(f"{name}_probe")
    outs, diags, seen = [], [], {}
    try:
        ts = {t: c.topic(t) for t in inputs}
        pubs = {t: node.create_publisher(JointState, t, qos_profile(top)) for t, top in ts.items()}
        node.create_subscription(JointState, output, lambda m: outs.append(m), qos_profile(c.topic(output)))
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.append(m), qos_profile("/diagnostics"))
        t_end = time.monotonic() + 30
        while any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
        time.sleep(0.5)
        for stamp, sample in samples:
            for t, vals in sample.items():
                pubs[t].publish(codec(ts[t]).encode(vals, stamp))
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end and not (outs and seen.get(f"fault.{fault}", "0") != "0"):
            rclpy.spin_once(node, timeout_sec=0.1)
            for a in diags:
                for st in a.status:
                    if st.name == name:
                        seen = {kv.key: kv.value for kv in st.values}
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=15)[0]
    return seen, [m.header.stamp.nanosec for m in outs], out, proc.returncode


def test_refused_sample_is_a_compute_error_not_a_crash(ros_domain: int) -> None:
    """A finite measurement the linkage cannot close (theta_m far beyond the stroke): the state
    estimator counts a compute_error, publishes nothing for it, keeps its state, and computes the
    next sample it is given (here fed directly; in a lockstep graph the plant would wait for the
    missing output and end the run at lockstep.timeout_s, naming this node)."""
    ref = {"theta_r": 0.0, "theta_r_dot": 0.0, "theta_r_ddot": 0.0, "estimation_window": 0.0, "impedance_window": 0.0}
    meas = lambda theta_m: {"theta_m": theta_m, "x_s": 0.0, "tau_m": 0.0, "F_s": 0.0}  # noqa: E731
    samples = [(0, {"/rfsea/measurement": meas(5.0e4), "/rfsea/reference": ref}),  # 5e4 rad: ~5 m of actuator travel
               (1_000_000, {"/rfsea/measurement": meas(0.0), "/rfsea/reference": ref})]
    seen, stamps, out, status = _probe("state_estimator", ["--params-file", "config/rfsea_mass_estimation.yaml"],
                                       ["/rfsea/measurement", "/rfsea/reference"], "/rfsea/state_estimate", samples,
                                       "compute_error")
    assert status == 0 and "Traceback" not in out, out[-2000:]
    assert seen.get("fault.compute_error") == "1", (seen, out[-1500:])
    assert stamps == [1_000_000]  # sample 0 refused, sample 1 computed
    assert "cannot close the linkage" in out


def test_non_finite_input_is_a_fault_and_not_computed(ros_domain: int) -> None:
    """A NaN in the measurement: the dob does not compute that sample, counts the fault in /diagnostics."""
    meas = lambda phi_a: {"phi_a": phi_a, "phi_j": 0.0, "phi_a_dot": 0.0, "phi_j_dot": 0.0}  # noqa: E731
    samples = [(0, {"/osl/measurement": meas(float("nan")), "/osl/voltage_desired": {"V_des": 1.0}}),
               (2222222, {"/osl/measurement": meas(0.0), "/osl/voltage_desired": {"V_des": 1.0}})]
    seen, stamps, out, _ = _probe("dob", [], ["/osl/measurement", "/osl/voltage_desired"], "/osl/motor_command", samples,
                                  "non_finite_input")
    assert seen.get("fault.non_finite_input") == "1", (seen, out[-1500:])
    assert stamps == [2222222], stamps          # sample 0 (NaN) not computed, sample 1 computed
    assert "non_finite_input" in out


def test_watchdog_commands() -> None:
    """The watchdog's safe commands: OSL zero voltage, or damping V_a = -gain * phi_a_dot
    (the environment motor, the test rig, keeps its last command); RFSEA zero torque for both."""
    from sea_control.nodes.plants import OSLAdapter, RFSEAAdapter

    y = {"phi_a_dot": 2.0}
    osl = OSLAdapter.safe_command
    assert osl(None, "zero_voltage", y, 0.5, {"theta_j_cmd": 0.1}) == {"V_a": 0.0, "theta_j_cmd": 0.1}
    assert osl(None, "damping", y, 0.5, {"theta_j_cmd": 0.1}) == {"V_a": -1.0, "theta_j_cmd": 0.1}
    assert osl(None, "damping", y, 0.5, {}) == {"V_a": -1.0, "theta_j_cmd": 0.0}
    for a in ("zero_voltage", "damping"):
        assert RFSEAAdapter.safe_command(None, a, {}, 0.5, {}) == {"tau_m_cmd": 0.0}
