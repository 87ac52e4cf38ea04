"""``gait_trajectory``: references, feedforward and perturbation schedules.

Publishes, for every plant sample k (triggered by the measurement stamped
t_k), the model's reference topics computed by a source of
:mod:`sea_control.nodes.sources` from the sample time alone: for the OSL
testbed ``/osl/reference`` (desired state of the FSF law, model-inversion
feedforward V_ff) and ``/osl/environment_command`` (the angle the
environment motor imposes: wavelets, or gait plus perturbation pulses); for
the RFSEA ``/rfsea/reference``.

``trajectory`` (read-only) names the schedule; each is built by the same
function the offline experiment uses, from the same parameter sections, so
the floats are identical. The FSF's reference lead (d samples with its
predictor on) is read from the ``fsf_controller`` section of the same params
files (those parameters are read-only in ``fsf_controller`` too).

Every parameter of the node's table is read-only (the common node parameters
keep their own flags): the schedule and its model-inversion feedforward are
computed over the whole run at start, and a rebuild mid-run would step the
reference.

Real-time mode: the references depend on the sample time alone, so on the
trigger stamped t_k the node publishes the ``ahead`` topics of its source
(the FSF/estimator references) for sample k+1, and the others (the
environment command) for sample k; the first trigger also publishes the
references of sample k. The reference is then already waiting when y_{k+1}
reaches the controller, and the critical path of the loop is one hop
shorter (plant -> fsf_controller -> dob -> plant). Lockstep mode publishes
every topic for sample k, as before. A trigger stamp off the sample grid (a
plant with another T_s) is a ``compute_error`` fault, as in every node: nothing
is published for it.
"""
from __future__ import annotations

import sys
from typing import Any, Dict, List, Optional, Tuple

from sea_control.contract import sample_index, sample_stamp_ns
from sea_control.nodes.base import _COMMON
from sea_control.nodes.cli_args import node_section
from sea_control.nodes.runner import run_node
from sea_control.nodes.sampling import Input, SampleNode
from sea_control.nodes import sources
from sea_control.params import ParamError, ParamSpec, ParamTable, read_only

TRAJECTORY = ParamSpec("trajectory", "osl_walking_perturbation", "reference schedule", "", choices=tuple(sources.TRAJECTORIES), read_only=True)


class GaitNode(SampleNode):
    NODE_NAME = "gait_trajectory"

    def make_table(self) -> ParamTable:
        self.trajectory = str(self.declare_early(TRAJECTORY))
        t = sources.table(self.trajectory)
        return ParamTable(self.NODE_NAME, [TRAJECTORY] + read_only(t.specs), t.checks)

    def read_only_reason(self, name: str) -> str:
        if name in _COMMON:
            return super().read_only_reason(name)
        return (f"{self.NODE_NAME}.{name} is read-only: gait_trajectory computes its schedule (and its feedforward) "
                "over the whole run at start; set it in the params file")

    def section(self, name: str) -> Dict[str, Any]:
        """Raw values of another node's section from the same params files (``/**`` first)."""
        return node_section(self._argv, name)

    def configure(self, v: Dict[str, Any]) -> None:
        self.source = sources.build(self.trajectory, v, self.section)
        self.T_s = self.source.T_s
        self.setup_io([Input(self.source.trigger)], list(self.source.topics))
        self._ahead: Optional[Tuple[int, Dict[str, float]]] = None  # (k + 1, its values) computed at sample k

    def compute(self, stamp_ns: int, x: Dict[str, float]) -> Dict[str, float]:
        return self.source.at(sample_index(stamp_ns, self.T_s))

    def _run_sample(self, stamp: int, x: Dict[str, float], t_arr: float) -> None:
        if self.mode != "realtime":
            super()._run_sample(stamp, x, t_arr)
            return
        try:  # as SampleNode._run_sample: a refused sample is counted, not a crash
            k = sample_index(stamp, self.T_s)
            first = self._ahead is None or self._ahead[0] != k
            now = self.source.at(k) if first else self._ahead[1]
            nxt = self.source.at(k + 1)
        except (ValueError, ParamError, ArithmeticError) as e:
            self.refused(stamp, e)
            return
        self._ahead = (k + 1, nxt)
        stamp_next = sample_stamp_ns(k + 1, self.T_s)
        cmds, lead = [], []
        for t, c, p in zip(self._out_topics, self._out_codecs, self._pubs):
            if t.name not in self.source.ahead:
                cmds.append((p, c.encode(now, stamp)))
                continue
            if first:
                lead.append((p, c.encode(now, stamp)))
            lead.append((p, c.encode(nxt, stamp_next)))
        sent = cmds + lead  # the commands of sample k first (the plant needs them by its next tick), then the lead
        self._send(sent)
        self._record_sample(stamp, t_arr, sent)


def main(argv: Optional[List[str]] = None) -> int:
    return run_node(GaitNode, argv)


if __name__ == "__main__":
    sys.exit(main())
