"""``dob``: the disturbance observer of either plant as a node.

``model`` (read-only) ``rfsea_linkage``: the RFSEA force loop
:class:`sea_control.core.force_control.ForceController` (P + FF + force DOB
(8)-(10)): ``tau_m = force.update(F_d, F_s)`` on ``/rfsea/motor_command``.

``model`` ``osl_testbed`` (default): the OSL discrete DOB (17)-(21).

Thin adapter around :class:`sea_control.core.dob.DisturbanceObserver`
(parameters: its table, section ``dob``). Per sample k, as
:class:`sea_control.experiments.osl_loop.OSLLoop` does:
``V^_d = dob.update(phi_a, phi_j, V_des)`` and ``V_a = V_des - V^_d``, published
on ``/osl/motor_command`` (both V_a and V^_d).

Stability check: at start and on every runtime change, the loop
(nominal plant with the DOB's ``latency_samples``, this DOB, the FSF of the
``fsf_controller`` section) must be predicted stable by
:func:`sea_control.core.dob_stability.require_stable`; otherwise the value is
rejected with the predicted pole magnitude. The node knows the FSF from the
``fsf_controller`` section of the same params files (or, for an fsf_controller started
before it, asks it once: :class:`~sea_control.nodes.peer_params.PeerSnapshot`) and follows its
runtime changes on ``/parameter_events``; when one of them makes the loop with this
DOB predicted unstable, the DOB switches itself off (``enabled`` = false) and
says why (:meth:`DOBNode._on_param_event`). The controller side never knows the true
plant, so the check is on the nominal one (the offline experiments check the
true plant as well).
"""
from __future__ import annotations

import sys
from typing import Any, Dict, List, Optional

from sea_control.nodes.cli_args import node_section
from sea_control.nodes.peer_params import PeerSnapshot
from sea_control.nodes.runner import run_node
from sea_control.nodes.sampling import Input, SampleNode
from sea_control.params import ParamError, ParamSpec, ParamTable


MODEL = ParamSpec("model", "osl_testbed", "plant model: osl_testbed (voltage DOB (17)-(21)) or rfsea_linkage (force DOB (8)-(10))",
                  choices=("osl_testbed", "rfsea_linkage"), read_only=True)


class DOBNode(SampleNode):
    NODE_NAME = "dob"

    def make_table(self) -> ParamTable:
        self.model = str(self.declare_early(MODEL))
        if self.model == "rfsea_linkage":
            from sea_control.core.force_control import force_table

            t = force_table()
        else:
            from sea_control.core.dob import dob_table

            t = dob_table()
        return ParamTable(self.NODE_NAME, [MODEL] + list(t.specs), t.checks)

    def _fsf_values(self) -> Dict[str, Any]:
        from sea_control.core.fsf import fsf_table

        t = fsf_table()
        base = node_section(getattr(self, "_argv", sys.argv), "fsf_controller", set(t.names()))
        # what fsf_controller's events and answer brought: the FSF's parameters only (its events also
        # carry use_sim_time and its common node parameters, which the PeerSnapshot leaves out)
        base.update(getattr(self, "_fsf_changes", {}))
        return t.resolve(base=base)

    def _check(self, values: Dict[str, Any]) -> None:
        from sea_control.core.dob_stability import require_stable_nominal

        require_stable_nominal(self._fsf_values(), values, "dob.latency_samples (the loop latency this DOB assumes)")

    def _core_values(self, v: Dict[str, Any]) -> Dict[str, Any]:
        if self.model == "rfsea_linkage":
            from sea_control.core.force_control import force_table as table
        else:
            from sea_control.core.dob import dob_table as table
        names = set(table().names())
        return {k: val for k, val in v.items() if k in names}

    def configure(self, v: Dict[str, Any]) -> None:
        from rcl_interfaces.msg import ParameterEvent

        from sea_control.core.dob import DisturbanceObserver

        from sea_control.core.fsf import fsf_table

        self._fsf_changes: Dict[str, Any] = {}
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_param_event, self.qos("/parameter_events"))
        if self.model == "rfsea_linkage":
            from sea_control.core.force_control import ForceController

            self.core = ForceController(self._core_values(v))
            self.setup_io([Input("/rfsea/measurement"), Input("/rfsea/force_command")], ["/rfsea/motor_command"])
            return
        self._fsf_snapshot = PeerSnapshot(self, "fsf_controller", fsf_table().names(), self._fsf_update)

        self.core = DisturbanceObserver(self._core_values(v), stability_check=lambda vals: self._check(vals))
        self.setup_io([Input("/osl/measurement"), Input("/osl/voltage_desired")], ["/osl/motor_command"])

    def _on_param_event(self, ev: Any) -> None:
        """Follow fsf_controller's parameters (:meth:`_fsf_values` takes the FSF's among them).

        fsf_controller checks its own loop, not this DOB's: a change it accepted (e.g. K_k = 1, B_k = 6.3
        with the paper's 10 Hz / 0.7 DOB at 4 samples of latency) can make the loop with this DOB
        predicted unstable. Then this DOB switches itself off (``enabled`` = false, through its own
        parameter: logged, counted as ``unstable_loop``, an ERROR in /diagnostics, in the bag's
        parameter events), which leaves the FSF loop fsf_controller checked; setting ``enabled`` true
        again is checked against the FSF as it is then."""
        if self.model == "osl_testbed":
            self._fsf_snapshot.on_event(ev)

    def _fsf_update(self, values: Dict[str, Any]) -> None:
        """fsf_controller's values, from its events or from the snapshot of an fsf_controller started
        before this node (:class:`~sea_control.nodes.peer_params.PeerSnapshot`): the loop is checked
        again when one of its FSF parameters differs from what this node knew."""
        before = self._fsf_values()
        changed = [f"{k} = {v!r}" for k, v in values.items() if before.get(k) != v]
        self._fsf_changes.update(values)
        if changed and self.values["enabled"]:
            self._recheck(", ".join(changed))

    def _recheck(self, what: str) -> None:
        from rclpy.parameter import Parameter

        try:
            self._check(self._core_values(self.values))
        except ParamError as e:
            self.faults.raise_("unstable_loop", f"fsf_controller {what}: {e}")
            self.get_logger().error(f"fsf_controller changed {what}, which makes the loop with this DOB predicted "
                                    f"unstable ({e}): the DOB switches itself off (dob.enabled = false)")
            r = self.set_parameters([Parameter("enabled", value=False)])[0]
            if not r.successful:  # pragma: no cover - enabled = false is always stable for the DOB
                self.get_logger().error(f"could not switch the DOB off: {r.reason}")

    def apply_params(self, changes: Dict[str, Any], values: Dict[str, Any]) -> None:
        ch = {k: v for k, v in changes.items() if k in self._core_values(values)}
        if ch:
            self.core.set_params(ch)  # runs the stability check; ParamError changes nothing

    def compute(self, stamp_ns: int, x: Dict[str, float]) -> Dict[str, float]:
        if self.model == "rfsea_linkage":
            tau_cmd = self.core.update(x["F_d"], x["F_s"])
            return {"tau_m_cmd": tau_cmd, "d_hat": self.core.d_hat}
        V_des = x["V_des"]
        V_hat = self.core.update(x["phi_a"], x["phi_j"], V_des)
        return {"V_a": V_des - V_hat, "V_d_hat": V_hat}


def main(argv: Optional[List[str]] = None) -> int:
    return run_node(DOBNode, argv)


if __name__ == "__main__":
    sys.exit(main())
