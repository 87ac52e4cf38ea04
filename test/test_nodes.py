"""Real nodes on a real DDS: the live graph matches the contract, nodes start from
params files, bad files and values fail with clear messages, SIGINT/SIGTERM stop
cleanly (issue 4, secs. 1, 2, 9)."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Set, Tuple

import pytest

from conftest import PY, REPO

OSL = ["plant_sim", "gait_trajectory", "fsf_controller", "dob"]
RFSEA = ["plant_sim", "gait_trajectory", "state_estimator", "impedance_controller", "dob"]
IGNORED = {"/rosout", "/parameter_events", "/clock", "/diagnostics"}  # checked separately below


def _start(name: str, args: List[str]) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", f"sea_control.nodes.{name}", "--ros-args"] + args, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _resolved_params(scenario: str, tmp: Path) -> Path:
    from sea_control.bringup import resolve_run, write_params

    run, nodes = resolve_run(scenario, ["sea_run.duration_s=1000"], tmp)
    return write_params(nodes, tmp / "params.yaml")


def _graph(names: List[str], expect: Dict[str, Tuple[Set, Set]], timeout: float = 30.0) -> Dict[str, Tuple[Set, Set]]:
    """Live (publishers, subscriptions) with types of each node, polled until every
    expected endpoint is discovered (or ``timeout``), then 0.5 s more for extras."""
    import rclpy

    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("graph_probe")

    def query() -> Dict[str, Tuple[Set, Set]]:
        present = {n for n, _ in node.get_node_names_and_namespaces()}
        out = {}
        for n in names:
            if n not in present:
                continue
            pubs = {(t, ty) for t, tys in node.get_publisher_names_and_types_by_node(n, "/") for ty in tys}
            subs = {(t, ty) for t, tys in node.get_subscriber_names_and_types_by_node(n, "/") for ty in tys}
            out[n] = (pubs, subs)
        return out

    try:
        t_end = time.monotonic() + timeout
        live: Dict[str, Tuple[Set, Set]] = {}
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
            live = query()
            if all(n in live and expect[n][0] <= live[n][0] and expect[n][1] <= live[n][1] for n in names):
                time.sleep(0.5)
                return query()
        return live
    finally:
        node.destroy_node()
        rclpy.shutdown()


@pytest.mark.parametrize("model,scenario,names", [
    ("osl_testbed", "config/run_osl_frequency_response.yaml", OSL),
    ("rfsea_linkage", "config/run_rfsea_mass_estimation.yaml", RFSEA)], ids=["osl", "rfsea"])
def test_live_graph_matches_contract(tmp_path: Path, ros_domain: int, model: str, scenario: str, names: List[str]) -> None:
    from sea_control.contract import load_contract

    params = _resolved_params(scenario, tmp_path)
    # the plant waits for its graph before sample 0: keep it waiting (an unknown node is expected; since
    # session 18 that wait ends after lockstep.start_timeout_s without change, so a long one)
    keep = ["-p", "lockstep.expect_nodes:=[nobody]", "-p", "lockstep.start_timeout_s:=3600.0"]
    procs = {n: _start(n, ["--params-file", str(params)] + (keep if n == "plant_sim" else []))
             for n in names}
    c = load_contract()
    expect = {n: ({(t.name, t.type) for t in c.for_model(model) if t.publisher in (n, "*")},
                  {(t.name, t.type) for t in c.for_model(model) if n in t.subscribers}) for n in names}
    try:
        live = _graph(names, expect)
    finally:
        sigs = {}
        for i, (n, p) in enumerate(procs.items()):
            sigs[n] = signal.SIGTERM if i % 2 else signal.SIGINT
            p.send_signal(sigs[n])
        logs = {n: p.communicate(timeout=30)[0] for n, p in procs.items()}
    for n, p in procs.items():
        if p.returncode == 1 and "Timeout (0:00:10)!" in logs[n] and ("in _destroy" in logs[n] or "in shutdown" in logs[n]):
            # the Fast DDS teardown deadlock (test_teardown_watchdog.py), ended by the watchdog after the
            # node had stopped: an upstream bug, reported here, not this test's subject
            print(f"{n}: DDS teardown deadlock after the stop, ended by the teardown watchdog")
            continue
        assert p.returncode == 0, f"{n} did not stop cleanly on {sigs[n].name}: {logs[n][-2000:]}"
    assert set(live) == set(names), f"nodes missing from the graph: {sorted(set(names) - set(live))}"
    for n in names:
        pubs, subs = live[n]
        want_pub = {(t.name, t.type) for t in c.for_model(model) if t.publisher == n}
        want_sub = {(t.name, t.type) for t in c.for_model(model) if n in t.subscribers}
        assert {x for x in pubs if x[0] not in IGNORED} == {x for x in want_pub if x[0] not in IGNORED}, n
        assert {x for x in subs if x[0] not in IGNORED} == {x for x in want_sub if x[0] not in IGNORED}, n
        assert ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray") in pubs, n
        assert ("/parameter_events", "rcl_interfaces/msg/ParameterEvent") in pubs, n
        if n == "plant_sim":
            assert ("/clock", "rosgraph_msgs/msg/Clock") in pubs
        else:
            assert ("/clock", "rosgraph_msgs/msg/Clock") in subs, f"{n} must run on sim time"
        if ("/parameter_events", "rcl_interfaces/msg/ParameterEvent") in want_sub:
            assert ("/parameter_events", "rcl_interfaces/msg/ParameterEvent") in subs, n


BAD = [
    ("fsf_controller", ["-p", "K_k:=-5.0"], "fsf_controller.K_k = -5.0 is out of range"),
    ("fsf_controller", ["-p", "K_k:=stiff"], "fsf_controller: error: -p: fsf_controller.K_k = 'stiff' has the wrong type: expected a number"),
    ("fsf_controller", ["-p", "predictor.enable:=true", "-p", "predictor.env_model:=bandlimited"], "expected >= 4, e.g. 16"),
    ("dob", ["-p", "variant:=paper", "-p", "q_dc:=1.0", "-p", "f_q_hz:=60.0"], "predicted unstable"),
    ("dob", ["-p", "variant:=paper"], "q_dc = 0.95 with variant = paper: expected 1.0"),
    ("gait_trajectory", ["-p", "nominal.N:=0.5"], "nominal.N = 0.5 is out of range"),
    ("plant_sim", ["-p", "model:=osl"], "plant_sim.model = 'osl' is not allowed"),
    ("state_estimator", ["-p", "estimator:=kalman_rls"], "state_estimator.estimator = 'kalman_rls' is not allowed"),
    # an OSL params file for the force DOB: the reason says which model's table was used
    ("dob", ["--params-file", "config/osl_frequency_response.yaml", "-p", "model:=rfsea_linkage"],
     "dob.enabled is not a parameter of dob: expected one of"),
    ("dob", ["--params-file", "config/osl_frequency_response.yaml", "-p", "model:=rfsea_linkage"],
     "(the table of model 'rfsea_linkage': is the params file for another model?)"),
]


@pytest.mark.parametrize("name,args,reason", BAD, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD)])
def test_bad_value_fails_with_reason(ros_domain: int, name: str, args: List[str], reason: str) -> None:
    p = _start(name, args)
    out = p.communicate(timeout=30)[0]
    assert p.returncode == 2, out
    assert reason in out, out


#: One node-specific row of each node's --help: (name, default, units, range), as in docs/readme/ros_nodes.md and
#: the node's table (plant_sim's mismatch.b, gait_trajectory's walking-gait stride, the FSF stiffness, the Q cutoff, ...)
HELP_ROWS = {
    "plant_sim": ("mismatch.b", "0.05", "-", "[-0.5, 5]"),
    "gait_trajectory": ("stride_period_s", "1.2", "s", "[0.3, 10]"),
    "fsf_controller": ("K_k", "50.0", "N m/rad", "(0, 10000]"),
    "dob": ("f_q_hz", "120.0", "Hz", "[0.1, 220]"),
    "state_estimator": ("spring.hp_hz", "15.0", "Hz", "[0.01, 200]"),
    "impedance_controller": ("impedance.K_d", "150.0", "N m/rad", "(0, 100000]"),
}


@pytest.mark.parametrize("name", ["plant_sim", "gait_trajectory", "fsf_controller", "dob", "state_estimator", "impedance_controller"])
def test_help_lists_the_parameters_and_starts_nothing(name: str) -> None:
    """``<node> --help`` prints the usage and every parameter with default, units, range; exit 0, no node.

    Every parameter: each spec of the node's table (runner.offline_table of the node class, the table the
    node declares) has a row giving its name and repr(default). With its units and range, written out
    here: a common one (diagnostics_period_s) and a node-specific one (HELP_ROWS)."""
    import importlib
    import re

    from sea_control.nodes.base import SeaNode
    from sea_control.nodes.runner import offline_table

    r = subprocess.run([PY, "-m", f"sea_control.nodes.{name}", "--help"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: {name} [--help] [--ros-args") and "ready:" not in r.stdout + r.stderr
    rows = {ln.split()[0]: ln.split()[1] for ln in r.stdout.splitlines()[3:] if ln.startswith("  ")}
    mod = importlib.import_module(f"sea_control.nodes.{name}")
    cls = next(c for c in vars(mod).values() if isinstance(c, type) and issubclass(c, SeaNode) and c.NODE_NAME == name)
    specs = offline_table(cls).specs
    assert len(specs) > 8 and {sp.name: repr(sp.default).split()[0] for sp in specs} == rows, r.stdout
    for row in (("diagnostics_period_s", "1.0", "s", "[0.05, 60]"), HELP_ROWS[name]):
        pattern = r"^  " + r"\s+".join(re.escape(f) for f in row) + r"\s"
        assert re.search(pattern, r.stdout, re.M), (row, r.stdout)


def test_help_says_which_model_its_table_is_for_and_how_to_see_the_other() -> None:
    """plant_sim's (and dob's, gait_trajectory's) table depends on a read-only switch: ``--help`` printed
    the default model's alone, with nothing saying so (README walk-through, session 18). It says so now,
    and ``--help`` after ``--ros-args`` is help too (it was "bad ROS arguments")."""
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([PY, "-m", "sea_control.nodes.plant_sim", *args], cwd=REPO, capture_output=True, text=True, timeout=60)

    r = run("--help")
    assert r.returncode == 0 and "  arm_locked " not in r.stdout, r.stdout[-500:]
    assert ("(The parameters of model 'osl_testbed'. For 'rfsea_linkage': plant_sim --help --ros-args -p model:=rfsea_linkage)"
            in r.stdout), r.stdout[-500:]
    for args in (("--help", "--ros-args", "-p", "model:=rfsea_linkage"), ("--ros-args", "-p", "model:=rfsea_linkage", "--help")):
        r = run(*args)
        assert r.returncode == 0 and "  arm_locked " in r.stdout and "  driver.deadband_v " not in r.stdout, (args, r.stderr)
        assert "The parameters of model 'rfsea_linkage'" in r.stdout and "ready:" not in r.stdout + r.stderr


@pytest.mark.parametrize("name", ["plant_sim", "recorder"])
def test_help_into_a_closed_pipe_is_not_an_error(name: str) -> None:
    """``<node> --help | head -3``: the reader may close the pipe before the text is written; that is
    exit 0 without a traceback (it was a BrokenPipeError). Deterministic: the read end is closed first."""
    r_fd, w_fd = os.pipe()
    p = subprocess.Popen([PY, "-m", f"sea_control.nodes.{name}", "--help"], cwd=REPO, stdout=w_fd, stderr=subprocess.PIPE,
                         text=True)
    os.close(w_fd)
    os.close(r_fd)                       # nobody reads: the first write fails with EPIPE
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0 and "Traceback" not in err and "BrokenPipe" not in err, err


def test_bad_params_files(tmp_path: Path, ros_domain: int) -> None:
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("fsf_controller:\n  ros__parameters:\n    K_k: [1, 2\n")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("fsf_controller:\n  ros__parameters:\n    K_kk: 50.0\n")
    inconsistent = tmp_path / "friction.yaml"
    inconsistent.write_text("plant_sim:\n  ros__parameters:\n    friction.coulomb_nm: 0.5\n    friction.stiction_nm: 0.1\n")
    cases = [("fsf_controller", bad_yaml, f"params file {bad_yaml} is not valid YAML"),
             ("fsf_controller", unknown, "fsf_controller.K_kk is not a parameter of fsf_controller"),
             ("fsf_controller", tmp_path / "missing.yaml", "does not exist"),
             ("plant_sim", inconsistent, "expected stiction >= Coulomb")]
    procs = [(n, _start(n, ["--params-file", str(f)]), r) for n, f, r in cases]
    for n, p, r in procs:
        out = p.communicate(timeout=30)[0]
        assert p.returncode == 2 and r in out, (n, out)


def test_lockstep_timeout_names_the_silent_node(tmp_path: Path, ros_domain: int) -> None:
    """fsf_controller is not started: the plant stops (status 3) naming it. (The run is told it has
    plant_sim, gait_trajectory and dob only: with fsf_controller and the recorder expected, gait_trajectory
    and dob would hold their outputs for those nodes' subscriptions and be the silent ones.)"""
    params = _resolved_params("config/run_osl_frequency_response.yaml", tmp_path)
    run = ["plant_sim", "gait_trajectory", "dob"]
    others = {n: _start(n, ["--params-file", str(params), "-p", f"lockstep.expect_nodes:=[{','.join(m for m in run if m != n)}]"])
              for n in ("gait_trajectory", "dob")}
    plant = _start("plant_sim", ["--params-file", str(params), "-p", "lockstep.expect_nodes:=[gait_trajectory,dob]",
                                 "-p", "lockstep.timeout_s:=2.0"])
    try:
        out = plant.communicate(timeout=60)[0]
    finally:
        for p in others.values():
            p.send_signal(signal.SIGINT)
            p.communicate(timeout=15)
    assert plant.returncode == 3, out
    assert "silent node fsf_controller (no /osl/voltage_desired for sample 0)" in out, out


def test_plant_alone_names_every_missing_node(tmp_path: Path, ros_domain: int) -> None:
    """plant_sim started alone (README: "alone it stops after lockstep.timeout_s ... naming the silent
    node"): the first node of the chain is the culprit, the others are named as not running, and the
    summary line is strict JSON (no NaN; no fresh fraction of a run that stepped no sample)."""
    import json

    params = _resolved_params("config/run_osl_frequency_response.yaml", tmp_path)
    plant = _start("plant_sim", ["--params-file", str(params), "-p", "lockstep.expect_nodes:=['']",
                                 "-p", "lockstep.timeout_s:=1.0"])
    out = plant.communicate(timeout=60)[0]
    assert plant.returncode == 3, out
    assert ("silent node gait_trajectory (no /osl/reference for sample 0); "
            "not running either (no publisher): dob, fsf_controller") in out, out
    line = next(ln for ln in out.splitlines() if "summary: {" in ln)
    summ = json.loads(line.split("summary: ", 1)[1], parse_constant=lambda c: pytest.fail(f"{c} in {line}"))
    assert summ["samples"] == 0 and summ["fresh_fraction"] is None, summ


def test_diverging_simulation_ends_the_run_with_the_reason(ros_domain: int) -> None:
    """An in-range parameter the RFSEA substep cannot carry: plant_sim stops (status 3) saying why."""
    p = _start("plant_sim", ["-p", "model:=rfsea_linkage", "-p", "mode:=realtime", "-p", "n_steps:=3000",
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

    p = _start("plant_sim", ["-p", "mode:=realtime", "-p", "n_steps:=200", "-p", "watchdog.timeout_s:=0.005",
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
    proc = _start(name, args + ["-p", "diagnostics_period_s:=0.2"])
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


@pytest.mark.parametrize("estimator", ["lms", "nlms", "none"])
def test_state_estimator_takes_each_estimator(ros_domain: int, make_node: Callable[..., Any], estimator: str) -> None:
    """``state_estimator`` builds the mass estimator named by ``estimator``: LMSMassEstimator, plain
    for lms and normalised for nlms, FixedMass at ``impedance.m_ref`` for none (rls is the default of
    every graph test; the estimators' accuracy is in test_mass_estimation.py). Checked on the node
    built in process, and by its behaviour: the same excited samples move an lms/nlms estimate (the
    two differently) and leave none's at m_ref = 1.5 kg. The executable then comes up and stops cleanly."""
    import signal
    import time

    from sea_control.core.mass_estimation import LMSMassEstimator
    from sea_control.experiments.rfsea_loop import FixedMass
    from sea_control.nodes.state_estimator import StateEstimatorNode

    def run(e: str) -> Tuple[Any, float]:
        mass = make_node(StateEstimatorNode, "-p", f"estimator:={e}", "-p", "impedance.m_ref:=1.5").core["mass"]
        m0 = mass.m_hat
        for i in range(200):  # a static load with the arm moving slowly (excited, active)
            m = mass.update(0.3 + 0.001 * i, 0.5 * (-1) ** i, -9.81 * 0.2 * 2.0, True)
        return mass, m - m0

    mass, moved = run(estimator)
    if estimator == "none":
        assert type(mass) is FixedMass and mass.m_hat == 1.5 and moved == 0.0, (type(mass), mass.m_hat)
    else:
        assert type(mass) is LMSMassEstimator and mass.normalized == (estimator == "nlms"), type(mass)
        other = run("nlms" if estimator == "lms" else "lms")[1]
        assert moved != 0.0 and moved != other, (moved, other)

    p = _start("state_estimator", ["-p", f"estimator:={estimator}"])
    lines: List[str] = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < 30:
        line = p.stdout.readline()
        lines.append(line)
        if "ready: lockstep mode" in line or not line:
            break
    assert any("ready: lockstep mode" in ln for ln in lines), "".join(lines)
    p.send_signal(signal.SIGINT)
    out = p.communicate(timeout=30)[0]
    assert p.returncode == 0, "".join(lines) + out
