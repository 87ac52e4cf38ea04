"""Input faults of the nodes, in process (``make_node``, conftest.py; nothing spun): a JointState with the
contract's joints in another order is refused by the codec and Topic.unpack and counted as ``bad_input``
by fsf_controller and plant_sim, not read swapped; a real-time gait_trajectory trigger stamped off the
sample grid is a ``compute_error``.
"""
from __future__ import annotations

from typing import Any, Callable

import pytest

from _helpers_node_params import OSL_PARAMS

TS_OSL_NS = 2_222_222  # the OSL sample time, 1/450 s, in ns


# ---- 7. JointState names ---------------------------------------------------------------------
def _swapped(topic: Any, values: dict, stamp: int) -> bytes:
    """A valid JointState of ``topic`` with its joints (and their arrays) in reverse order."""
    from sea_control.nodes.cdr import JointStateCodec

    rev = JointStateCodec(topic.joints[::-1], {f: fl.symbols[::-1] for f, fl in topic.fields.items()})
    return rev.encode(values, stamp)


def test_joint_state_in_another_order_is_refused():
    """The codec and Topic.unpack compare the names: [environment_motor, knee_motor] is refused with the
    expected order and what arrived, not read swapped; padding bytes are still not compared."""
    import rclpy.serialization
    from sensor_msgs.msg import JointState

    from sea_control.contract import load_contract
    from sea_control.nodes.cdr import JointStateCodec
    from sea_control.nodes.sampling import codec

    t = load_contract().topic("/osl/measurement")
    c = codec(t)
    vals = {"phi_a": 1.0, "phi_j": 2.0, "phi_a_dot": 3.0, "phi_j_dot": 4.0}
    data = _swapped(t, vals, TS_OSL_NS)
    assert len(data) == len(c.encode(vals, TS_OSL_NS))  # the same layout: only the names tell
    with pytest.raises(ValueError, match=r"JointState.name is \['environment_motor', 'knee_motor'\]: "
                                         r"expected \['knee_motor', 'environment_motor'\], in this order"):
        c.decode(data)
    msg = rclpy.serialization.deserialize_message(data, JointState)
    with pytest.raises(ValueError, match=r"/osl/measurement: JointState.name is \['environment_motor', 'knee_motor'\]"):
        t.unpack(msg)
    good = bytearray(c.encode(vals, TS_OSL_NS))
    good[12 + 5:12 + 8] = b"\xff\xff\xff"  # the padding after frame_id: not compared
    assert c.decode(bytes(good)) == (TS_OSL_NS, vals)
    assert t.unpack(t.pack(vals, TS_OSL_NS)) == (TS_OSL_NS, vals)
    short = JointStateCodec(t.joints, {"position": ["phi_a", "phi_j"]}).encode(vals, 0)  # the names right, no velocity
    with pytest.raises(ValueError, match="do not match the contract layout"):
        c.decode(short)


def test_bad_input_fault_is_counted_by_sample_nodes_and_plant(make_node: Callable[..., Any]):
    """A message in another joint order is a ``bad_input`` fault naming the topic and the names (not
    ``non_finite_input``), and nothing is computed from it: fsf_controller and plant_sim."""
    from sea_control.nodes.fsf_controller import FSFNode
    from sea_control.nodes.plant_sim import PlantSim

    fsf = make_node(FSFNode, *OSL_PARAMS)
    t = fsf.contract.topic("/osl/measurement")
    fsf._on_msg(0, _swapped(t, {"phi_a": 1.0, "phi_j": 2.0, "phi_a_dot": 3.0, "phi_j_dot": 4.0}, 0))
    assert fsf.faults.counts["bad_input"] == 1 and fsf.faults.counts["non_finite_input"] == 0
    assert fsf.faults.last["bad_input"].startswith("/osl/measurement: JointState.name is ['environment_motor', 'knee_motor']")
    assert fsf._latest[0] is None and fsf.faults.level() == 2
    plant = make_node(PlantSim, *OSL_PARAMS)
    t = plant.contract.topic("/osl/motor_command")
    plant._on_cmd(0, _swapped(t, {"V_a": 1.0, "V_d_hat": 0.5}, 0))
    assert plant.faults.counts["bad_input"] == 1 and plant.faults.counts["non_finite_input"] == 0
    assert "/osl/motor_command: JointState.name is ['dob', 'knee_motor']" in plant.faults.last["bad_input"]
    assert plant.latest[0] is None


# ---- 8. gait_trajectory real time: a stamp off the grid --------------------------------------
def test_gait_realtime_stamp_off_the_grid_is_a_compute_error(make_node: Callable[..., Any]):
    """In real time a trigger stamped off the sample grid (a plant with another T_s) is counted as a
    compute_error, nothing published, and the next sample is computed: no exception escapes."""
    from sea_control.nodes.gait_trajectory import GaitNode
    from sea_control.nodes.sampling import codec

    node = make_node(GaitNode, *OSL_PARAMS, "-p", "mode:=realtime")
    c = codec(node.contract.topic("/osl/measurement"))
    y = {"phi_a": 0.0, "phi_j": 0.0, "phi_a_dot": 0.0, "phi_j_dot": 0.0}
    node._on_msg(0, c.encode(y, 1_000_000))  # 1 ms: off the 2222222 ns grid
    assert node.faults.counts["compute_error"] == 1, node.faults.counts
    assert "1000000 ns is not on the 2222222 ns sample grid" in node.faults.last["compute_error"]
    assert node.samples_done == 0
    node._on_msg(0, c.encode(y, 3 * TS_OSL_NS))
    assert node.samples_done == 1 and node.faults.counts["compute_error"] == 1
