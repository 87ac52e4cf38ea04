"""A publisher of the wrong message type on a node's input topic is named, not ignored: DDS never
matches it, so its messages silently never arrived. The real fsf_controller and plant_sim, in this
process, each on its own context; the wrong publisher is a plain rclpy node in another context of
the same domain."""
from __future__ import annotations

from typing import Any, Callable

from conftest import spin_until
from test_node_params import OSL_PARAMS   # the fixture make_node is conftest.py's


def _publisher(ros_domain: int, topic: str, msg_type: Any) -> Any:
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    node = rclpy.create_node("wrong_type_publisher", context=ctx)
    node.create_publisher(msg_type, topic, 10)
    return node


def test_a_wrong_type_on_an_input_topic_is_a_bad_input_fault(make_node: Callable[..., Any], ros_domain: int):
    import rclpy
    from std_msgs.msg import Float64

    from sea_control.nodes.fsf_controller import FSFNode

    fsf = make_node(FSFNode, *OSL_PARAMS)
    assert fsf.faults.counts["bad_input"] == 0
    pub = _publisher(ros_domain, "/osl/reference", Float64)
    try:
        got = spin_until([fsf], lambda: fsf.faults.counts["bad_input"] > 0)
        assert got, "the Float64 publisher on /osl/reference was not noticed"
        why = fsf.faults.last["bad_input"]
        assert why.startswith("/osl/reference has a publisher of type std_msgs/msg/Float64 in the graph"), why
        assert "say sensor_msgs/msg/JointState" in why, why
        assert fsf.faults.level() == 2
        spin_until([fsf], lambda: False, timeout_s=4.5)      # two more looks at the graph: reported once
        assert fsf.faults.counts["bad_input"] == 1
    finally:
        ctx = pub.context
        pub.destroy_node()
        rclpy.shutdown(context=ctx)


def test_the_right_type_is_not_a_fault(make_node: Callable[..., Any], ros_domain: int):
    """The check can tell: a JointState publisher on the same topic (the contract's type) is fine,
    and so is plant_sim's own graph."""
    import rclpy
    from sensor_msgs.msg import JointState

    from sea_control.nodes.fsf_controller import FSFNode
    from sea_control.nodes.plant_sim import PlantSim

    fsf = make_node(FSFNode, *OSL_PARAMS)
    plant = make_node(PlantSim, *OSL_PARAMS)
    pub = _publisher(ros_domain, "/osl/reference", JointState)
    try:
        seen = spin_until([fsf, plant], lambda: "/osl/reference" in dict(fsf.get_topic_names_and_types()), 10.0)
        assert seen
        spin_until([fsf, plant], lambda: False, timeout_s=4.5)
        assert fsf.faults.counts["bad_input"] == 0 and plant.faults.counts["bad_input"] == 0, (fsf.faults.last,
                                                                                             plant.faults.last)
    finally:
        ctx = pub.context
        pub.destroy_node()
        rclpy.shutdown(context=ctx)
