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
files.
"""
from __future__ import annotations

import sys
from typing import Any, Dict, List, Optional

from sea_control.contract import sample_index
from sea_control.nodes.base import _ros_args_overrides, run_node
from sea_control.nodes.sampling import Input, SampleNode
from sea_control.nodes import sources
from sea_control.params import ParamSpec, ParamTable

TRAJECTORY = ParamSpec("trajectory", "osl_walking_perturbation", "reference schedule", "", choices=tuple(sources.TRAJECTORIES), read_only=True)


class GaitNode(SampleNode):
    NODE_NAME = "gait_trajectory"

    def make_table(self) -> ParamTable:
        self.trajectory = str(self.declare_early(TRAJECTORY))
        t = sources.table(self.trajectory)
        return ParamTable(self.NODE_NAME, [TRAJECTORY] + list(t.specs), t.checks)

    def section(self, name: str) -> Dict[str, Any]:
        """Raw values of another node's section from the same params files (``/**`` first)."""
        ov = _ros_args_overrides(self._argv, name)
        out = dict(ov["**"])
        out.update(ov["node"])
        return out

    def configure(self, v: Dict[str, Any]) -> None:
        self.source = sources.build(self.trajectory, v, self.section)
        self.T_s = self.source.T_s
        self.setup_io([Input(self.source.trigger)], list(self.source.topics))

    def compute(self, stamp_ns: int, x: Dict[str, float]) -> Dict[str, float]:
        return self.source.at(sample_index(stamp_ns, self.T_s))


def main(argv: Optional[List[str]] = None) -> int:
    return run_node(GaitNode, argv)


if __name__ == "__main__":
    sys.exit(main())
