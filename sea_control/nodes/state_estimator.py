"""``state_estimator``: RFSEA Kalman estimation (20)-(22) and load-mass estimation (24)-(30).

Thin adapter, per sample k exactly as
:meth:`sea_control.experiments.rfsea_loop.RFSEALoop.step` with the
``rfsea_mass_estimation`` hooks:

- ``e = estimator.update(y_k, tau_m[k-1], K_s y_k.x_s)`` (``kind``: kalman or the
  low-pass baseline; tau_m[k-1] is the torque in effect before sample k, y_0's at k = 0);
- ``active = estimation_window and EstimationGate(excitation check)``;
- ``m_hat = mass.update(theta, theta_ddot, tau_L, active)`` with ``estimator``
  one of ``rls``, ``lms``, ``nlms`` (or ``none``: m_hat = ``impedance.m_ref``,
  the run "without estimation").

Parameters: the ``state_estimator`` section (nominal model, geometry, filters)
plus ``estimator``, ``tau_scale`` (torque-chain calibration, see
``rfsea_mass_estimation``), the ``mass_estimator.*`` and ``gating.*`` specs.
``kind`` is read-only (the filter state cannot carry over to the other
estimator). At run time a change of the active filter's parameters
(``motor.*``, ``spring.*`` for kalman, ``lowpass.*`` for lowpass) goes to its
``set_params``; one of the other filter's is refused with that reason (a
params file may set both at start).
"""
from __future__ import annotations

import sys
from typing import Any, Dict, List, Optional

from sea_control.contract import sample_index
from sea_control.nodes.runner import run_node
from sea_control.nodes.sampling import Input, SampleNode
from sea_control.params import ParamError, ParamSpec, ParamTable, read_only

ESTIMATOR = ParamSpec("estimator", "rls", "load-mass estimator: rls (24)-(30), lms, nlms, or none (m_hat = impedance.m_ref)",
                      choices=("rls", "lms", "nlms", "none"))
EXTRA = [
    ParamSpec("tau_scale", 1.0, "torque-chain calibration factor on tau_L (m_ref calibration, see rfsea_mass_estimation)", "", 0.1, 10.0),
    ParamSpec("impedance.m_ref", 0.0, "m_ref (33): the mass reported when estimator = none", "kg", 0.0, 100.0),
]
#: The parameters of each filter ``kind`` (name prefixes).
FILTER_PARAMS = {"kalman": ("motor.", "spring."), "lowpass": ("lowpass.",)}


def filter_of(name: str) -> Optional[str]:
    """The filter ``kind`` that parameter ``name`` belongs to, or None."""
    return next((k for k, pre in FILTER_PARAMS.items() if name.startswith(pre)), None)


class _Meas:
    __slots__ = ("t", "theta_m", "x_s", "F_s", "tau_m", "saturated")

    def __init__(self, t: float, theta_m: float, x_s: float, F_s: float, tau_m: float) -> None:
        self.t, self.theta_m, self.x_s, self.F_s, self.tau_m, self.saturated = t, theta_m, x_s, F_s, tau_m, False


class StateEstimatorNode(SampleNode):
    NODE_NAME = "state_estimator"

    def make_table(self) -> ParamTable:
        from sea_control.core.gating import gating_specs
        from sea_control.core.mass_estimation import estimator_specs
        from sea_control.experiments.rfsea_loop import estimator_table_all

        t = estimator_table_all(self.NODE_NAME)
        specs = read_only(t.specs, ["kind"], " (read-only: the filter state cannot carry over to the other estimator)")
        return ParamTable(self.NODE_NAME, specs + [ESTIMATOR] + EXTRA + estimator_specs() + gating_specs(), t.checks)

    def read_only_reason(self, name: str) -> str:
        if name == "kind":
            return (f"{self.NODE_NAME}.kind is read-only: the filter state cannot carry over to the other estimator; "
                    "set it in the params file before start")
        return super().read_only_reason(name)

    def _build(self, v: Dict[str, Any]) -> Dict[str, Any]:
        from sea_control.core.gating import EstimationGate, WindowGate
        from sea_control.core.kalman import KalmanEstimator
        from sea_control.core.linkage import geometry_from
        from sea_control.core.lowpass import LowPassEstimator
        from sea_control.core.mass_estimation import EstimatorConfig, config_from, make_estimator
        from sea_control.core.rfsea_model import params_from
        from sea_control.experiments.rfsea_loop import FixedMass

        if v["kind"] == "kalman":
            est: Any = KalmanEstimator({k: x for k, x in v.items() if k.startswith(("nominal.", "geometry.", "motor.", "spring."))})
        else:
            est = LowPassEstimator({k: x for k, x in v.items() if k.startswith(("lowpass.", "nominal.", "geometry."))})
        geo = geometry_from(v)
        method = str(v["estimator"])
        if method == "none":
            mass: Any = FixedMass(float(v["impedance.m_ref"]))
        else:
            cfg = config_from(v, r=geo.r, J_a0=geo.J_a, method=method)
            cfg = EstimatorConfig(**{**cfg.__dict__, "tau_scale": float(v["tau_scale"])}).checked()
            mass = make_estimator(method, cfg)
        # the windows come from /rfsea/reference (estimation_window); the gate here adds the excitation check
        gate = EstimationGate(WindowGate([], 1.0, [(-1e300, 1e300)]), v["gating.cos_min"], v["gating.tau_min"])
        return {"est": est, "mass": mass, "gate": gate, "T_s": params_from(v).T_s, "K_s": params_from(v).K_s}

    def configure(self, v: Dict[str, Any]) -> None:
        self.core = self._build(v)
        self.tau_prev: Optional[float] = None
        self.setup_io([Input("/rfsea/measurement"), Input("/rfsea/reference")], ["/rfsea/state_estimate"])

    def apply_params(self, changes: Dict[str, Any], values: Dict[str, Any]) -> None:
        """Mass-estimator and gate changes rebuild those (estimate restarts); the active filter's changes go
        to its set_params; the inactive filter's are refused (they would change nothing)."""
        kind = str(values["kind"])  # read-only
        other = [k for k in changes if filter_of(k) not in (None, kind)]
        if other:
            raise ParamError("; ".join(f"{self.NODE_NAME}.{k} is used only with kind = {filter_of(k)}; "
                                       f"this node runs kind = {kind} (read-only)" for k in other))
        filt = {k: x for k, x in changes.items() if filter_of(k) == kind}
        new = self._build(values)  # raises ParamError on an invalid estimator configuration
        if filt:
            self.core["est"].set_params(filt)
        if any(k.startswith(("mass_estimator.", "gating.", "tau_scale", "impedance.m_ref", "estimator")) for k in changes):
            self.core["mass"], self.core["gate"] = new["mass"], new["gate"]

    def compute(self, stamp_ns: int, x: Dict[str, float]) -> Dict[str, float]:
        c = self.core
        k = sample_index(stamp_ns, c["T_s"])
        t = k * c["T_s"]
        y = _Meas(t, x["theta_m"], x["x_s"], x["F_s"], x["tau_m"])
        tau_prev = y.tau_m if self.tau_prev is None else self.tau_prev
        e = c["est"].update(y, tau_prev, c["K_s"] * y.x_s)  # a refused sample raises here and changes nothing
        self.tau_prev = y.tau_m
        active = bool(x["estimation_window"] != 0.0) and c["gate"].update(t, e.theta, e.tau_L)
        m_hat = c["mass"].update(e.theta, e.theta_ddot, e.tau_L, active)
        return {"theta_hat": e.theta, "theta_dot_hat": e.theta_dot, "theta_ddot_hat": e.theta_ddot, "tau_L_hat": e.tau_L,
                "m_hat": m_hat, "estimation_active": 1.0 if active else 0.0, "theta_m_ddot_hat": e.theta_m_ddot,
                "x_s_ddot_hat": e.x_s_ddot}


def main(argv: Optional[List[str]] = None) -> int:
    return run_node(StateEstimatorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
