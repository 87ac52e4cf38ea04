"""Which node stalled a lockstep run: the diagnosis ``plant_sim`` gives at its timeout.

Pure contract logic (no rclpy), so it is testable on its own. The culprit is the
publisher of the first per-sample topic of the model that has not reached sample
k although every per-sample input of its publisher has (a command topic counts
as available: its consumer takes it one sample late, the FSF predictor's
V_a[k-1]). Nodes whose per-sample topics have no publisher at all are named after
it, so that a plant started alone names every missing node, not just the first.

Examples
--------
>>> from sea_control.contract import load_contract
>>> c = load_contract()
>>> cmd = [t for t in c.for_model("osl_testbed") if t.publisher == "dob"]
>>> silent_node(c, "osl_testbed", "plant_sim", 0, 0, {}, cmd, [set()], lambda name: 0)
'gait_trajectory (no /osl/reference for sample 0); not running either (no publisher): dob, fsf_controller'
"""
from __future__ import annotations

from typing import Any, Callable, Collection, Dict, List, Optional, Sequence, Tuple


def _culprit(contract: Any, model: str, plant: str, k: int, stamp: int, seen: Dict[str, int],
             cmd_topics: Sequence[Any], cmd_stamps: Sequence[Collection[int]]) -> Tuple[List[str], str]:
    """(the stalled nodes, the text naming them and their missing topics)."""
    topics = contract.for_model(model)
    have = {t.name for t in topics if seen.get(t.name, -1) >= stamp}
    have |= {t.name for t in topics if t.publisher == plant}
    have |= {t.name for t, got in zip(cmd_topics, cmd_stamps) if stamp in got}
    avail = have | {t.name for t in cmd_topics}
    for t in topics:
        if not t.per_sample or t.name in have:
            continue
        inputs = [u.name for u in contract.subscribed_by(t.publisher, model) if u.per_sample]
        if all(n in avail for n in inputs):
            return [t.publisher], f"{t.publisher} (no {t.name} for sample {k})"
    missing = [t.name for t, got in zip(cmd_topics, cmd_stamps) if stamp not in got]
    nodes = [contract.topic(m).publisher for m in missing]
    return nodes, f"{', '.join(nodes)} (no {', '.join(missing)} for sample {k})"


def silent_node(contract: Any, model: str, plant: str, k: int, stamp: int, seen: Dict[str, int],
                cmd_topics: Sequence[Any], cmd_stamps: Sequence[Collection[int]],
                count_publishers: Callable[[str], int]) -> str:
    """The stalled node of sample ``k`` (stamp ``stamp`` ns), then the nodes not in the graph.

    Parameters
    ----------
    contract, model : the topic contract and the plant model (``osl_testbed`` / ``rfsea_linkage``).
    plant : the plant node's name (its own topics are always available).
    seen : per watched topic, the newest stamp received [ns].
    cmd_topics, cmd_stamps : the command topics and, per topic, the stamps received [ns].
    count_publishers : the graph's publisher count of a topic name.
    """
    stalled, culprit = _culprit(contract, model, plant, k, stamp, seen, cmd_topics, cmd_stamps)
    topics: List[Any] = [t for t in contract.for_model(model) if t.per_sample and t.publisher != plant]
    running = {t.publisher for t in topics if count_publishers(t.name) > 0}
    absent = sorted({t.publisher for t in topics} - running - set(stalled))
    return culprit + (f"; not running either (no publisher): {', '.join(absent)}" if absent else "")


def start_waits(contract: Any, model: str, expect: Sequence[str], running: Collection[str],
                missing_subs: Callable[[Any], List[str]], count_publishers: Callable[[str], int],
                cmd_topics: Sequence[Any]) -> List[str]:
    """What a lockstep plant still waits for before sample 0 (empty: the graph is complete).

    ``expect``: the nodes of ``lockstep.expect_nodes``; ``running``: the node names in the graph;
    ``missing_subs(topic)``: the expected subscribers of a contract topic not yet in the graph.

    >>> from sea_control.contract import load_contract
    >>> c = load_contract()
    >>> cmd = [c.topic("/osl/motor_command"), c.topic("/osl/environment_command")]
    >>> start_waits(c, "osl_testbed", ["dob"], ["plant_sim"], lambda t: [], lambda name: 0, cmd)
    ['node dob not running', '/osl/environment_command: no publisher (gait_trajectory)', '/osl/motor_command: no publisher (dob)']
    """
    out = [f"node {n} not running" for n in expect if n not in running]
    for t in contract.for_model(model):
        if not t.per_sample:
            continue
        subs = missing_subs(t)
        if subs:
            out.append(f"{t.name}: no subscription of {', '.join(subs)}")
        if (t.publisher in expect or (expect and t in cmd_topics)) and count_publishers(t.name) < 1:
            out.append(f"{t.name}: no publisher ({t.publisher})")
    return out


class StartWatch:
    """When the waits of :func:`start_waits` last changed: the plant's start-up timeout runs from there,
    so a graph still coming up (a node appears, then its endpoints, one by one) is not cut short while
    one that has stopped changing is.

    >>> w = StartWatch(0.0)
    >>> w.since(["node dob not running"], 1.0), w.since(["node dob not running"], 4.0), w.since([], 5.0)
    (1.0, 1.0, 5.0)
    """

    def __init__(self, now: float) -> None:
        self.waits: Optional[List[str]] = None
        self.t = now

    def since(self, waits: List[str], now: float) -> float:
        """The time [s] since which ``waits`` have been what they are now."""
        if waits != self.waits:
            self.waits, self.t = list(waits), now
        return self.t
