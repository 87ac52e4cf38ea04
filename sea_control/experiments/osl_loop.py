"""Offline closed loop of the OSL testbed: a composition of the per-sample components.

Paper 001 (Harris et al., RA-L 2024), Fig. 2. Per sample k (docs/ARCHITECTURE.md):

1. ``y_k = plant.measure()`` (quantised, noisy encoders);
2. ``V_ff`` from the feedforward (13)-(16) when a reference is given;
3. ``V_c = fsf.update(y_k, refs)`` (22)-(23), on the d-step prediction if enabled;
4. ``V_des = V_ff + V_c``; ``V^_d = dob.update(phi_a, phi_j, V_des)`` (21);
5. ``V_cmd = V_des - V^_d``; the FSF predictor keeps V_des (see :meth:`OSLLoop.run`);
6. ``plant.step(V_cmd, theta_j(t_{k+1}))``: the environment imposes theta_j.

The values passed are the float64 values the ROS graph passes, in the same
order. The measured spring torque and joint angle follow (3)-(4) from the
encoders: tau_s = K_s (phi_j - phi_a) / N, theta_j = phi_j / N.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Dict, Mapping, Optional, Tuple

import numpy as np

from sea_control.core.dob import DisturbanceObserver, dob_table
from sea_control.core.dob_stability import require_stable, spectral_radius
from sea_control.core.fsf import FSFController, fsf_table
from sea_control.params import ParamError, ParamTable, load_params_file
from sea_control.share import config_path
from sea_sim.osl_testbed import OSLTestbed, plant_table

Array = np.ndarray
#: reference(t_k) -> (phi_j_des, phi_j_dot_des, phi_a_des, phi_a_dot_des, V_ff): motor frame, the
#: desired values at t_k + fsf.reference_lead_samples T_s (where the FSF acts), V_ff to issue at t_k
Reference = Callable[[float], Tuple[float, float, float, float, float]]


@dataclass
class OSLLoop:
    """Plant + FSF + DOB composed per sample.

    Parameters
    ----------
    plant : OSLTestbed
    fsf : FSFController
    dob : DisturbanceObserver
    """

    plant: OSLTestbed
    fsf: FSFController
    dob: DisturbanceObserver
    _ran: bool = field(default=False, init=False, repr=False)

    @classmethod
    def build(cls, params: Mapping[str, Mapping[str, Any]], seed: int = 0, check: bool = True) -> "OSLLoop":
        """From resolved sections ``plant_sim``, ``fsf_controller``, ``dob``.

        With ``check``, a loop predicted unstable raises ParamError (reason:
        the predicted pole magnitude) before anything is simulated.
        """
        loop = cls(OSLTestbed(params["plant_sim"], seed=seed), FSFController(params["fsf_controller"]),
                   DisturbanceObserver(params["dob"]))
        if check:
            loop.require_stable()
        return loop

    def _b_extra(self) -> float:
        p = self.plant.params
        return float(p["friction.viscous_nms"]) if p["enable.viscous"] else 0.0

    def spectral_radius(self) -> float:
        """Largest closed-loop pole magnitude of this loop (true plant, its latency)."""
        return spectral_radius(self.plant.true, self.plant.params["latency_samples"], self.fsf, self.dob, self._b_extra())

    def require_stable(self) -> float:
        return require_stable(self.plant.true, self.plant.params["latency_samples"], self.fsf, self.dob,
                              self._b_extra(), where="dob")

    def reset(self) -> None:
        """Plant, FSF and DOB back to their state after :meth:`build` (a following run is bit-identical to a fresh loop's)."""
        self.plant.reset()
        self.fsf.reset()
        self.dob.reset()
        self._ran = False

    def run(self, t_end: float, theta_j_fn: Callable[[float], float], reference: Optional[Reference] = None,
            diverge_rad: float = 500.0, dob_in_prediction: bool = False,
            theta_j_dot_fn: Optional[Callable[[float], float]] = None) -> Dict[str, Array]:
        """Simulate [0, t_end) and return the sampled signals.

        Once per :meth:`reset`: a second call raises RuntimeError (its time base would restart
        at 0 while the plant, FIFO, DOB and predictor went on from the first run's end).

        Parameters
        ----------
        t_end : float, s
        theta_j_fn : callable
            Joint angle imposed by the environment motor, theta_j(t) [rad].
        reference : callable, optional
            Desired trajectory and feedforward (see :data:`Reference`); None:
            regulate about zero (frequency-response test).
        diverge_rad : float
            Stop early (``diverged`` = 1) if |phi_a| exceeds this [rad, motor frame].
        theta_j_dot_fn : callable, optional
            The imposed joint rate theta_j'(t) [rad/s], passed to the environment
            motor with its position command (default: the plant estimates it).
        dob_in_prediction : bool
            Record V_cmd = V_des - V^_d (the voltage issued) in the FSF predictor
            instead of V_des = V_ff + V_c. Default False: the DOB makes the true
            plant act like the nominal model driven by V_des, so the prediction
            on the nominal model must be driven by V_des; feeding it the friction
            compensation as well predicts motion that friction cancels (on the
            calibrated testbed this raises the 0.5 Hz magnitude error from about
            2 % to 26 %). The FSF records V_c + V_ff itself, so the default needs
            no extra step and the ROS graph (fsf_controller -> dob) does the same.

        Returns
        -------
        dict of arrays
            t, theta_j, tau_s (measured, from the encoders), theta_a, V_cmd, V_hat,
            tau_s_true, theta_j_true; and scalar ``diverged`` (0/1).
        """
        if self._ran:
            raise RuntimeError("OSLLoop.run: this loop has run already: call reset() first (or build a new loop)")
        self._ran = True
        plant, fsf, dob = self.plant, self.fsf, self.dob
        T = plant.T_s
        n = int(round(t_end / T))
        N = plant.nominal.N
        K_s = plant.nominal.K_s
        pred = fsf.predictor
        out = {k: np.zeros(n) for k in ("t", "theta_j", "tau_s", "theta_a", "V_cmd", "V_hat", "tau_s_true")}
        diverged = 0
        for k in range(n):
            t = k * T
            m = plant.measure()
            if reference is None:
                V_ff, pa, pad, pj, pjd = 0.0, 0.0, 0.0, 0.0, 0.0
            else:
                pj, pjd, pa, pad, V_ff = reference(t)             # already led by fsf.reference_lead_samples
            V_c = fsf.update(m, pa, pj, pad, pjd, V_ff)
            V_des = V_ff + V_c
            V_hat = dob.update(m.phi_a, m.phi_j, V_des)
            V_cmd = V_des - V_hat
            if pred is not None and dob_in_prediction:
                pred.replace_last(V_cmd)
            out["t"][k] = t
            out["theta_j"][k] = m.phi_j / N
            out["theta_a"][k] = m.phi_a / N
            out["tau_s"][k] = K_s * (m.phi_j - m.phi_a) / N
            out["V_cmd"][k] = V_cmd
            out["V_hat"][k] = V_hat
            out["tau_s_true"][k] = plant.truth()["tau_s"]
            plant.step(V_cmd, theta_j_fn(t + T), None if theta_j_dot_fn is None else theta_j_dot_fn(t + T))
            if not abs(m.phi_a) < diverge_rad:
                diverged = 1
                for key in out:
                    out[key] = out[key][: k + 1]
                break
        out["diverged"] = np.array(diverged)
        return out


def _with_defaults(table: ParamTable, values: Mapping[str, Any]) -> ParamTable:
    """Copy of ``table`` whose defaults are ``values`` (validated by the table)."""
    resolved = table.resolve(base={k: v for k, v in values.items() if k in table})
    specs = [replace(s, default=resolved[s.name]) for s in table.specs]
    return ParamTable(table.section, specs, table.checks)


def osl_tables(extra: Optional[Mapping[str, ParamTable]] = None) -> Dict[str, ParamTable]:
    """Sections ``plant_sim``, ``fsf_controller``, ``dob`` with defaults from ``config/osl_testbed.yaml``.

    The testbed file holds the calibrated plant (the default scenario); an
    experiment's own ``config/<NAME>.yaml`` and ``--set`` override it.
    """
    base = {"plant_sim": plant_table(), "fsf_controller": fsf_table(), "dob": dob_table()}
    try:
        doc = load_params_file(config_path("osl_testbed"))
    except (FileNotFoundError, ParamError):
        doc = {}
    shared = doc.get("**", {})
    out: Dict[str, ParamTable] = {}
    for name, t in base.items():
        vals = {k: v for k, v in shared.items() if k in t}
        vals.update({k: v for k, v in doc.get(name, {}).items() if k in t})
        out[name] = _with_defaults(t, vals)
    out.update(extra or {})
    return out


def osl_configurations(params: Mapping[str, Mapping[str, Any]]) -> Dict[str, Dict[str, Dict[str, Any]]]:
    """``dob_off``, ``dob_paper`` and ``dob_on`` (resolved section dicts) of an OSL experiment.

    ``dob_on`` is ``params`` as given (our design), with ``dob``/``fsf_controller``
    ``latency_samples`` and ``dob.v_supply`` set to the plant's when
    ``experiment.design_for_plant_latency``; ``dob_off`` is the paper's FSF on the
    measured state without a DOB; ``dob_paper`` adds the paper's DOB (21) at
    ``experiment.paper_f_q_hz`` / ``paper_zeta``. Only ``dob_on`` unless
    ``experiment.run_paper_configs``. A ``latency_samples`` set away from its
    default and from the plant's while ``design_for_plant_latency`` is on would
    be overridden silently, so it is rejected (ParamError with the reason); so is
    a ``dob.v_supply`` away from its default and from the plant's.
    """
    base = copy.deepcopy({k: dict(v) for k, v in params.items()})
    ex = base["experiment"]
    d = base["plant_sim"]["latency_samples"]
    if ex["design_for_plant_latency"]:
        for sec, table in (("fsf_controller", fsf_table()), ("dob", dob_table())):
            got = base[sec]["latency_samples"]
            if got not in (table["latency_samples"].default, d):
                raise ParamError(f"{sec}.latency_samples = {got} conflicts with experiment.design_for_plant_latency = "
                                 f"true, which designs for the plant's latency_samples = {d}: set "
                                 f"experiment.design_for_plant_latency=false to design for another latency")
        v_plant, v_dob = base["plant_sim"]["v_supply"], base["dob"]["v_supply"]
        if v_dob not in (dob_table()["v_supply"].default, v_plant):
            raise ParamError(f"dob.v_supply = {v_dob} conflicts with experiment.design_for_plant_latency = true, which "
                             f"designs for the plant's v_supply = {v_plant} V: set plant_sim.v_supply instead, or "
                             f"experiment.design_for_plant_latency=false")
        base["dob"]["latency_samples"] = d
        base["fsf_controller"]["latency_samples"] = d
        base["dob"]["v_supply"] = v_plant
    if not ex["run_paper_configs"]:
        return {"dob_on": base}
    off = copy.deepcopy(base)
    off["fsf_controller"]["predictor.enable"] = False
    off["dob"]["enabled"] = False
    pap = copy.deepcopy(off)
    pap["dob"].update({"enabled": True, "variant": "paper", "f_q_hz": ex["paper_f_q_hz"], "zeta": ex["paper_zeta"],
                       "q_dc": 1.0})
    return {"dob_off": off, "dob_paper": pap, "dob_on": base}


def record_effective(params: Mapping[str, Dict[str, Any]], cfgs: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> None:
    """Write the values ``osl_configurations`` set for ``dob_on`` back into ``params`` (in place).

    So the ``parameters`` of ``summary.json`` are the effective ones (e.g. the
    plant's latency_samples, not the table default the design was overridden from).
    """
    on = cfgs["dob_on"]
    for sec in ("fsf_controller", "dob"):
        params[sec].update({k: v for k, v in on[sec].items() if params[sec].get(k) != v})
