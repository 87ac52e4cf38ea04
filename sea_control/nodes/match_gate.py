"""Lockstep start gate: has a publisher matched the subscriptions it must not miss?

A reliable, volatile DDS writer sends a reader only what it writes after the two
have matched. A lockstep run therefore holds each node's first outputs
(:class:`~sea_control.nodes.sampling.SampleNode`) and the plant's first
measurement (:mod:`~sea_control.nodes.plant_sim`) until the publisher has matched
the subscriptions of the run's nodes that the contract names as its subscribers
(:meth:`~sea_control.nodes.base.SeaNode.expected_subscribers`), the recorder's
among them.

The match count alone (``Publisher.get_subscription_count``) names nobody: an
extra subscriber, such as ``ros2 topic echo`` started before the run, matched
first, would open the gate before the recorder had matched, and the bag would
lack the first samples. So the gate opens only when

1. every expected node is among the topic's subscriptions in the ROS graph, and
2. the match count covers every subscription the graph lists that can match:
   of the publisher's message type, with a QoS compatible with its own
   (``rclpy.qos.qos_check_compatible``).

If the count still falls short ``extra_grace_s`` (5 s) after the expected nodes
were listed with at least as many matches as they are (a subscription being
destroyed, say, still listed), the gate opens with a warning. The count names
nobody, so the shortfall may then be an expected node's subscription, and the
warning says that its first samples may be missing.

Examples
--------
>>> missing_subscribers([], ["recorder"])
['recorder']
"""
from __future__ import annotations

from typing import Any, Iterable, List, Optional, Sequence

__all__ = ["SubscriberGate", "missing_subscribers"]


def missing_subscribers(endpoints: Iterable[Any], want: Sequence[str]) -> List[str]:
    """The node names of ``want`` with no subscription among ``endpoints`` (``TopicEndpointInfo``)."""
    seen = {e.node_name for e in endpoints}
    return [n for n in want if n not in seen]


class SubscriberGate:
    """Open once ``publisher`` has matched the subscriptions of the nodes ``want`` (module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns ``publisher`` (its graph view is read).
    publisher : rclpy.publisher.Publisher
    topic : str
        The publisher's topic name.
    want : sequence of str
        Node names whose subscriptions must have matched.
    msg_type : str
        The publisher's message type as the graph names it, e.g. ``sensor_msgs/msg/JointState``.
    extra_grace_s : float
        How long [s] the count may fall short of the listed subscriptions that can
        match before the gate opens anyway, with a warning.
    """

    def __init__(self, node: Any, publisher: Any, topic: str, want: Sequence[str], msg_type: str,
                 extra_grace_s: float = 5.0) -> None:
        self.node, self.publisher, self.topic, self.want = node, publisher, topic, list(want)
        self.msg_type = msg_type
        self.extra_grace_s = float(extra_grace_s)
        self.is_open = not self.want
        self._since: Optional[float] = None  # when the expected subscriptions were first listed and counted

    def open(self, now: float) -> bool:
        """Whether the gate is open at wall time ``now`` [s]; once open it stays open."""
        if self.is_open:
            return True
        info = self.node.get_subscriptions_info_by_topic(self.topic)
        matched = self.publisher.get_subscription_count()
        listed = self.can_match(info)
        if missing_subscribers(info, self.want) or matched < len(self.want) or listed is None:
            self._since = None
            return False
        if self._since is None:
            self._since = now
        if matched >= listed:
            self.is_open = True
        elif now - self._since >= self.extra_grace_s:
            self.is_open = True
            self.node.get_logger().warning(
                f"lockstep: opening the start gate of {self.topic} after {self.extra_grace_s} s with {matched} of the "
                f"{listed} listed subscriptions matched; the match count names nobody, so one of "
                f"{', '.join(self.want)} may lack the first samples")
        return self.is_open

    def can_match(self, info: Sequence[Any]) -> Optional[int]:
        """How many of the subscriptions ``info`` (``TopicEndpointInfo``) can match the publisher: of its
        message type, with a compatible QoS. None while the graph does not list the publisher yet.

        The publisher's QoS is taken from its own graph entry, not ``Publisher.qos_profile``: there
        an unset deadline or lease is 0 ns, which ``qos_check_compatible`` calls an error against
        a subscription's "infinite" one, so every subscription would seem unable to match.
        """
        from rclpy.qos import QoSCompatibility, qos_check_compatible

        me = (self.node.get_name(), self.node.get_namespace())
        own = [e for e in self.node.get_publishers_info_by_topic(self.topic) if (e.node_name, e.node_namespace) == me]
        if not own:
            return None
        qos = own[0].qos_profile
        return sum(1 for e in info if e.topic_type == self.msg_type
                   and qos_check_compatible(qos, e.qos_profile)[0] != QoSCompatibility.ERROR)

    def describe(self) -> str:
        """Why the gate is still closed, for a log line."""
        info = self.node.get_subscriptions_info_by_topic(self.topic)
        others = sorted({e.node_name for e in info} - set(self.want))
        return (f"{self.topic} has matched {self.publisher.get_subscription_count()} subscription(s); expected "
                f"{', '.join(self.want)} (not discovered: {', '.join(missing_subscribers(info, self.want)) or 'none'}; "
                f"other subscribers listed: {', '.join(others) or 'none'})")
