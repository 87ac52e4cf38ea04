"""sea_run end to end: a runtime parameter change through the parameter services
takes effect at the next sample and is in the bag (and in sea_analyze's
parameter_changes); a rejected one keeps the run going (issue 4, secs. 1, 4, 9)."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import PY, REPO


def _call(node, srv_type, name, req, timeout=10.0):
    import rclpy

    cli = node.create_client(srv_type, name)
    assert cli.wait_for_service(timeout_sec=timeout), f"{name} not available"
    fut = cli.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    assert fut.done(), f"{name}: no answer"
    return fut.result()


def _stop_dob(dob: subprocess.Popen, node, fsf) -> str:
    """Destroy the test's nodes, shut rclpy down, stop the dob process with SIGINT; its output (status 0 asserted)."""
    import rclpy

    if fsf is not None:
        fsf.destroy_node()
    node.destroy_node()
    rclpy.shutdown()
    dob.send_signal(signal.SIGINT)
    out = dob.communicate(timeout=30)[0]
    assert dob.returncode == 0, out
    return out


def test_runtime_parameter_change_and_rejection(tmp_path: Path, ros_domain: int):
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    from sea_control.bagio import BagReader
    from sea_control.contract import read_signals

    out = tmp_path / "run"
    proc = subprocess.Popen([PY, "-m", "sea_control.bringup", "config/run_osl_frequency_response.yaml", "--out", str(out),
                             "--set", "sea_run.duration_s=8.0",  # the first wavelet (0.5 Hz) ends within the 8 s: sea_analyze
                             "--set", "experiment.cycles=3.0", "--set", "experiment.min_wavelet_s=0.0",  # reads the bag
                             "--set", "experiment.pause_s=0.3",
                             # /diagnostics every 0.1 s of wall time: a dob publishes its counts after the rejections
                             # below even where the lockstep run ends within its default 1 s period (a fast host)
                             "--set", "dob.diagnostics_period_s=0.1"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("param_client")
    try:
        ticks = []
        from sea_control.contract import qos_profile

        node.create_subscription(Clock, "/clock", lambda m: ticks.append(m), qos_profile("/clock"))
        t_end = time.monotonic() + 60
        while len(ticks) < 50 and time.monotonic() < t_end and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert len(ticks) >= 50, "the run did not start"
        dbl = lambda v: ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
        # 1. out of range (descriptor) and predicted unstable (the core's stability check): rejected
        r = _call(node, SetParameters, "/dob/set_parameters", SetParameters.Request(parameters=[Parameter(name="f_q_hz", value=dbl(500.0))]))
        assert not r.results[0].successful
        r = _call(node, SetParametersAtomically, "/dob/set_parameters_atomically", SetParametersAtomically.Request(parameters=[
            Parameter(name="variant", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="paper")),
            Parameter(name="q_dc", value=dbl(1.0)), Parameter(name="f_q_hz", value=dbl(60.0))]))
        assert not r.result.successful and "predicted unstable" in r.result.reason, r.result.reason
        # 2. accepted: the DOB switched off mid-run
        r = _call(node, SetParameters, "/dob/set_parameters", SetParameters.Request(parameters=[
            Parameter(name="enabled", value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False))]))
        assert r.results[0].successful, r.results[0].reason
        # 3. the FSF's phi_j predictor switched while the joint moves: alone it is rejected (window 2),
        #    together with a window of 16 it is taken
        sv = lambda v: ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
        r = _call(node, SetParameters, "/fsf_controller/set_parameters", SetParameters.Request(parameters=[
            Parameter(name="predictor.env_model", value=sv("bandlimited"))]))
        assert not r.results[0].successful and "expected >= 4" in r.results[0].reason, r.results[0].reason
        r = _call(node, SetParametersAtomically, "/fsf_controller/set_parameters_atomically", SetParametersAtomically.Request(parameters=[
            Parameter(name="predictor.env_model", value=sv("bandlimited")),
            Parameter(name="predictor.env_window", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=16))]))
        assert r.result.successful, r.result.reason
    finally:
        node.destroy_node()
        rclpy.shutdown()
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr[-3000:]
    bag = Path(stdout.strip().splitlines()[-1])
    # the change is in the bag, the rejected ones are not
    events = [deserialize_message(m.data, ParameterEvent) for m in BagReader(bag).messages(["/parameter_events"])]
    dob_changes = [(p.name, p.value) for e in events if e.node == "/dob" for p in e.changed_parameters]
    assert [n for n, _ in dob_changes] == ["enabled"] and dob_changes[0][1].bool_value is False, dob_changes
    fsf_changes = sorted((p.name, p.value.string_value or p.value.integer_value) for e in events if e.node == "/fsf_controller"
                         for p in e.changed_parameters)
    assert fsf_changes == [("predictor.env_model", "bandlimited"), ("predictor.env_window", 16)], fsf_changes
    # sea_analyze lists them under parameter_changes (docs/readme/recorder_analysis.md), in the bag's order
    an = subprocess.run([PY, "-m", "sea_control.analysis.cli", str(bag), "--out", str(tmp_path / "an"), "--no-plots"],
                        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert an.returncode == 0, an.stderr[-3000:]
    pc = json.loads((tmp_path / "an" / "summary.json").read_text())["parameter_changes"]
    assert [(c["node"], c["name"], c["value"]) for c in pc if c["node"] in ("/dob", "/fsf_controller")] == [
        ("/dob", "enabled", False), ("/fsf_controller", "predictor.env_model", "bandlimited"),
        ("/fsf_controller", "predictor.env_window", 16)], pc
    assert len(pc) == sum(len(e.changed_parameters) for e in events), pc   # every change of the bag, no other
    assert f"parameter changes {len(pc)}" in an.stdout, an.stdout[:1000]
    # /diagnostics: the dob counted both rejections, the plant reports its loop timing
    from diagnostic_msgs.msg import DiagnosticArray

    diags = [deserialize_message(m.data, DiagnosticArray) for m in BagReader(bag).messages(["/diagnostics"])]
    status = {}
    for a in diags:
        for st in a.status:
            status[st.name] = {kv.key: kv.value for kv in st.values}
    assert int(status["dob"]["fault.rejected_parameter"]) == 2, status["dob"]
    for node in ("plant_sim", "gait_trajectory", "fsf_controller", "dob"):
        for key in ("latency_p50_s", "latency_p99_s", "latency_max_s", "period_p99_s", "missed_deadlines",
                    "fault.stale_input", "fault.non_finite_input", "fault.saturation"):
            assert key in status[node], (node, key)
    # and took effect at a sample boundary: V^_d nonzero before, exactly 0 from some sample on
    v = np.array(read_signals(bag, ["/osl/motor_command"])["/osl/motor_command"]["V_d_hat"])
    assert len(v) == int(round(8.0 * 450))
    nz = np.nonzero(v != 0.0)[0]
    k0 = nz[-1] + 1
    assert np.count_nonzero(v[:k0]) > 0.9 * k0 and not v[k0:].any()
    # ... the sample the dob's clock (use_sim_time: /clock, t_k = k T_s) read when it took the change, or the
    # next few: the event's stamp is that clock, so a change applied late (or early) is seen here
    ev = next(e for e in events if e.node == "/dob" and any(p.name == "enabled" for p in e.changed_parameters))
    k_event = (ev.stamp.sec * 1_000_000_000 + ev.stamp.nanosec) * 450 / 1e9
    print(f"dob.enabled:=false stamped at sample {k_event:.2f}; V^_d zero from sample {k0}")
    assert 50 <= k_event and k_event - 1 <= k0 <= k_event + 20, (k_event, k0)   # (/clock is best effort: may lag)


def test_dob_follows_only_the_fsf_parameters_of_fsf_controller(ros_domain: int):
    """A ``dob`` that starts before ``fsf_controller`` sees its new-parameter events, which also
    carry ``use_sim_time`` and the node's common parameters (``stale_timeout_s`` ...): none of them
    is an FSF parameter, and a DOB change must still be checked and taken. Session 13's CI caught
    the race in the test above: every DOB change was refused with "fsf_controller.use_sim_time is
    not a parameter of fsf_controller". Here the order is forced: dob first, then a node named
    fsf_controller declares them, with K_k = 1, B_k = 6.3 (not the params file's 50, 1.59).

    That the dob learned them is observed, not assumed: the paper's DOB at 60 Hz (q_dc 1) is predicted
    unstable with the file's FSF and stable with this one, so it is taken only once the dob follows
    the new FSF (tried until taken, 15 s at most); then 10 Hz / 0.7 at 4 samples of latency, stable
    with the file's FSF and unstable with this one, is refused (the check still runs, on the new FSF)."""
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically

    dob = subprocess.Popen([PY, "-m", "sea_control.nodes.dob", "--ros-args", "--params-file", "config/osl_testbed.yaml"],
                           cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("param_client")
    fsf = None
    try:
        dbl = lambda v: ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
        set_f_q = lambda v: _call(node, SetParameters, "/dob/set_parameters",
                                  SetParameters.Request(parameters=[Parameter(name="f_q_hz", value=dbl(v))]), timeout=30.0).results[0]
        pv = lambda v: (ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v) if isinstance(v, str) else
                        ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v) if isinstance(v, int) else dbl(v))
        set_atomic = lambda **kv: _call(node, SetParametersAtomically, "/dob/set_parameters_atomically", SetParametersAtomically.Request(
            parameters=[Parameter(name=k, value=pv(v)) for k, v in kv.items()])).result
        assert set_f_q(100.0).successful  # dob is up (its parameter services answer)
        paper60 = dict(variant="paper", q_dc=1.0, f_q_hz=60.0)
        r = set_atomic(**paper60)
        assert not r.successful and "predicted unstable" in r.reason, r.reason  # with the file's FSF
        fsf = rclpy.create_node("fsf_controller")  # declares use_sim_time
        fsf.declare_parameter("stale_timeout_s", 0.05)
        fsf.declare_parameter("K_k", 1.0)  # FSF parameters: followed
        fsf.declare_parameter("B_k", 6.3)
        t_end = time.monotonic() + 15.0
        while True:  # until dob has the new-parameter events (or PeerSnapshot's answer)
            rclpy.spin_once(fsf, timeout_sec=0.05)
            r = set_atomic(**paper60)
            if r.successful or time.monotonic() > t_end:
                break
        assert r.successful, f"the dob did not learn K_k = 1, B_k = 6.3: {r.reason}"
        r = set_f_q(80.0)
        assert r.successful, r.reason
        r = set_atomic(f_q_hz=10.0, zeta=0.7, latency_samples=4)
        assert not r.successful and "predicted unstable" in r.reason, r.reason  # the check still runs, on the new FSF
    finally:
        _stop_dob(dob, node, fsf)


def test_dob_switches_itself_off_after_an_fsf_change_over_dds(ros_domain: int):
    """The dob (the paper's 10 Hz / 0.7 DOB at 4 samples of latency) learns over /parameter_events that
    fsf_controller took K_k = 1, B_k = 6.3, which fsf_controller's own check accepts but which makes
    the loop with this DOB predicted unstable: the dob's ``enabled`` becomes false (its parameter
    service says so) and it logs why. (test_node_params.py checks the same in process, in detail.)"""
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import Parameter as P

    dob = subprocess.Popen([PY, "-m", "sea_control.nodes.dob", "--ros-args", "--params-file", "config/osl_testbed.yaml",
                            "-p", "variant:=paper", "-p", "q_dc:=1.0", "-p", "f_q_hz:=10.0", "-p", "zeta:=0.7",
                            "-p", "latency_samples:=4"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rclpy.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("param_client")
    fsf = None
    enabled = lambda: _call(node, GetParameters, "/dob/get_parameters", GetParameters.Request(names=["enabled"]),
                            timeout=30.0).values[0].bool_value
    try:
        assert enabled() is True  # dob is up
        fsf = rclpy.create_node("fsf_controller")
        fsf.declare_parameter("K_k", 50.0)
        fsf.declare_parameter("B_k", 1.59)
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            rclpy.spin_once(fsf, timeout_sec=0.05)
        assert enabled() is True  # the start values: nothing changed
        fsf.set_parameters([P("K_k", value=1.0), P("B_k", value=6.3)])
        t_end, on = time.monotonic() + 10.0, True
        while on and time.monotonic() < t_end:
            rclpy.spin_once(fsf, timeout_sec=0.1)
            on = enabled()
        assert on is False, "the dob stayed on"
    finally:
        out = _stop_dob(dob, node, fsf)
    assert "makes the loop with this DOB predicted unstable" in out and "switches itself off" in out, out


def test_set_routes_node_only_parameters(tmp_path: Path):
    """``--set`` reaches a node's own parameters (watchdog, real time, stale timeout) even
    where the experiment has a section of the same name; a wrong key still fails."""
    from sea_control.bringup import resolve_run
    from sea_control.params import ParamError

    run, nodes = resolve_run("run_osl_frequency_response", ["plant_sim.watchdog.timeout_s=0.01", "plant_sim.realtime.settle_s=0.5",
                                                            "dob.stale_timeout_s=0.1", "dob.f_q_hz=20"], tmp_path)
    assert nodes["plant_sim"]["watchdog.timeout_s"] == 0.01 and nodes["plant_sim"]["realtime.settle_s"] == 0.5
    assert nodes["dob"]["stale_timeout_s"] == 0.1 and nodes["dob"]["f_q_hz"] == 20.0
    with pytest.raises(ParamError, match="plant_sim.watchdog.bogus is not a parameter of plant_sim"):
        resolve_run("run_osl_frequency_response", ["plant_sim.watchdog.bogus=1"], tmp_path)
    with pytest.raises(ParamError, match="dob.mode: every node takes mode from the run: set sea_run.mode"):
        resolve_run("run_osl_frequency_response", ["dob.mode=realtime"], tmp_path)
    # a node-only parameter of a section the experiment also has (docs/readme/ros_nodes.md's LMS run)
    run, nodes = resolve_run("run_rfsea_mass_estimation", ["sea_run.configuration=decreasing", "state_estimator.estimator=lms"], tmp_path)
    assert nodes["state_estimator"]["estimator"] == "lms"
    with pytest.raises(ParamError, match=r"state_estimator.nonsense is not a parameter of state_estimator: expected one of .*estimator"):
        resolve_run("run_rfsea_mass_estimation", ["state_estimator.nonsense=1"], tmp_path)
    for bad, reason in (("sea_run.trajectory=nosuch", "sea_run.trajectory = 'nosuch' is not allowed: expected one of"),
                        ("sea_run.nodes=[]", "plant_sim is missing"),
                        ("sea_run.nodes=[plant_sim,recorderr]", "unknown node 'recorderr'"),
                        ("sea_run.nodes=[plant_sim,dob,dob]", "a node is named twice")):
        with pytest.raises(ParamError, match=re.escape(reason)):
            resolve_run("run_osl_frequency_response", [bad], tmp_path)


def test_launch_files_name_their_scenario_and_its_nodes_start(tmp_path: Path, ros_domain: int):
    """``launch/*.launch.py`` (not runnable here: no ``launch`` wheel) each build their
    LaunchDescription from one scenario through ``launch_nodes``: that scenario exists, and
    ``launch_nodes`` gives the scenario file's ``sea_run.nodes`` and a params file with what a
    graph started from it needs (read from the file, not compared with the same resolution again):
    a section per node, the scenario's mode everywhere, the model where a node takes one, every
    node but the recorder expecting exactly the others in lockstep, the recorder writing
    ``<out>/bag``. The frequency-response graph started the way ``launch_ros`` starts it (executable
    ``<name> --ros-args -r __node:=<name> --params-file P``) runs to its end and records."""
    import ast
    import signal

    import yaml

    from sea_control.bringup import launch_nodes

    files = sorted((REPO / "launch").glob("*.launch.py"))
    assert len(files) == 3
    for f in files:
        calls = [c for c in ast.walk(ast.parse(f.read_text())) if isinstance(c, ast.Call)
                 and getattr(c.func, "id", "") == "launch_description"]
        assert len(calls) == 1 and isinstance(calls[0].args[0], ast.Constant), f
        scen = calls[0].args[0].value
        assert (REPO / "config" / f"{scen}.yaml").is_file() and f.name == scen[len("run_"):] + ".launch.py"
        sc = yaml.safe_load((REPO / "config" / f"{scen}.yaml").read_text())["sea_run"]["ros__parameters"]
        params, names = launch_nodes(scen, out=str(tmp_path / scen))
        assert names == sc["nodes"] and "plant_sim" in names and "recorder" in names, (names, sc["nodes"])
        assert params == tmp_path / scen / "params.yaml"
        doc = yaml.safe_load(params.read_text())
        assert sorted(doc) == sorted(names), (scen, sorted(doc))
        P = {n: doc[n]["ros__parameters"] for n in names}
        assert P["recorder"]["output"] == str(tmp_path / scen / "bag"), P["recorder"]
        for n in names:
            assert P[n]["mode"] == sc["mode"], (scen, n)
            assert P[n].get("model", sc["model"]) == sc["model"], (scen, n)
            assert "model" in P[n] or n not in ("plant_sim", "dob", "recorder"), (scen, n)
            if n != "recorder":
                assert P[n]["lockstep.expect_nodes"] == [m for m in names if m != n], (scen, n)
    params, names = launch_nodes("run_osl_frequency_response", ["sea_run.duration_s=0.5"], out=str(tmp_path / "run"))
    bindir = Path(PY).parent
    procs = {n: subprocess.Popen([str(bindir / n), "--ros-args", "-r", f"__node:={n}", "--params-file", str(params)],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for n in names}
    try:
        assert procs["plant_sim"].wait(timeout=120) == 0, procs["plant_sim"].communicate()[0][-2000:]
        time.sleep(1.0)
    finally:
        for n in ["recorder"] + [n for n in names if n != "recorder"]:
            if procs[n].poll() is None:
                procs[n].send_signal(signal.SIGINT)
                procs[n].wait(timeout=30)
    for n, p in procs.items():
        assert p.returncode == 0, (n, p.communicate()[0][-2000:])
    from sea_control.contract import read_signals

    s = read_signals(tmp_path / "run" / "bag", ["/osl/motor_command"])
    assert len(s["/osl/motor_command"]["stamp_ns"]) == 225  # 0.5 s at 450 Hz, every sample recorded


def test_coverage_shortfall_names_the_topics_the_bag_misses(tmp_path: Path):
    """sea_run's end-of-run check: a per-sample topic with fewer messages than the run's samples is
    named with its count (a real-time run kept 7-55 % of its samples and sea_run said only "done")."""
    from sea_control.bagio import BagWriter
    from sea_control.bringup import coverage_shortfall

    w = BagWriter(tmp_path / "bag").open()
    cm = w.add_topic("/osl/measurement", "sensor_msgs/msg/JointState")
    cr = w.add_topic("/osl/reference", "sensor_msgs/msg/JointState")
    for k in range(10):
        w.write(cm, b"\\x00" * 8, 10**9 + k, None, k + 1)
        if k % 2:
            w.write(cr, b"\\x00" * 8, 10**9 + k, None, k // 2 + 1)
    w.close()
    short = coverage_shortfall(tmp_path / "bag", "osl_testbed", 10, ["plant_sim", "gait_trajectory"])
    assert short == ["/osl/reference 5 of 10 (50.0 %)", "/osl/environment_command 0 of 10 (0.0 %)"], short
    assert coverage_shortfall(tmp_path / "bag", "osl_testbed", 10, ["plant_sim"]) == []  # the others not in the run
    full = coverage_shortfall(tmp_path / "bag", "osl_testbed", 10, ["plant_sim", "gait_trajectory", "fsf_controller"])
    assert "/osl/voltage_desired 0 of 10 (0.0 %)" in full
    assert coverage_shortfall(tmp_path / "nobag", "osl_testbed", 10)[0].startswith("the bag could not be read")


def test_write_params_gives_the_params_file_for_nodes_started_by_hand(tmp_path: Path, ros_domain: int):
    """``sea_run SCENARIO --write-params`` writes the graph's resolved parameters and starts nothing. A
    dob started by hand with config/osl_frequency_response.yaml assumed latency 1 (the experiment's
    design_for_plant_latency happens only in sea_experiment / sea_run) and took the paper's DOB at
    60 Hz, which the graph refuses; with the written file it assumes the plant's 4 and refuses it."""
    out = tmp_path / "hand"
    r = subprocess.run([PY, "-m", "sea_control.bringup", "config/run_osl_frequency_response.yaml", "--write-params",
                        "--out", str(out)], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(out / "params.yaml") and sorted(p.name for p in out.iterdir()) == ["params.yaml"]
    paper60 = ["-p", "variant:=paper", "-p", "q_dc:=1.0", "-p", "f_q_hz:=60.0"]
    r = subprocess.run([PY, "-m", "sea_control.nodes.dob", "--ros-args", "--params-file", str(out / "params.yaml"), *paper60],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert ("f_q_hz = 60, zeta = 0.7, variant = paper is predicted unstable with dob.latency_samples (the loop "
            "latency this DOB assumes) = 4") in r.stderr, r.stderr
