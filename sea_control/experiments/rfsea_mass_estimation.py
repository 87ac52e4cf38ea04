"""Experiment ``rfsea_mass_estimation``: Section IV, Figs. 9-10 of paper 000, offline.

Kim & Lee (IEEE Access 2019). Runs, all on the same true plant (mismatch and
unmodelled effects on, :mod:`sea_sim.rfsea_linkage`) in the closed loop of
:mod:`sea_control.experiments.rfsea_loop`:

1. *calibration* (``experiment.calibration``): a known reference mass
   ``calibration_mass_kg`` (not one of the test loads) does the initial move
   and ``cycles_per_load`` dips; the torque-chain scale
   ``tau_scale = m_cal / mean(window-end estimates)`` is applied to tau_L in the
   estimators and the impedance compensation afterwards;
2. *initial* (Fig. 9): for each of ``initial_masses`` the 3 s move from
   ``theta_init_deg`` to 0 deg with the estimator on throughout; error at 1.5 s
   and 2.0 s;
3. *increasing* / *decreasing* (Fig. 10): initial move, then per load two dips
   and one pause cycle (the load changes mid-pause); the estimator and the
   impedance input are gated to +-0.3 s around each lowest point. Once with
   the RLS in the loop (force FF (31) and compensation (32)-(33) use m_hat),
   once without estimation (m_hat = m_ref);
4. *unloaded*: the same timing with 0 kg, the path the others are compared with.

LMS and NLMS run passively on the signals the in-loop RLS saw (same theta,
theta'', tau_L, gate), at the paper-like step (Fig. 9's LMS time constant,
:func:`~sea_control.core.mass_estimation.lms_mu_for_time_constant`) and at the
best step of a grid, tuned on the increasing run.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from sea_control.core.gating import EstimationGate, WindowGate, gating_specs
from sea_control.core.impedance import ImpedanceConfig, ImpedanceModel, impedance_specs
from sea_control.core.linkage import geometry_from
from sea_control.core.mass_estimation import (EstimatorConfig, LMSMassEstimator, RLSMassEstimator, calibrate_tau_scale,
                                              config_from, estimator_specs, lms_mu_for_time_constant)
from sea_control.core.rfsea_model import params_from
from sea_control.experiments.rfsea_loop import FixedMass, RFSEALoop, loop_tables
from sea_control.jsonsafe import strict
from sea_control.experiments.rfsea_scenario import (Scenario, error_at, lowest_points, replay, window_end_errors,
                                                    window_end_values)
from sea_control.params import ParamError, ParamSpec, ParamTable

PAPER: Dict[str, Any] = {
    "initial": {"rls": {"err_pct_1p5s": 25.57, "err_pct_2p0s": 2.444}, "lms": {"err_pct_1p5s": 57.77, "err_pct_2p0s": 17.18}},
    "increasing": {"rls_err_pct": 1.726, "lms_err_pct": 38.97},
    "decreasing": {"rls_err_pct": 2.134, "lms_err_pct": 35.45},
    "note": "Section IV: Fig. 9 (initial estimate), Fig. 10 (load changes); lowest-point depths are only plotted",
}


def _masses_ok(v: Mapping[str, Any]) -> Optional[str]:
    for k in ("loads_increasing", "loads_decreasing"):
        if len(v[k]) < 1:
            return f"{k} is empty: expected at least one load mass"
    if not v["initial_masses"] or min(v["initial_masses"]) <= 0.0:
        return f"initial_masses = {v['initial_masses']}: expected masses > 0 kg (the error is relative)"
    return None


def _grids_ok(v: Mapping[str, Any]) -> Optional[str]:
    for k in ("lms_mu_grid", "nlms_mu_grid"):
        if len(v[k]) < 1:
            return f"experiment.{k} is empty: expected at least one step size to tune over"
    return None


def experiment_table() -> ParamTable:
    """Section ``experiment``: timing, loads, calibration and the LMS step sizes."""
    S = ParamSpec
    return ParamTable("experiment", [
        S("theta_init_deg", 30.0, "initial arm angle (positive down) before the move to 0 deg", "deg", -50.0, 55.0),
        S("initial_move_s", 3.0, "duration of the initial move to 0 deg (paper: 3 s; the errors at 1.5 / 2.0 s need that long, else '-')",
          "s", 0.5, 30.0),
        S("dip_deg", 40.0, "depth of each sinusoidal dip below horizontal (not printed; our choice)", "deg", 1.0, 55.0),
        S("period_s", 3.0, "period of the sinusoid (not printed; our choice)", "s", 0.7, 20.0),
        S("cycles_per_load", 2, "dips per load (paper: 2)", "", 1, 20),
        S("pause_cycles", 1, "pause cycles between loads, load changes mid-pause (paper: 1)", "", 1, 5),
        S("loads_increasing", [0.0, 2.5, 5.0, 7.5], "true plant masses, increasing run (paper: 0/2.5/5/7.5)", "kg", 0.0, 50.0),
        S("loads_decreasing", [7.5, 5.0, 2.5, 0.0], "true plant masses, decreasing run", "kg", 0.0, 50.0),
        S("initial_masses", [2.5, 5.0, 7.5], "true masses of the initial-estimate runs (Fig. 9)", "kg", 0.0, 50.0),
        S("calibration", True, "calibrate the torque-chain scale against a known reference mass first"),
        S("calibration_mass_kg", 4.0, "known reference mass of the calibration run", "kg", 0.1, 50.0),
        S("lms_paper_tau_s", 0.41, "LMS time constant read off Fig. 9 (57.77 % -> 17.18 % in 0.5 s)", "s", 0.001, 100.0),
        S("lms_mu_grid", [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.2, 0.3], "LMS steps tried for the best-tuned baseline", "1/(N m)^2", 0.0, 10.0,
          min_exclusive=True),
        S("nlms_mu_grid", [0.003, 0.01, 0.03, 0.1, 0.3, 1.0], "NLMS steps tried (NLMS converges for 0 < mu < 2)", "", 0.0, 2.0,
          min_exclusive=True, max_exclusive=True),
    ], checks=(_masses_ok, _grids_ok))


def controller_table() -> ParamTable:
    """Section ``impedance_controller``: mass estimator, gating, impedance model."""
    return ParamTable("impedance_controller", estimator_specs() + gating_specs() + impedance_specs())


def tables() -> Dict[str, ParamTable]:
    t = dict(loop_tables())
    t["impedance_controller"] = controller_table()
    t["experiment"] = experiment_table()
    return t


class ScheduledImpedance:
    """Impedance hook for :class:`RFSEALoop`: the torque reaches the model only inside the windows.

    The loop calls ``compensate`` then ``update`` once per sample; the sample
    counter gives t = k T_s, from which the window gate and the desired
    acceleration (for the inertia of Delta m, see :mod:`sea_control.core.impedance`)
    are taken.
    """

    def __init__(self, model: ImpedanceModel, sc: Scenario, windows: WindowGate, T_s: float) -> None:
        self.model, self.sc, self.windows, self.T_s, self.k = model, sc, windows, T_s, 0

    def compensate(self, tau_meas: float, m_hat: float, theta: float, theta_ddot: float) -> float:
        t = self.k * self.T_s
        if not self.windows.update(t):
            return 0.0
        return self.model.compensate(tau_meas, m_hat, theta, theta_ddot, self.sc.reference(t)[2])

    def update(self, tau: float) -> float:
        self.k += 1
        return self.model.update(tau)


def _setup(params: Mapping[str, Mapping[str, Any]]) -> Tuple[EstimatorConfig, ImpedanceConfig, Dict[str, Any]]:
    se, ic, ex = params["state_estimator"], params["impedance_controller"], params["experiment"]
    pdef = loop_tables()["plant_sim"].defaults()
    for k, instead in (("load.times", "experiment.loads_increasing / loads_decreasing / initial_masses"),
                       ("load.masses", "experiment.loads_increasing / loads_decreasing / initial_masses"),
                       ("theta_0", "experiment.theta_init_deg")):
        if params["plant_sim"][k] != pdef[k]:
            raise ParamError(f"plant_sim.{k} = {params['plant_sim'][k]!r} is set by this experiment's scenario "
                             f"and would be ignored: set {instead} instead")
    idef = controller_table().defaults()
    for k, instead in (("mass_estimator.lms_mu", "experiment.lms_paper_tau_s / lms_mu_grid"),
                       ("mass_estimator.nlms_mu", "experiment.nlms_mu_grid")):
        if ic[k] != idef[k]:
            raise ParamError(f"impedance_controller.{k} = {ic[k]!r} is the ROS graph's setting and would be ignored "
                             f"here: {instead}")
    geo, nom = geometry_from(se), params_from(se)
    cfg = config_from(ic, r=geo.r, J_a0=geo.J_a)
    imp = ImpedanceConfig(K_d=ic["impedance.K_d"], B_d=ic["impedance.B_d"], T_s=nom.T_s, r=geo.r, J_a=geo.J_a,
                          m_ref=ic["impedance.m_ref"], r_I=geo.r if ic["impedance.inertia_comp"] else 0.0,
                          theta_ddot_lpf_hz=ic["impedance.theta_ddot_lpf_hz"],
                          contact_sign=ic["impedance.contact_sign"]).checked()
    return cfg, imp, dict(ex)


def _scenario(ex: Mapping[str, Any], masses: List[float], initial_only: bool = False) -> Scenario:
    return Scenario(list(masses), theta_init=math.radians(ex["theta_init_deg"]), T0=ex["initial_move_s"],
                    amplitude=math.radians(ex["dip_deg"]), period=ex["period_s"], n_cycles=ex["cycles_per_load"],
                    n_pause=ex["pause_cycles"], initial_only=initial_only)


def simulate(params: Mapping[str, Mapping[str, Any]], sc: Scenario, seed: int, cfg: EstimatorConfig,
             imp: ImpedanceConfig, estimate: bool = True) -> Dict[str, np.ndarray]:
    """One closed-loop run of scenario ``sc``; returns the logged arrays used by the metrics."""
    ic = params["impedance_controller"]
    plant = dict(params["plant_sim"])
    plant.update({"load.times": list(sc.load_times), "load.masses": [sc.true_mass(t) for t in sc.load_times],
                  "theta_0": sc.theta_init})
    loop_params = {k: v for k, v in params.items() if k in loop_tables()}
    loop_params["plant_sim"] = plant
    T_s = params_from(params["state_estimator"]).T_s
    n = int(round(sc.t_end / T_s))
    t = np.arange(n) * T_s
    ref = np.array([sc.reference(tk) for tk in t])
    win = WindowGate(sc.centres, ic["gating.half_width_s"])
    gate = EstimationGate(WindowGate(sc.centres, ic["gating.half_width_s"], [(0.0, sc.T0)]), ic["gating.cos_min"],
                          ic["gating.tau_min"])
    active = np.array([gate.windows.update(tk) for tk in t])     # excitation check is applied below per sample
    est = RLSMassEstimator(cfg) if estimate else FixedMass(imp.m_ref)
    hook = _ExcitationGated(est, gate, T_s)
    loop = RFSEALoop(loop_params, seed=seed, mass_estimator=hook, impedance=ScheduledImpedance(ImpedanceModel(imp), sc, win, T_s))
    log = loop.run(ref[:, 0], ref[:, 1], active)
    return {"t": log.t, "theta": log.theta, "theta_hat": log.theta_hat, "theta_ddot_hat": log.theta_ddot_hat,
            "tau_L_hat": log.tau_L_hat, "m_true": log.m_true, "m_hat": log.m_hat, "active": np.array(hook.active_log),
            "theta_r": log.theta_r, "delta_theta": log.delta_theta, "theta_ddot": log.theta_ddot, "tau_L": log.tau_L,
            "saturated": log.saturated}


class _ExcitationGated:
    """Mass hook: the loop's window flag AND the excitation check of :class:`EstimationGate`."""

    def __init__(self, est: Any, gate: EstimationGate, T_s: float) -> None:
        self.est, self.gate, self.T_s, self.k, self.active_log = est, gate, T_s, 0, []

    def update(self, theta: float, theta_ddot: float, tau_L: float, active: bool) -> float:
        a = bool(active) and self.gate.update(self.k * self.T_s, theta, tau_L)
        self.k += 1
        self.active_log.append(a)
        return self.est.update(theta, theta_ddot, tau_L, a)


def _replay_errors(cfg: EstimatorConfig, logs: Mapping[str, np.ndarray], t_min: float, kind: str, mu: float) -> Dict[str, Any]:
    est = RLSMassEstimator(cfg) if kind == "rls" else LMSMassEstimator(cfg, mu=mu, normalized=(kind == "nlms"))
    m = replay(est, logs["theta_hat"], logs["theta_ddot_hat"], logs["tau_L_hat"], logs["active"])
    return {"m_hat": m, **window_end_errors(logs["t"], m, logs["m_true"], logs["active"], t_min)}


def _tune(cfg: EstimatorConfig, logs: Mapping[str, np.ndarray], t_min: float, kind: str, grid: List[float]) -> Tuple[float, Dict[str, float]]:
    scores = {}
    for mu in grid:                                   # the table keeps each grid non-empty and in range
        e = _replay_errors(cfg, logs, t_min, kind, mu)["mean_pct"]
        scores[f"{mu:g}"] = round(e, 3) if math.isfinite(e) else float("inf")
    best = min(scores, key=lambda k: scores[k])
    return float(best), scores


def run(params: Mapping[str, Mapping[str, Any]], seed: int = 0) -> Dict[str, Any]:
    cfg, imp, ex = _setup(params)
    T_s = params_from(params["state_estimator"]).T_s
    mu_paper = lms_mu_for_time_constant(ex["lms_paper_tau_s"], cfg.r, T_s)
    out: Dict[str, Any] = {"lms_mu_paper": mu_paper}
    # 1. calibration against a known reference mass
    scale = 1.0
    if ex["calibration"]:
        m_cal = ex["calibration_mass_kg"]
        sc = _scenario(ex, [m_cal])
        logs = simulate(params, sc, seed + 1000, cfg, imp)
        ends = window_end_values(logs["t"], logs["m_hat"], logs["active"], sc.T0 + 0.01)
        scale = calibrate_tau_scale(m_cal, float(np.mean(ends)))
        out["calibration"] = {"mass_kg": m_cal, "raw_window_estimates_kg": [round(float(x), 5) for x in ends], "tau_scale": scale}
    cfg = EstimatorConfig(**{**cfg.__dict__, "tau_scale": scale}).checked()
    imp = ImpedanceConfig(**{**imp.__dict__, "tau_scale": scale}).checked()
    # 2. runs with load changes (+ without estimation), unloaded reference
    runs: Dict[str, Dict[str, Any]] = {}
    for i, name in enumerate(("increasing", "decreasing")):
        sc = _scenario(ex, list(ex[f"loads_{name}"]))
        runs[name] = {"sc": sc, "with": simulate(params, sc, seed + i, cfg, imp),
                      "without": simulate(params, sc, seed + i, cfg, imp, estimate=False)}
    n_sec = max(len(ex["loads_increasing"]), len(ex["loads_decreasing"]))
    sc0 = _scenario(ex, [0.0] * n_sec)
    unloaded = lowest_points(*_tl(simulate(params, sc0, seed + 2, cfg, imp)), sc0)
    # 3. LMS / NLMS: paper-like and best-tuned (on the increasing run)
    inc = runs["increasing"]
    # best-tuned baselines get the RLS's J_a prior (preconditioned LMS): without it LMS trades
    # J_a against m on the nearly collinear window regressors and no step size is fair to it
    cfg_w = replace(cfg, lms_prior_weight=True)
    mu_lms, lms_scores = _tune(cfg_w, inc["with"], inc["sc"].T0 + 0.01, "lms", list(ex["lms_mu_grid"]) + [mu_paper])
    mu_nlms, nlms_scores = _tune(cfg_w, inc["with"], inc["sc"].T0 + 0.01, "nlms", list(ex["nlms_mu_grid"]))
    out["lms_tuning"] = {"best_with_rls_prior_weighting": True, "lms_best_mu": mu_lms, "lms_scores_pct": lms_scores, "nlms_best_mu": mu_nlms, "nlms_scores_pct": nlms_scores}
    for name, r in runs.items():
        sc, w = r["sc"], r["with"]
        rls = window_end_errors(w["t"], w["m_hat"], w["m_true"], w["active"], sc.T0 + 0.01)
        lms_p = _replay_errors(cfg, w, sc.T0 + 0.01, "lms", mu_paper)
        lms_b = _replay_errors(cfg_w, w, sc.T0 + 0.01, "lms", mu_lms)
        nlms_b = _replay_errors(cfg_w, w, sc.T0 + 0.01, "nlms", mu_nlms)
        lp_with = lowest_points(*_tl(w), sc)
        lp_without = lowest_points(*_tl(r["without"]), sc)
        dev = lambda lp: [[round(math.degrees(a - b), 4) for a, b in zip(row, u)] for row, u in zip(lp, unloaded)]
        d_with, d_without = dev(lp_with), dev(lp_without)
        out[name] = {
            "rls_err_pct": rls["mean_pct"], "lms_err_pct": lms_p["mean_pct"],
            "lowest_point_dev_deg_with": [row[-1] for row in d_with],
            "lowest_point_dev_deg_without": [row[-1] for row in d_without],
            "loads_kg": list(sc.masses),
            "delta_theta_deg_at_lowest_with": _dth_at_lowest(w, sc),
            "delta_theta_deg_at_lowest_without": _dth_at_lowest(r["without"], sc),
            "lowest_point_dev_deg_with_first_dip": [row[0] for row in d_with],
            "lowest_point_dev_deg_without_first_dip": [row[0] for row in d_without],
            "rls": _strip(rls), "lms_paper_mu": _strip(lms_p), "lms_best_mu": _strip(lms_b), "nlms_best_mu": _strip(nlms_b),
            "lms_best_err_pct": lms_b["mean_pct"], "nlms_best_err_pct": nlms_b["mean_pct"],
        }
    # 4. initial estimate (Fig. 9)
    init: Dict[str, Dict[str, List[float]]] = {k: {"err_pct_1p5s": [], "err_pct_2p0s": [], "err_pct_end": []}
                                               for k in ("rls", "lms", "lms_best", "nlms_best")}
    for j, m in enumerate(ex["initial_masses"]):
        sc = _scenario(ex, [m], initial_only=True)
        w = simulate(params, sc, seed + 10 + j, cfg, imp)
        cols = {"rls": w["m_hat"], "lms": _replay_errors(cfg, w, 0.0, "lms", mu_paper)["m_hat"],
                "lms_best": _replay_errors(cfg_w, w, 0.0, "lms", mu_lms)["m_hat"],
                "nlms_best": _replay_errors(cfg_w, w, 0.0, "nlms", mu_nlms)["m_hat"]}
        for k, mh in cols.items():
            for key, tq in (("err_pct_1p5s", 1.5), ("err_pct_2p0s", 2.0), ("err_pct_end", sc.T0 - T_s)):
                init[k][key].append(round(error_at(w["t"], mh, m, tq), 4))
    out["initial"] = {k: {**{key: float(np.mean(v)) for key, v in d.items()}, **{key + "_per_mass": v for key, v in d.items()}}
                      for k, d in init.items()}
    out["initial"]["masses_kg"] = list(ex["initial_masses"])
    return strict(out)  # NaN/inf (a mean over no windows with m > 0) -> None


def _dth_at_lowest(logs: Mapping[str, np.ndarray], sc: Scenario) -> List[float]:
    """Impedance output Delta theta [deg] at the last lowest point of each load section."""
    out = []
    for s0 in sc.section_starts:
        k = int(round((s0 + (sc.n_cycles - 0.5) * sc.period) / (logs["t"][1] - logs["t"][0])))
        out.append(round(math.degrees(float(logs["delta_theta"][min(k, logs["t"].size - 1)])), 4))
    return out


def _tl(logs: Mapping[str, np.ndarray]) -> Tuple[np.ndarray, np.ndarray]:
    return logs["t"], logs["theta"]


def _strip(d: Mapping[str, Any]) -> Dict[str, Any]:
    return {k: v for k, v in d.items() if k != "m_hat"}


def format_table(summary: Mapping[str, Any]) -> str:
    m, p = summary["metrics"], summary.get("paper", PAPER)
    f = lambda x: f"{x:9.3f}" if isinstance(x, (int, float)) and math.isfinite(x) else f"{'-':>9}"
    lines = [f"rfsea_mass_estimation (seed {summary.get('seed', 0)})", f"{'metric':58s}{'ours':>9} {'paper':>9}"]
    cal = m.get("calibration")
    lines.append(f"{'torque-chain calibration tau_scale (reference ' + (str(cal['mass_kg']) + ' kg)' if cal else 'off)'):58s}{f(cal['tau_scale'] if cal else 1.0)} {'-':>9}")
    for est, label in (("rls", "RLS"), ("lms", "LMS paper-like mu"), ("lms_best", "LMS best mu"), ("nlms_best", "NLMS best mu")):
        for key, tl in (("err_pct_1p5s", "1.5 s"), ("err_pct_2p0s", "2.0 s")):
            pv = p["initial"].get(est, {}).get(key, float("nan"))
            lines.append(f"{'initial ' + label + ' error at ' + tl + ' [%]':58s}{f(m['initial'][est][key])} {f(pv)}")
    for run in ("increasing", "decreasing"):
        r = m[run]
        lines.append(f"{run + ' RLS window-end error [%]':58s}{f(r['rls_err_pct'])} {f(p[run]['rls_err_pct'])}")
        lines.append(f"{run + ' LMS paper-like mu window-end error [%]':58s}{f(r['lms_err_pct'])} {f(p[run]['lms_err_pct'])}")
        lines.append(f"{run + ' LMS best mu window-end error [%]':58s}{f(r['lms_best_err_pct'])} {'-':>9}")
        lines.append(f"{run + ' NLMS best mu window-end error [%]':58s}{f(r['nlms_best_err_pct'])} {'-':>9}")
        ratio = lambda a, b: a / b if isinstance(a, float) and isinstance(b, float) and b > 0 else float("nan")
        lines.append(f"{run + ' LMS / RLS error ratio, paper-like mu':58s}{f(ratio(r['lms_err_pct'], r['rls_err_pct']))} "
                     f"{f(ratio(p[run]['lms_err_pct'], p[run]['rls_err_pct']))}")
        lines.append(f"{run + ' LMS / RLS error ratio, best mu':58s}{f(ratio(r['lms_best_err_pct'], r['rls_err_pct']))} {'-':>9}")
        lines.append(f"{run + ': Fig. 10, estimation (paper: plotted only)':58s}{'with':>9} {'without':>9}")
        for i, mass in enumerate(r["loads_kg"]):
            lines.append(f"{run + f' lowest-point deviation {mass:g} kg [deg]':58s}"
                         f"{f(r['lowest_point_dev_deg_with'][i])} {f(r['lowest_point_dev_deg_without'][i])}")
        for i, mass in enumerate(r["loads_kg"]):
            lines.append(f"{run + f' impedance Delta theta at lowest point {mass:g} kg [deg]':58s}"
                         f"{f(r['delta_theta_deg_at_lowest_with'][i])} {f(r['delta_theta_deg_at_lowest_without'][i])}")
    t = m["lms_tuning"]
    lines.append(f"LMS mu: paper-like {m['lms_mu_paper']:.3g}, best {t['lms_best_mu']:g}; NLMS best {t['nlms_best_mu']:g}")
    return "\n".join(lines)
