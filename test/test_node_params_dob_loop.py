"""An fsf_controller change that is stable alone but not with the running DOB (the paper's 10 Hz / 0.7
DOB at 4 samples of latency): the dob, following fsf_controller's parameter events, switches itself off;
fsf_controller, following the dob's, refuses the change while a dob runs. Real nodes in this process
(``make_node``, conftest.py), callbacks called directly; the second test starts a node named dob.
"""
from __future__ import annotations

from typing import Any, Callable

from _helpers_node_params import OSL_PARAMS, PAPER_DOB, refusal, set_param


# ---- dob: an accepted fsf_controller change that makes the loop with the DOB unstable ------------
def _fsf_event(**values: float) -> Any:
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.parameter import Parameter

    return ParameterEvent(node="/fsf_controller", changed_parameters=[Parameter(k, value=v).to_parameter_msg()
                                                                      for k, v in values.items()])


def test_dob_switches_itself_off_when_an_fsf_change_makes_its_loop_unstable(make_node: Callable[..., Any]):
    """fsf_controller checks its own loop only: K_k = 1, B_k = 6.3 passes it, but with the paper's
    10 Hz / 0.7 DOB at 4 samples of latency the loop is predicted unstable. The dob, following
    fsf_controller's parameter events, switches itself off (its ``enabled`` parameter false, an
    ``unstable_loop`` fault, /diagnostics ERROR) and refuses to be switched on again until the FSF is
    back; an FSF change that keeps the loop stable leaves it on."""
    from sea_control.core.fsf import FSFController, fsf_table
    from sea_control.nodes.dob import DOBNode

    node = make_node(DOBNode, *OSL_PARAMS, *PAPER_DOB)
    assert node.values["enabled"] and node.core._on
    fsf = fsf_table().resolve(base={**node._fsf_values(), "K_k": 1.0, "B_k": 6.3})
    FSFController(fsf)  # fsf_controller's own check takes it
    node._on_param_event(_fsf_event(K_k=40.0))  # stable: nothing happens
    assert node.values["enabled"] and node.faults.counts["unstable_loop"] == 0
    node._on_param_event(_fsf_event(K_k=1.0, B_k=6.3))
    assert node.faults.counts["unstable_loop"] == 1, node.faults.last
    assert "fsf_controller K_k = 1.0, B_k = 6.3: dob: f_q_hz = 10" in node.faults.last["unstable_loop"]
    assert "predicted unstable" in node.faults.last["unstable_loop"]
    assert node.get_parameter("enabled").value is False and not node.values["enabled"] and not node.core._on
    assert node.faults.level() == 2
    r = set_param(node, "enabled", True)  # checked against the FSF as it is now
    assert not r.successful and "predicted unstable" in r.reason, r.reason
    node._on_param_event(_fsf_event(K_k=50.0, B_k=1.59))
    assert node.faults.counts["unstable_loop"] == 1  # off: nothing to re-check
    r = set_param(node, "enabled", True)
    assert r.successful, r.reason
    assert node.core._on


def _dob_event(**values: Any) -> Any:
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.parameter import Parameter

    return ParameterEvent(node="/dob", changed_parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])


def test_fsf_controller_refuses_a_change_that_destabilises_the_running_dob(make_node: Callable[..., Any], ros_domain: int):
    """With a dob in the graph whose settings it follows (the paper's 10 Hz / 0.7 DOB at 4 samples),
    fsf_controller refuses K_k = 1, B_k = 6.3 (stable alone, unstable with that DOB) with the reason;
    without a dob in the graph, or with the dob disabled, it takes it."""
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from sea_control.nodes.fsf_controller import FSFNode

    node = make_node(FSFNode, *OSL_PARAMS)
    node._on_param_event(_dob_event(variant="paper", q_dc=1.0, f_q_hz=10.0, zeta=0.7, latency_samples=4))
    soft = [Parameter("K_k", value=1.0), Parameter("B_k", value=6.3)]
    back = [Parameter("K_k", value=50.0), Parameter("B_k", value=1.59)]
    assert "dob" not in node.get_node_names()
    r = node.set_parameters_atomically(soft)
    assert r.successful, r.reason                       # no dob running: the FSF's own check only
    assert node.set_parameters_atomically(back).successful
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    dob = rclpy.create_node("dob", context=ctx)
    try:
        t_end = time.monotonic() + 10.0
        while "dob" not in node.get_node_names() and time.monotonic() < t_end:
            time.sleep(0.05)
        assert "dob" in node.get_node_names()
        r = node.set_parameters_atomically(soft)
        assert not r.successful, "accepted"
        assert r.reason.startswith("fsf_controller: K_k = 1.0, B_k = 6.3 would make the loop with the running dob "
                                   "predicted unstable (dob: f_q_hz = 10, zeta = 0.7, variant = paper"), r.reason
        assert node.values["K_k"] == 50.0 and node.core.params["K_k"] == 50.0
        assert refusal(node) == r.reason
        node._on_param_event(_dob_event(enabled=False))
        r = node.set_parameters_atomically(soft)
        assert r.successful, r.reason
    finally:
        dob.destroy_node()
        rclpy.shutdown(context=ctx)
