"""What a node knows of another node's parameters when that node was started first.

The dob checks its loop with the fsf_controller's gains, and the fsf_controller checks its
changes against the running dob (:mod:`sea_control.nodes.dob`,
:mod:`sea_control.nodes.fsf_controller`). Each reads the other's values from the params files
both were started with and follows the other's ``/parameter_events``. A node started *after*
its peer never sees the peer's start-up events, so a peer started with other values
(``dob --ros-args -p f_q_hz:=14``, a ``ros2 param set`` before this node came up) stayed unknown.
:class:`PeerSnapshot` follows the peer both ways: it takes the peer's ``/parameter_events``
(:meth:`PeerSnapshot.on_event`) and, once the peer is in the graph, asks the peer's
``get_parameters`` service once (``ros2 param get`` does the same), handing either to the node
in the same form. Values an event already brought while the request was in flight are newer and
are kept. When the peer leaves the graph it is asked again once it is back.
"""
from __future__ import annotations

from typing import Any, Callable, Collection, Dict, List, Optional, Set


class PeerSnapshot:
    """Ask node ``peer`` (root namespace) once for its parameters ``names``; ``on_values`` gets them.

    Parameters
    ----------
    node : SeaNode
        The asking node (its steady timer polls the graph every ``period_s`` of wall time).
    peer : str
        The other node's name, e.g. ``"dob"``.
    names : collection of str
        The parameters wanted (others in the peer's events are left out); those the peer has not
        declared are left out of the answer.
    on_values : callable
        ``on_values({name: value})``, called from the executor with the peer's values: those of
        each of its events, and those of the answer no event has brought since the request.
    period_s : float
        How often the graph is looked at [s].

    Example
    -------
    ``PeerSnapshot(self, "dob", {"f_q_hz", "zeta"}, self._dob_values)`` in a node's ``configure``,
    and ``snapshot.on_event`` as (or called by) its ``/parameter_events`` callback.
    """

    def __init__(self, node: Any, peer: str, names: Collection[str], on_values: Callable[[Dict[str, Any]], None],
                 period_s: float = 0.5) -> None:
        self._node = node
        self.peer = peer
        self.names: List[str] = sorted(names)
        self._wanted = set(self.names)
        self._on_values = on_values
        self._client: Optional[Any] = None
        self._pending: Optional[Any] = None
        self._seen_since: Set[str] = set()
        #: True once the peer answered (reset when it leaves the graph)
        self.done = False
        self._timer = node.steady_timer(period_s, self.poll)

    def on_event(self, ev: Any) -> None:
        """A ``/parameter_events`` message: the peer's new and changed values among ``names`` go to
        ``on_values`` (and are newer than a pending answer); other nodes' events are ignored."""
        if ev.node.lstrip("/") != self.peer:
            return
        from rclpy.parameter import parameter_value_to_python

        values = {p.name: parameter_value_to_python(p.value) for p in list(ev.new_parameters) + list(ev.changed_parameters)
                  if p.name in self._wanted}
        self._seen_since.update(values)
        if values:
            self._on_values(values)

    def poll(self) -> None:
        """Send the request once the peer and its ``get_parameters`` service are up (timer callback)."""
        if self.peer not in self._node.get_node_names():
            self.done = False   # not up yet, or gone: ask again when it is (back)
            return
        if self.done or self._pending is not None:
            return
        from rcl_interfaces.srv import GetParameters

        if self._client is None:
            self._client = self._node.create_client(GetParameters, f"/{self.peer}/get_parameters")
        if not self._client.service_is_ready():
            return
        self._seen_since = set()
        self._pending = self._client.call_async(GetParameters.Request(names=self.names))
        self._pending.add_done_callback(self._got)

    def _got(self, fut: Any) -> None:
        from rcl_interfaces.msg import ParameterType
        from rclpy.parameter import parameter_value_to_python

        self._pending = None
        try:
            res = fut.result()
        except Exception:   # the call failed or was cancelled (a node shutting down): asked again at the next poll
            return
        if res is None or len(res.values) != len(self.names):
            return
        self.done = True
        values = {n: parameter_value_to_python(v) for n, v in zip(self.names, res.values)
                  if v.type != ParameterType.PARAMETER_NOT_SET and n not in self._seen_since}
        if values:
            self._on_values(values)
