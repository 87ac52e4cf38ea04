"""Real nodes on a real DDS, as separate processes: the live graph of each model matches the contract
and SIGINT/SIGTERM stop every node cleanly (issue 4, secs. 1, 2, 9); a lockstep graph with a node
missing, or the plant alone, stops (status 3) naming the silent node and the ones not running.
"""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Dict, List, Set, Tuple

import pytest

from conftest import communicate_or_dump, start_node


OSL = ["plant_sim", "gait_trajectory", "fsf_controller", "dob"]


RFSEA = ["plant_sim", "gait_trajectory", "state_estimator", "impedance_controller", "dob"]


IGNORED = {"/rosout", "/parameter_events", "/clock", "/diagnostics"}  # checked separately below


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
    procs = {n: start_node(n, ["--params-file", str(params)] + (keep if n == "plant_sim" else []))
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
        logs = {n: communicate_or_dump(p, 30, f"{n} after {sigs[n].name}") for n, p in procs.items()}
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


def test_lockstep_timeout_names_the_silent_node(tmp_path: Path, ros_domain: int) -> None:
    """fsf_controller is not started: the plant stops (status 3) naming it. (The run is told it has
    plant_sim, gait_trajectory and dob only: with fsf_controller and the recorder expected, gait_trajectory
    and dob would hold their outputs for those nodes' subscriptions and be the silent ones.)"""
    params = _resolved_params("config/run_osl_frequency_response.yaml", tmp_path)
    run = ["plant_sim", "gait_trajectory", "dob"]
    others = {n: start_node(n, ["--params-file", str(params), "-p", f"lockstep.expect_nodes:=[{','.join(m for m in run if m != n)}]"])
              for n in ("gait_trajectory", "dob")}
    plant = start_node("plant_sim", ["--params-file", str(params), "-p", "lockstep.expect_nodes:=[gait_trajectory,dob]",
                                 "-p", "lockstep.timeout_s:=2.0"])
    try:
        out = communicate_or_dump(plant, 60, "plant_sim (lockstep.timeout_s 2 s)")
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
    plant = start_node("plant_sim", ["--params-file", str(params), "-p", "lockstep.expect_nodes:=['']",
                                 "-p", "lockstep.timeout_s:=1.0"])
    out = plant.communicate(timeout=60)[0]
    assert plant.returncode == 3, out
    assert ("silent node gait_trajectory (no /osl/reference for sample 0); "
            "not running either (no publisher): dob, fsf_controller") in out, out
    line = next(ln for ln in out.splitlines() if "summary: {" in ln)
    summ = json.loads(line.split("summary: ", 1)[1], parse_constant=lambda c: pytest.fail(f"{c} in {line}"))
    assert summ["samples"] == 0 and summ["fresh_fraction"] is None, summ
