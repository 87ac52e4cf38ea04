"""Shared by the in-process node tests test_node_params.py, test_node_params_dob_loop.py and
test_node_input_faults.py (and, through test_node_params.py, test_peer_params.py and
test_input_types.py): the params files of the two models, the paper's DOB, and a parameter change
with the reason of its refusal."""
from __future__ import annotations

from typing import Any

OSL_PARAMS = ["--params-file", "config/osl_testbed.yaml"]
RFSEA_PARAMS = ["--params-file", "config/rfsea_mass_estimation.yaml"]
#: the paper's DOB (10 Hz, zeta 0.7) at 4 samples of latency, as ``-p`` overrides of the dob node
PAPER_DOB = ["-p", "variant:=paper", "-p", "q_dc:=1.0", "-p", "f_q_hz:=10.0", "-p", "zeta:=0.7", "-p", "latency_samples:=4"]


def set_param(node: Any, name: str, value: Any) -> Any:
    """``node.set_parameters`` of one value (the node's real callbacks); its SetParametersResult."""
    from rclpy.parameter import Parameter

    return node.set_parameters([Parameter(name, value=value)])[0]


def refusal(node: Any) -> str:
    """The reason the node logged and counted for its last refused change."""
    return node.faults.last.get("rejected_parameter", "")
