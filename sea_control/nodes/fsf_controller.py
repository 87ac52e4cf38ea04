"""``fsf_controller``: the OSL full-state-feedback compliance law (22)-(23) as a node.

Thin adapter around :class:`sea_control.core.fsf.FSFController` (parameters:
its table, section ``fsf_controller``). Per sample k, exactly as
:class:`sea_control.experiments.osl_loop.OSLLoop` does:

- with ``dob_in_prediction`` (default false, as ``OSLLoop.run``), the previous total
  command V_a[k-1] (from ``/osl/motor_command``) replaces the last one the d-step
  predictor buffered (``replace_last``); by default the predictor keeps V_des;
- ``V_c = fsf.update(y_k, phi_a_des, phi_j_des, phi_a_dot_des, phi_j_dot_des, V_ff)``;
- publishes ``V_des = V_ff + V_c`` on ``/osl/voltage_desired``.

Runtime changes (K_k, B_k, p2_hz, ...) are validated by the table (design
exists, sampled loop stable) and by ``FSFController.set_params``, and apply at
the next sample. While a ``dob`` node (OSL, enabled) is in the graph, a change
is also refused when the loop with that DOB would be predicted unstable
(:meth:`FSFNode._check_with_dob`): the node knows the DOB from the ``dob``
section of its params files and follows the dob's changes on
``/parameter_events``, as the dob follows this node's (the dob also switches
itself off if a change it learns of makes its loop unstable). A dob started before this node is
asked once for its parameters (:class:`~sea_control.nodes.peer_params.PeerSnapshot`).
``latency_samples``, ``predictor.enable`` and ``predictor.offset_samples`` are read-only here (the core still takes them
offline): ``gait_trajectory`` leads its references by them, read from the same
params files at start, and would lead by the wrong number of samples after a change.
"""
from __future__ import annotations

import sys
from typing import Any, Dict, List, Optional

from sea_control.contract import sample_index
from sea_control.nodes.cli_args import node_section
from sea_control.nodes.peer_params import PeerSnapshot
from sea_control.nodes.runner import run_node
from sea_control.nodes.sampling import Input, SampleNode
from sea_control.params import ParamError, ParamSpec, ParamTable, read_only
from sea_sim.osl_testbed import OSLMeasurement as _OSLMeasurement


DOB_IN_PREDICTION = ParamSpec("dob_in_prediction", False, "the predictor records V_cmd = V_des - V^_d (from "
                              "/osl/motor_command) instead of V_des (OSLLoop.run's dob_in_prediction)", "", read_only=True)
#: The FSF parameters gait_trajectory leads its references by (sources._osl_lead, reference_lead_samples).
LEAD_PARAMS = ("latency_samples", "predictor.enable", "predictor.offset_samples")


class FSFNode(SampleNode):
    NODE_NAME = "fsf_controller"

    def make_table(self) -> ParamTable:
        from sea_control.core.fsf import fsf_table

        t = fsf_table()
        specs = read_only(t.specs, LEAD_PARAMS, " (read-only in the node: gait_trajectory leads its references by it)")
        return ParamTable(t.section, specs + [DOB_IN_PREDICTION], t.checks)

    def read_only_reason(self, name: str) -> str:
        if name in LEAD_PARAMS:
            return (f"{self.NODE_NAME}.{name} is read-only: gait_trajectory leads its references by latency_samples "
                    "(+ predictor.offset_samples with predictor.enable), read from the params file at start; set it there")
        return super().read_only_reason(name)

    def _dob_from_files(self) -> Dict[str, Any]:
        """The dob's values in this node's params files (``/**``, then ``dob:``; the DOB table's entries and ``model``)."""
        return node_section(getattr(self, "_argv", sys.argv), "dob", self._dob_names)

    def _on_param_event(self, ev: Any) -> None:
        """Follow the dob's parameters (its model, its table's entries)."""
        self._dob_snapshot.on_event(ev)

    def _dob_values(self, values: Dict[str, Any]) -> None:
        """The dob's values from its events or from the snapshot of a dob started before this node."""
        self._dob_known.update(values)

    def _check_with_dob(self, values: Dict[str, Any], changes: Dict[str, Any]) -> None:
        """ParamError when a dob (OSL, enabled) runs and the loop with it and the candidate FSF ``values``
        would be predicted unstable (the dob's own check on the nominal plant, with its latency)."""
        from sea_control.core.dob import dob_table
        from sea_control.core.dob_stability import require_stable_nominal

        known = dict(self._dob_known)
        if known.pop("model", "osl_testbed") != "osl_testbed" or "dob" not in self.get_node_names():
            return
        dv = dob_table().resolve(base=known)
        if not dv["enabled"]:
            return
        try:
            require_stable_nominal(self._core_values(values), dv, "dob.latency_samples (the loop latency the dob assumes)")
        except ParamError as e:
            what = ", ".join(f"{k} = {x!r}" for k, x in changes.items())
            raise ParamError(f"fsf_controller: {what} would make the loop with the running dob predicted unstable "
                             f"({e}); change the dob first (e.g. a lower f_q_hz) or set dob.enabled false") from None

    def configure(self, v: Dict[str, Any]) -> None:
        from rcl_interfaces.msg import ParameterEvent

        from sea_control.core.dob import dob_table
        from sea_control.core.fsf import FSFController

        self._dob_names = set(dob_table().names()) | {"model"}
        self._dob_known: Dict[str, Any] = self._dob_from_files()
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_param_event, self.qos("/parameter_events"))
        self._dob_snapshot = PeerSnapshot(self, "dob", self._dob_names, self._dob_values)

        self.core = FSFController(self._core_values(v))
        self.T_s = float(v["nominal.T_s"])
        self.setup_io([Input("/osl/measurement"), Input("/osl/reference"),
                       Input("/osl/motor_command", lag=1, initial={"V_a": 0.0, "V_d_hat": 0.0})],
                      ["/osl/voltage_desired"])
        self._first = True
        self._dob_in_pred = bool(v["dob_in_prediction"])

    def _core_values(self, v: Dict[str, Any]) -> Dict[str, Any]:
        from sea_control.core.fsf import fsf_table

        names = set(fsf_table().names())
        return {k: val for k, val in v.items() if k in names}

    def apply_params(self, changes: Dict[str, Any], values: Dict[str, Any]) -> None:
        ch = {k: v for k, v in changes.items() if k in self._core_values(values)}
        if ch:
            self._check_with_dob(values, ch)
            self.core.set_params(ch)

    def compute(self, stamp_ns: int, x: Dict[str, float]) -> Dict[str, float]:
        k = sample_index(stamp_ns, self.T_s)
        if self._dob_in_pred and self.core.predictor is not None and not self._first:
            self.core.predictor.replace_last(x["V_a"])
        self._first = False
        m = _OSLMeasurement(k * self.T_s, x["phi_a"], x["phi_j"], x["phi_a_dot"], x["phi_j_dot"])
        V_ff = x["V_ff"]
        V_c = self.core.update(m, x["phi_a_des"], x["phi_j_des"], x["phi_a_dot_des"], x["phi_j_dot_des"], V_ff)
        return {"V_des": V_ff + V_c}


def main(argv: Optional[List[str]] = None) -> int:
    return run_node(FSFNode, argv)


if __name__ == "__main__":
    sys.exit(main())
