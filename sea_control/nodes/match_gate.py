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
2. the match count covers every subscription the graph lists whose QoS is
   compatible with the publisher's (``rclpy.qos.qos_check_compatible``).

A listed subscription that has not matched ``extra_grace_s`` after the expected
ones were seen (one being destroyed, say) holds the gate no longer; the count
must still reach the number of expected nodes.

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
    extra_grace_s : float
        How long [s] a listed subscription of another node may stay unmatched
        before it no longer holds the gate.
    """

    def __init__(self, node: Any, publisher: Any, topic: str, want: Sequence[str], extra_grace_s: float = 1.0) -> None:
        self.node, self.publisher, self.topic, self.want = node, publisher, topic, list(want)
        self.extra_grace_s = float(extra_grace_s)
        self.is_open = not self.want
        self._since: Optional[float] = None  # when the expected subscriptions were first all matched

    def open(self, now: float) -> bool:
        """Whether the gate is open at wall time ``now`` [s]; once open it stays open."""
        if self.is_open:
            return True
        from rclpy.qos import QoSCompatibility, qos_check_compatible

        info = self.node.get_subscriptions_info_by_topic(self.topic)
        matched = self.publisher.get_subscription_count()
        if missing_subscribers(info, self.want) or matched < len(self.want):
            self._since = None
            return False
        qos = self.publisher.qos_profile
        listed = sum(1 for e in info if qos_check_compatible(qos, e.qos_profile)[0] != QoSCompatibility.ERROR)
        if self._since is None:
            self._since = now
        self.is_open = matched >= listed or now - self._since >= self.extra_grace_s
        return self.is_open

    def describe(self) -> str:
        """Why the gate is still closed, for a log line."""
        info = self.node.get_subscriptions_info_by_topic(self.topic)
        others = sorted({e.node_name for e in info} - set(self.want))
        return (f"{self.topic} has matched {self.publisher.get_subscription_count()} subscription(s); expected "
                f"{', '.join(self.want)} (not discovered: {', '.join(missing_subscribers(info, self.want)) or 'none'}; "
                f"other subscribers listed: {', '.join(others) or 'none'})")
