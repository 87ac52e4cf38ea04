"""Which experiment a bag holds, and its metrics, computed with the offline experiments' own functions.

Recognition uses the recorded parameters (``sea_control.parameters``
metadata, see :mod:`sea_control.bagio`): ``plant_sim.model`` and
``gait_trajectory.trajectory``; the topics must then match the contract for
that model. The metrics call the same functions as the offline experiments
(one implementation each):

- ``osl_frequency_response``: :func:`sea_control.core.freq_id.identify` and
  :func:`~sea_control.core.freq_id.table3_metrics` on theta_j = phi_j / N and
  tau_s = K_s (phi_j - phi_a) / N of ``/osl/measurement`` (exactly as
  ``OSLLoop.run``), against the FSF design's (26) (``FSFDesign.compliance_tf``),
  with the wavelet schedule rebuilt from the recorded ``gait_trajectory``
  parameters; only wavelets that end inside the bag are used;
- ``osl_walking_perturbation``: :func:`sea_control.core.walking_metrics.impedance_rmse`
  (34)-(37) and ``tracking_rmse`` of the last unperturbed/perturbed stride pair, through
  :func:`sea_control.experiments.osl_walking_perturbation.walking_metrics` (the function
  ``walking_run`` itself uses on its signals);
- ``rfsea_mass_estimation``: :func:`sea_control.experiments.rfsea_scenario.window_end_errors`,
  :func:`~sea_control.experiments.rfsea_scenario.error_at` and
  :func:`~sea_control.experiments.rfsea_scenario.lowest_points` on ``m_hat`` of
  ``/rfsea/state_estimate``, with the true mass and the dips from the scenario
  of the recorded ``gait_trajectory`` parameters
  (:func:`sea_control.nodes.sources.rfsea_scenario`).
"""
from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Tuple

import numpy as np

from sea_control.bagio import BagError, BagReader
from sea_control.contract import Contract
from sea_control.experiments.cli import plant_of


class MetricsUnavailable(BagError):
    """The bag holds too little of its run for the experiment's metrics (cut short, a gap): its run
    statistics are still computed (``sea_analyze`` exit status 3), unlike any other BagError (status 2)."""


EXPERIMENT_TOPICS = {
    "osl_frequency_response": ("/osl/measurement",),
    "osl_walking_perturbation": ("/osl/measurement", "/osl/reference", "/osl/environment_command"),
    "rfsea_mass_estimation": ("/rfsea/measurement", "/rfsea/reference", "/rfsea/state_estimate"),
}


def _section(params: Mapping[str, Mapping[str, Any]], node: str, what: str) -> Dict[str, Any]:
    if node not in params:
        raise BagError(f"the bag has no recorded parameters of node {node!r}, needed for {what} "
                       f"(recorded nodes: {', '.join(sorted(params)) or 'none'})")
    return dict(params[node])


def recognise(reader: BagReader, contract: Contract) -> Tuple[str, str]:
    """``(experiment, model)``; experiment ``"generic"`` when no known experiment is recorded.

    Raises BagError for a foreign bag (no contract topic) and for contract
    topics with another message type.
    """
    ours = [n for n in reader.topics if n in contract.topics]
    if not ours:
        have = ", ".join(f"{n} ({t.msgtype})" for n, t in sorted(reader.topics.items())) or "no topics"
        raise BagError(f"bag {reader.path} is not a sea_control bag: none of its topics is in the topic contract "
                       f"{contract.path} (it has {have})")
    wrong = [f"{n} is {reader.topics[n].msgtype}, expected {contract.topics[n].type}" for n in ours
             if reader.topics[n].msgtype != contract.topics[n].type]
    if wrong:
        raise BagError(f"bag {reader.path}: wrong message types: " + "; ".join(wrong))
    P = reader.parameters
    model = str(P.get("plant_sim", {}).get("model", ""))
    traj = str(P.get("gait_trajectory", {}).get("trajectory", ""))
    exp = traj if traj in EXPERIMENT_TOPICS else "generic"
    if not model:   # a bag without plant_sim's parameters: its schedule's plant, else its topics' namespace
        model = plant_of(exp) if exp in EXPERIMENT_TOPICS else (
            "rfsea_linkage" if any(n.startswith("/rfsea/") for n in ours) else "osl_testbed")
    return exp, model


def configuration(exp: str, P: Mapping[str, Mapping[str, Any]]) -> str:
    """Label of the configuration in the bag (the offline experiment's key); ``""`` for ``generic``.

    The plant comes from :data:`sea_control.experiments.cli.PLANTS` (an unknown name is a ParamError
    naming the known ones; any name that began with ``osl_`` was taken as an OSL one)."""
    if exp == "generic":
        return ""
    if plant_of(exp) == "osl_testbed":
        d = P.get("dob", {})
        if not d.get("enabled", True):
            return "dob_off"
        return "dob_paper" if d.get("variant") == "paper" else "dob_on"
    if exp == "rfsea_mass_estimation":
        run = str(P.get("gait_trajectory", {}).get("run", "increasing"))
        est = str(P.get("state_estimator", {}).get("estimator", "rls"))
        return run if est != "none" else f"{run}_without"
    return ""


def _osl_common(sig: Mapping[str, Any], P: Mapping[str, Mapping[str, Any]]) -> Dict[str, Any]:
    pp = _section(P, "plant_sim", "the OSL signals")
    lack = [k for k in ("nominal.T_s", "nominal.N", "nominal.K_s") if k not in pp]
    if lack:  # a user's plant adapter (plant_sim.adapter) whose table does not declare them
        raise MetricsUnavailable(f"the recorded plant_sim parameters lack {', '.join(lack)} (plant_sim.adapter = "
                                 f"{pp.get('adapter', '')!r}): the OSL signals (t = k T_s, theta_j = phi_j / N, tau_s = "
                                 "K_s (phi_j - phi_a) / N) need them: expected them in the adapter's table()")
    T_s, N, K_s = float(pp["nominal.T_s"]), float(pp["nominal.N"]), float(pp["nominal.K_s"])
    m = sig["/osl/measurement"]
    phi_a, phi_j = m.values["phi_a"], m.values["phi_j"]
    return {"t": m.k * T_s, "theta_j": phi_j / N, "theta_a": phi_a / N, "tau_s": K_s * (phi_j - phi_a) / N,
            "k": m.k, "T_s": T_s, "N": N, "K_s": K_s}


def osl_frequency_response(sig: Mapping[str, Any], P: Mapping[str, Mapping[str, Any]]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """(metrics, series for plots) of a frequency-response bag."""
    from sea_control.core.freq_id import experiment_schedule, identify, table3_metrics
    from sea_control.core.fsf import FSFController, fsf_table

    g = _section(P, "gait_trajectory", "the wavelet schedule")
    s = _osl_common(sig, P)
    sched = experiment_schedule(g)
    t_end = float(s["t"][-1]) if s["t"].size else 0.0
    done = [w for w in sched if w.t1 <= t_end]
    if not done:
        raise MetricsUnavailable(f"the bag ends at t = {t_end:.2f} s, before the first wavelet ends "
                       f"({sched[0].f_hz} Hz, t = {sched[0].t1:.2f} s): no frequency can be identified")
    # a real-time run (best-effort QoS) may miss samples: the phasors are least-squares fits on the
    # sample times (phasor_fit), so they need no uniform grid, only enough samples per window
    k = s["k"]
    missing = int(k[-1] - k[0] + 1 - k.size) if k.size else 0
    try:
        idf = identify(s["t"], s["theta_j"], s["tau_s"], done)
    except ValueError as e:
        raise MetricsUnavailable(f"{e}" + (f" (/osl/measurement misses {missing} samples)" if missing else "")) from None
    fs = np.array(sorted(idf))
    H = np.array([complex(idf[x]["H_re"], idf[x]["H_im"]) for x in fs])
    fsf = FSFController({k: v for k, v in _section(P, "fsf_controller", "the desired compliance").items() if k in fsf_table()})
    num, den = fsf.design.compliance_tf()                                  # (26)
    Hd = np.polyval(num, 2j * np.pi * fs) / np.polyval(den, 2j * np.pi * fs)
    metrics: Dict[str, Any] = {"frequencies_hz": fs.tolist(), "wavelets_used": len(done), "wavelets_scheduled": len(sched),
                               "samples_missing": missing}
    try:
        metrics["table3"] = table3_metrics(fs, H, Hd)
    except ValueError as e:  # a shortened run may not reach every band
        metrics["table3"] = {}
        metrics["table3_note"] = str(e)
    metrics["points"] = {str(x): {k: idf[x][k] for k in ("mag", "mag_sd", "phase_deg", "phase_sd_deg", "n")} for x in fs}
    ff = np.logspace(np.log10(max(0.1, fs.min() / 2)), np.log10(fs.max() * 2), 200)
    Hdf = np.polyval(num, 2j * np.pi * ff) / np.polyval(den, 2j * np.pi * ff)
    series = {"bode": {"f_hz": fs, "H": H, "mag_sd": np.array([idf[x]["mag_sd"] for x in fs]),
                       "phase_sd_deg": np.array([idf[x]["phase_sd_deg"] for x in fs]), "f_des": ff, "H_des": Hdf},
              "time": {"t": s["t"], "theta_j": s["theta_j"], "tau_s": s["tau_s"]}}
    return metrics, series


def osl_walking_perturbation(sig: Mapping[str, Any], P: Mapping[str, Mapping[str, Any]]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Impedance RMSE (34)-(37) and tracking RMSE of the last unperturbed/perturbed stride pair.

    The gait, the desired trajectory (gait + fade-in, sampled at t_k), the stride split and the
    pulse window are :func:`sea_control.experiments.osl_walking_perturbation.walking_gait`,
    ``desired_trajectory`` and ``walking_metrics``, the functions ``walking_run`` uses.
    """
    from sea_control.core.gait import gait_table
    from sea_control.experiments.osl_walking_perturbation import (compared_strides, desired_trajectory, has_perturbation,
                                                                  metric_problems, walking_gait, walking_metrics)

    g = _section(P, "gait_trajectory", "the gait trajectory")
    fsf = _section(P, "fsf_controller", "K_k and B_k")
    s = _osl_common(sig, P)
    gp = {k: v for k, v in g.items() if k in gait_table()}
    gait = walking_gait(gp)
    T, K_s = s["T_s"], s["K_s"]
    spn = int(round(float(gp["stride_period_s"]) / T))
    n_done = int(s["k"].size // spn)                      # complete strides in the bag
    n_str = min(int(g["strides"]), n_done)
    k = s["k"]
    gaps = np.flatnonzero(np.diff(k) != 1)
    if k.size and (k[0] != 0 or gaps.size):    # the stride split and (34)-(37) index the samples: no gap allowed
        a, b = (0, int(k[0]) - 1) if k[0] != 0 else (int(k[gaps[0]]) + 1, int(k[gaps[0] + 1]) - 1)
        lost = int(k[0]) + int(np.sum(np.diff(k)[gaps] - 1))
        raise MetricsUnavailable(f"the walking bag misses {lost} samples of /osl/measurement (the first gap k = {a}..{b}): "
                       "the walking metrics need every sample of the strides")
    if n_str < 2:
        raise MetricsUnavailable(f"the walking bag holds {n_done} complete strides: expected at least 2 "
                       f"(one unperturbed, one perturbed)")
    tk = s["t"]
    th, _, tau, _, pulse = desired_trajectory(gait, tk, g["fade_in_s"])
    metrics: Dict[str, Any] = walking_metrics(tk, s["theta_j"], s["theta_a"], s["tau_s"], th, tau, n_str, gp,
                                              K_s, fsf["K_k"], fsf["B_k"], str(g.get("rmse_window", "stride")))
    caveats = []
    if n_str < int(g["strides"]):   # a bag cut short: the pair it still holds (may be the start-up transient)
        caveats.append(f"the bag holds {n_str} of the run's {int(g['strides'])} strides: strides "
                       f"{metrics['strides_used']} compared, not the run's {list(compared_strides(int(g['strides'])))}")
    # settings (or a cut bag) under which (34)-(37) do not measure the impedance: said, and with no
    # perturbation at all the impedance figures are not reported
    problems = metric_problems(n_str, float(g["fade_in_s"]), gp, section="gait_trajectory")
    caveats += [f"not an impedance measurement: {r}" for r in problems]
    if not has_perturbation(gp):
        for key in [k for k in metrics if k.startswith("impedance_rmse") or k.startswith("peak_d_tau")]:
            metrics[key] = None
    if caveats:
        metrics["caveats"] = caveats
    series = {"time": {"t": tk, "theta_j": s["theta_j"], "tau_s": s["tau_s"], "theta_ref": th, "tau_ref": tau,
                       "perturbation": pulse}}
    return metrics, series


def rfsea_mass_estimation(sig: Mapping[str, Any], P: Mapping[str, Mapping[str, Any]]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Mass-estimate errors (window ends, 1.5 s, 2.0 s) and lowest points per dip."""
    from sea_control.core.rfsea_model import params_from
    from sea_control.experiments.rfsea_scenario import error_at, lowest_points, window_end_errors
    from sea_control.nodes.sources import rfsea_scenario

    g = _section(P, "gait_trajectory", "the load schedule")
    sc = rfsea_scenario(g)
    T_s = params_from(g).T_s
    est = sig["/rfsea/state_estimate"]
    t = est.k * T_s
    m_hat = est.values["m_hat"]
    active = est.values["estimation_active"] != 0.0
    m_true = np.array([sc.true_mass(x) for x in t])
    name = str(P.get("state_estimator", {}).get("estimator", "rls"))
    cut = bool(active.size and active[-1] and t[-1] < sc.t_end - 1.5 * T_s)
    if cut:   # the bag ends inside a window: its last estimate is not a window end (it read as one, beside the paper)
        idle = np.flatnonzero(~active)
        active = active.copy()
        active[idle[-1] + 1 if idle.size else 0:] = False
    w = window_end_errors(t, m_hat, m_true, active, sc.T0 + 0.01)
    m0 = float(sc.masses[0])
    metrics: Dict[str, Any] = {"estimator": name, "loads_kg": list(sc.masses), "window_end": w,
                               "window_cut_dropped": cut,
                               f"{name}_err_pct": w["mean_pct"]}
    if m0 > 0:
        metrics["initial"] = {name: {"err_pct_1p5s": error_at(t, m_hat, m0, 1.5) if t[-1] >= 1.5 else None,
                                     "err_pct_2p0s": error_at(t, m_hat, m0, 2.0) if t[-1] >= 2.0 else None}}
    complete = [s0 for s0 in sc.section_starts if s0 + sc.n_cycles * sc.period <= t[-1]]
    if complete:
        th = est.values["theta_hat"]
        sc_done = type(sc)(list(sc.masses)[: len(complete)], sc.theta_init, sc.T0, sc.amplitude, sc.period,
                           sc.n_cycles, sc.n_pause)
        metrics["lowest_point_deg"] = [[round(math.degrees(v), 4) for v in row] for row in lowest_points(t, th, sc_done)]
    series = {"mass": {"t": t, "m_hat": m_hat, "m_true": m_true, "active": active, "load_times": sc.load_times},
              "time": {"t": t, "theta": est.values["theta_hat"]}}
    return metrics, series


ANALYSERS = {
    "osl_frequency_response": osl_frequency_response,
    "osl_walking_perturbation": osl_walking_perturbation,
    "rfsea_mass_estimation": rfsea_mass_estimation,
}


def paper_values(exp: str, config: str) -> Dict[str, Any]:
    """The paper's figures for the experiment's metrics (the offline module's ``PAPER``)."""
    if exp not in ANALYSERS:
        return {}
    import importlib

    P = getattr(importlib.import_module(f"sea_control.experiments.{exp}"), "PAPER", {})
    if exp == "osl_frequency_response":
        return {"table3": P.get(config, P.get("dob_on", {})), "table3_dob_off": P.get("dob_off", {}),
                "table3_dob_on": P.get("dob_paper", {})}
    if exp == "rfsea_mass_estimation":
        base = config.replace("_without", "")
        return {**P.get(base, {}), "initial": P.get("initial", {})}
    return {k: v for k, v in P.items() if k != "note"}


def required_topics(exp: str) -> Tuple[str, ...]:
    return EXPERIMENT_TOPICS.get(exp, ())
