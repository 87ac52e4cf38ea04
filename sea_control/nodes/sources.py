"""Reference sources of ``gait_trajectory``: what the node publishes for sample k.

A source maps the sample time t_k = k T_s to the symbols of the model's
reference topics, computing exactly the floats the offline loop computes
(same functions, same arguments, same order). No rclpy import.

OSL (``/osl/reference`` + ``/osl/environment_command``), as
:meth:`sea_control.experiments.osl_loop.OSLLoop.run` evaluates them:
``reference(t)`` (desired state already led by ``fsf.reference_lead_samples``,
V_ff to issue at t) and ``theta_j_fn(t + T)`` for the environment motor.
"""
from __future__ import annotations

from typing import Any, Callable, Dict, Mapping, Optional, Tuple

from sea_control.params import ParamSpec, ParamTable

Reference = Callable[[float], Tuple[float, float, float, float, float]]


def zero_theta(t: float) -> float:
    return 0.0


class OSLSource:
    """OSL references from ``theta_j_fn(t)`` and an optional ``reference(t)``."""

    model = "osl_testbed"
    topics = ("/osl/reference", "/osl/environment_command")
    ahead = ("/osl/reference",)  # real time: published one sample ahead (gait_trajectory)
    trigger = "/osl/measurement"

    def __init__(self, T_s: float, N: float, d: int, theta_j_fn: Callable[[float], float],
                 reference: Optional[Reference] = None, t_end: float = 0.0) -> None:
        self.T_s, self.N, self.d = T_s, N, d
        self.theta_j_fn, self.reference, self.t_end = theta_j_fn, reference, t_end

    def at(self, k: int) -> Dict[str, float]:
        T = self.T_s
        t = k * T
        if self.reference is None:
            V_ff, pa, pad, pj, pjd = 0.0, 0.0, 0.0, 0.0, 0.0
        else:
            pj, pjd, pa, pad, V_ff = self.reference(t)      # already led by fsf.reference_lead_samples
        return {"phi_a_des": pa, "phi_j_des": pj, "phi_a_dot_des": pad, "phi_j_dot_des": pjd, "V_ff": V_ff,
                "theta_j_cmd": self.theta_j_fn(t + T)}

    def n_steps(self) -> int:
        return int(round(self.t_end / self.T_s))


# ---- registry -------------------------------------------------------------------
def _osl_lead(fsf_section: Mapping[str, Any]) -> int:
    from sea_control.core.fsf import fsf_table

    t = fsf_table()
    v = t.resolve(base={k: val for k, val in fsf_section.items() if k in t})
    return int(v["latency_samples"]) if v["predictor.enable"] else 0


def _osl_zero_table() -> ParamTable:
    from sea_control.core.osl_model import nominal_specs

    return ParamTable("gait_trajectory", list(nominal_specs()))


def _osl_zero(values: Mapping[str, Any], section: Callable[[str], Dict[str, Any]]) -> OSLSource:
    from sea_control.core.osl_model import params_from

    p = params_from(dict(values))
    return OSLSource(p.T_s, p.N, _osl_lead(section("fsf_controller")), zero_theta)


def _osl_fr_table() -> ParamTable:
    from sea_control.core.osl_model import nominal_specs
    from sea_control.experiments.osl_frequency_response import experiment_table

    e = experiment_table()
    return ParamTable("gait_trajectory", list(nominal_specs()) + list(e.specs), e.checks)


def _osl_fr(values: Mapping[str, Any], section: Callable[[str], Dict[str, Any]]) -> OSLSource:
    """The wavelet schedule of :func:`sea_control.experiments.osl_frequency_response.frequency_response`."""
    from sea_control.core.freq_id import experiment_schedule, wavelet_signal
    from sea_control.core.osl_model import params_from

    ex = values
    p = params_from(dict(values))
    sched = experiment_schedule(ex)
    amp = ex["amplitude_rad"]
    return OSLSource(p.T_s, p.N, _osl_lead(section("fsf_controller")), lambda t: wavelet_signal(t, sched, amp),
                     None, sched[-1].t1 + 0.1)


def _osl_walk_table() -> ParamTable:
    from sea_control.core.gait import gait_table
    from sea_control.core.osl_model import nominal_specs
    from sea_control.experiments.osl_walking_perturbation import experiment_table

    e, g = experiment_table(), gait_table()
    lat = ParamSpec("plant_latency_samples", 1, "the plant's loop latency d (plant_sim.latency_samples): V_ff[k + d] is issued at k",
                    "samples", 1, 50, read_only=True)
    return ParamTable("gait_trajectory", list(nominal_specs()) + [s for s in g.specs if s.name not in ("nominal.T_s",)]
                      + [s for s in e.specs if s.name not in g] + [lat], tuple(g.checks) + tuple(e.checks))


def _osl_fsf(section: Callable[[str], Dict[str, Any]]) -> Any:
    from sea_control.core.fsf import FSFController, fsf_table

    t = fsf_table()
    return FSFController(t.resolve(base={k: v for k, v in section("fsf_controller").items() if k in t}))


def _osl_walk(values: Mapping[str, Any], section: Callable[[str], Dict[str, Any]]) -> OSLSource:
    """The references of :func:`sea_control.experiments.osl_walking_perturbation.walking_run`, built the same way
    (the FSF's reference lead from the ``fsf_controller`` section of the same params files)."""
    import numpy as np

    from sea_control.core.feedforward import ModelInversionFF
    from sea_control.core.gait import gait_table
    from sea_control.core.osl_model import params_from
    from sea_control.experiments.osl_walking_perturbation import desired_trajectory, walking_gait

    gp = {k: v for k, v in values.items() if k in gait_table()}
    gait = walking_gait(gp)                                # pulses on the odd strides, as walking_run
    p = params_from(dict(values))
    T, N, K_s = p.T_s, p.N, p.K_s
    Tst = float(gp["stride_period_s"])
    n = int(round(int(values["strides"]) * Tst / T))
    d = int(values["plant_latency_samples"])
    tk = np.arange(n + d + 3) * T
    lead = float(_osl_fsf(section).reference_lead_samples) * T

    fade = float(values["fade_in_s"])

    def desired(times: Any) -> Tuple[Any, ...]:                   # the experiment's faded-in reference
        return desired_trajectory(gait, times, fade)

    th, thd, tau, taud, pulse = desired(tk)
    V_ff, _ = ModelInversionFF(p).trajectory(tau, taud, th, thd)
    thL, thdL, tauL, taudL, _ = desired(tk + lead) if lead > 0 else (th, thd, tau, taud, pulse)
    phi_j_des, phi_j_dot_des = N * thL, N * thdL
    phi_a_des = N * (thL - tauL / K_s)
    phi_a_dot_des = N * (thdL - taudL / K_s)
    env = th + pulse
    dT = 1.0 / T

    def reference(t: float) -> Tuple[float, float, float, float, float]:
        k = min(int(round(t * dT)), len(tk) - 1)
        kv = min(k + d, len(tk) - 1)
        return phi_j_des[k], phi_j_dot_des[k], phi_a_des[k], phi_a_dot_des[k], V_ff[kv]

    return OSLSource(T, N, 0, lambda t: env[min(int(round(t * dT)), len(env) - 1)], reference, n * T)


RFSEA_RUNS = ("increasing", "decreasing", "unloaded", "calibration")


class RFSEASource:
    """RFSEA reference of one ``rfsea_mass_estimation`` run (its :class:`Scenario`), as
    ``simulate`` builds it: ``sc.reference(t)``, the estimation windows (lowest points
    and the initial move) and the impedance windows (lowest points)."""

    model = "rfsea_linkage"
    topics = ("/rfsea/reference",)
    ahead = ("/rfsea/reference",)
    trigger = "/rfsea/measurement"

    def __init__(self, T_s: float, sc: Any, half_width_s: float) -> None:
        from sea_control.core.gating import WindowGate

        self.T_s, self.sc = T_s, sc
        self.est_win = WindowGate(sc.centres, half_width_s, [(0.0, sc.T0)])
        self.imp_win = WindowGate(sc.centres, half_width_s)
        self.t_end = sc.t_end

    def at(self, k: int) -> Dict[str, float]:
        t = k * self.T_s
        th, thd, thdd = self.sc.reference(t)
        return {"theta_r": th, "theta_r_dot": thd, "theta_r_ddot": thdd,
                "estimation_window": 1.0 if self.est_win.update(t) else 0.0,
                "impedance_window": 1.0 if self.imp_win.update(t) else 0.0}

    def n_steps(self) -> int:
        return int(round(self.t_end / self.T_s))


def _rfsea_table() -> ParamTable:
    from sea_control.core.gating import gating_specs
    from sea_control.core.rfsea_model import rfsea_nominal_specs
    from sea_control.experiments.rfsea_mass_estimation import experiment_table

    e = experiment_table()
    run = ParamSpec("run", "increasing", "which run of rfsea_mass_estimation: loads increasing, decreasing, "
                    "unloaded (0 kg, as many sections) or calibration (the reference mass)", choices=RFSEA_RUNS, read_only=True)
    return ParamTable("gait_trajectory", list(rfsea_nominal_specs()) + list(e.specs) + gating_specs()[:1] + [run], e.checks)


def rfsea_scenario(values: Mapping[str, Any]) -> Any:
    """The :class:`~sea_control.experiments.rfsea_scenario.Scenario` of ``values['run']``."""
    from sea_control.experiments.rfsea_mass_estimation import _scenario

    run = values["run"]
    if run == "calibration":
        masses = [values["calibration_mass_kg"]]
    elif run == "unloaded":
        masses = [0.0] * max(len(values["loads_increasing"]), len(values["loads_decreasing"]))
    else:
        masses = list(values[f"loads_{run}"])
    return _scenario(values, masses)


def _rfsea(values: Mapping[str, Any], section: Callable[[str], Dict[str, Any]]) -> RFSEASource:
    from sea_control.core.rfsea_model import params_from

    return RFSEASource(params_from(dict(values)).T_s, rfsea_scenario(values), float(values["gating.half_width_s"]))


TRAJECTORIES: Dict[str, Tuple[Callable[[], Any], Callable[..., Any]]] = {
    "osl_walking_perturbation": (_osl_walk_table, _osl_walk),
    "rfsea_mass_estimation": (_rfsea_table, _rfsea),
    "osl_zero": (_osl_zero_table, _osl_zero),
    "osl_frequency_response": (_osl_fr_table, _osl_fr),
}


def table(name: str) -> Any:
    return TRAJECTORIES[name][0]()


def build(name: str, values: Mapping[str, Any], section: Callable[[str], Dict[str, Any]]) -> Any:
    return TRAJECTORIES[name][1](values, section)
