"""Experiment ``osl_walking_perturbation``: the time-domain test of paper 001, offline.

Harris et al. (RA-L 2024), Sec. III-B/D, Fig. 4: the knee tracks level-walking
joint angle and torque (80 kg, 1.2 s stride) through the 2-step model-inversion
feedforward (13)-(16) plus the FSF (22); the environment motor imposes the
angle and, on alternate strides, a 5 deg pulse at the start of stance. The
impedance accuracy (34)-(37) compares a perturbed with an unperturbed stride
(paper: RMSE 4.17 Nm with the DOB at f_q = 5 Hz, zeta = 1.5).

Configurations (same testbed): ``dob_off`` and ``dob_paper`` (the paper's
FSF on the measured state; the paper's DOB (21) at 5 Hz / 1.5), and
``dob_on`` (our default design as configured). The top-level metrics are
those of ``dob_on``; every configuration is under ``per_config``.

References (joint frame): theta_j,des = nominal gait angle, tau_s,des = knee
moment, so theta_a,des = theta_j,des - tau_s,des / K_s (3); the FSF acts on
measured minus desired (23, errata). The run starts at rest: the reference is
faded in over ``fade_in_s``; (34) compares the last unperturbed/perturbed stride
pair (:func:`compared_strides`), and :func:`metric_problems` refuses settings under
which that pair would not measure the impedance (the fade-in reaching into the
unperturbed stride, or no perturbation at all). (Until session 16 this docstring
named a ``first_compared_stride`` parameter that never existed; ``strides = 2``
compared the faded-in stride 0: 11.4 Nm for 0.75.)
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Mapping, Tuple

import numpy as np

from sea_control.core.feedforward import ModelInversionFF
from sea_control.core.gait import GaitTrajectory, gait_table
from sea_control.core.walking_metrics import impedance_rmse, tracking_rmse
from sea_control.experiments.osl_loop import OSLLoop, osl_configurations, osl_tables, record_effective
from sea_control.params import ParamError, ParamSpec, ParamTable

PAPER: Dict[str, Any] = {
    "impedance_rmse_nm": 4.17,
    "dob_paper": {"impedance_rmse_nm": 4.17},
    "note": "Sec. III-D: impedance-accuracy RMSE (37) 4.17 Nm, DOB f_q = 5 Hz, zeta = 1.5; angle/torque tracking shown in Fig. 4 only",
}


def experiment_table() -> ParamTable:
    """Section ``experiment`` of the walking test."""
    S = ParamSpec
    return ParamTable("experiment", [
        S("strides", 4, "strides simulated (compared: the last unperturbed/perturbed pair)", "", 2, 1000),
        S("fade_in_s", 0.6, "reference fade-in from rest at the start", "s", 0.0, 10.0),
        S("paper_f_q_hz", 5.0, "the paper's DOB cutoff in the walking test", "Hz", 0.1, 200.0),
        S("paper_zeta", 1.5, "the paper's DOB damping in the walking test", "", 0.05, 10.0),
        S("rmse_window", "stride", "samples of (37) in the RMSE: the whole stride or the pulse (+0.2 s)", "",
          choices=("stride", "pulse")),
        S("design_for_plant_latency", True, "set dob/fsf_controller latency_samples (and dob.v_supply) to the plant's", ""),
        S("run_paper_configs", True, "also run dob_off and dob_paper", ""),
    ])


def tables() -> Dict[str, ParamTable]:
    """Sections: plant_sim, fsf_controller, dob (defaults: config/osl_testbed.yaml), gait_trajectory, experiment."""
    return osl_tables({"gait_trajectory": gait_table(), "experiment": experiment_table()})


def configurations(params: Mapping[str, Mapping[str, Any]]) -> Dict[str, Dict[str, Dict[str, Any]]]:
    """``dob_off``, ``dob_paper``, ``dob_on`` (:func:`~sea_control.experiments.osl_loop.osl_configurations`)."""
    return osl_configurations(params)


def _fade(t: float, T: float) -> Tuple[float, float]:
    if T <= 0.0 or t >= T:
        return 1.0, 0.0
    x = max(t, 0.0) / T
    return 0.5 * (1.0 - math.cos(math.pi * x)), 0.5 * math.pi / T * math.sin(math.pi * x)


def walking_gait(gait_params: Mapping[str, Any]) -> GaitTrajectory:
    """The walking test's gait: pulses on the odd strides (1, 3, ...), even strides unperturbed (34).

    Raises ParamError for another ``pulse.every_n_strides`` / ``pulse.first_stride`` (the metric
    compares a perturbed stride with the unperturbed one before it; they are not overridden silently).
    """
    gp = dict(gait_params)
    for name, need in (("pulse.every_n_strides", 2), ("pulse.first_stride", 1)):
        if gp.get(name, need) != need:
            raise ParamError(f"gait_trajectory.{name} = {gp[name]}: the walking perturbation test needs {need} "
                             "(pulses on the odd strides, each compared with the even stride before it, (34))")
        gp[name] = need
    return GaitTrajectory(gp)


def desired_trajectory(gait: GaitTrajectory, times: np.ndarray, fade_in_s: float) -> Tuple[np.ndarray, ...]:
    """(theta_j, theta_j', tau_s, tau_s', pulse) desired at ``times`` [rad, rad/s, N m, N m/s, rad], faded in from rest."""
    ref = gait.sample(times)
    w = np.array([_fade(t, fade_in_s) for t in times]).reshape(-1, 2)
    th = w[:, 0] * ref["theta_j"]
    thd = w[:, 0] * ref["theta_j_dot"] + w[:, 1] * ref["theta_j"]
    tau = w[:, 0] * ref["tau_k"]
    taud = w[:, 0] * ref["tau_k_dot"] + w[:, 1] * ref["tau_k"]
    return th, thd, tau, taud, ref["pulse"]


def compared_strides(strides: int) -> Tuple[int, int]:
    """(unperturbed, perturbed) stride indices compared by (34): the last even/odd pair of ``strides``.

    Perturbed strides are the odd ones (:func:`walking_gait`).

    >>> compared_strides(4), compared_strides(5)
    ((2, 3), (2, 3))
    """
    if strides < 2:
        raise ValueError(f"the walking test needs at least 2 strides (one unperturbed, one perturbed), got {strides}")
    return (strides - 2, strides - 1) if (strides - 1) % 2 == 1 else (strides - 3, strides - 2)


def has_perturbation(gait_params: Mapping[str, Any]) -> bool:
    """Whether the gait has the perturbation (34)-(37) measure the impedance by (``pulse.enable``
    and a non-zero ``pulse.amplitude_deg``)."""
    return bool(gait_params.get("pulse.enable", True)) and float(gait_params.get("pulse.amplitude_deg", 1.0)) != 0.0


def metric_problems(strides: int, fade_in_s: float, gait_params: Mapping[str, Any],
                    section: str = "experiment") -> List[str]:
    """Why (34)-(37) on these settings would not measure the impedance (one reason each), or ``[]``.

    ``section`` holds ``strides`` and ``fade_in_s`` (``experiment`` offline, ``gait_trajectory``
    in the node graph).

    - no perturbation (``pulse.enable`` false or ``pulse.amplitude_deg`` 0): (37) would compare two
      unperturbed strides (0.003 Nm, printed beside the paper's 4.17);
    - the fade-in from rest reaching into the compared unperturbed stride: (34) would take the fade
      for the perturbation's effect (``strides`` = 2 compares stride 0: 11.4 Nm instead of 0.75).

    >>> g = {"stride_period_s": 1.2, "pulse.enable": True, "pulse.amplitude_deg": 5.0}
    >>> metric_problems(4, 0.6, g)
    []
    >>> metric_problems(2, 0.6, g)[0][:70]
    'experiment.fade_in_s = 0.6 s reaches into stride 0, the unperturbed st'
    """
    out: List[str] = []
    if not has_perturbation(gait_params):
        out.append("gait_trajectory.pulse.enable = false or pulse.amplitude_deg = 0: the walking test measures the "
                   "impedance by a perturbation (34)-(37); expected pulse.enable true and a non-zero amplitude")
    Tst = float(gait_params["stride_period_s"])
    iu, _ = compared_strides(int(strides))
    if fade_in_s > iu * Tst + 1e-12:
        need = next(n for n in range(2, 10 ** 6) if compared_strides(n)[0] * Tst + 1e-12 >= fade_in_s)
        out.append(f"{section}.fade_in_s = {fade_in_s:g} s reaches into stride {iu}, the unperturbed stride (34) "
                   f"compares (it starts at {iu * Tst:g} s): expected {section}.strides >= {need} with this fade-in, "
                   f"or fade_in_s <= {iu * Tst:g} s")
    return out


def walking_metrics(t: np.ndarray, theta_j: np.ndarray, theta_a: np.ndarray, tau_s: np.ndarray,
                    theta_j_des: np.ndarray, tau_s_des: np.ndarray, strides: int,
                    gait_params: Mapping[str, Any], K_s: float, K_k: float, B_k: float,
                    rmse_window: str = "stride") -> Dict[str, Any]:
    """Impedance RMSE (34)-(37) and tracking RMSE from recorded signals (one sample per T_s from t = 0).

    Parameters
    ----------
    t : array
        Sample times t_k = k T_s [s], starting at 0.
    theta_j, theta_a, tau_s : array
        Joint angle, knee-side angle [rad] and spring torque [N m], from the encoders.
    theta_j_des, tau_s_des : array
        Desired joint angle [rad] and spring torque [N m] at t_k (:func:`desired_trajectory`).
    strides : int
        Strides simulated or recorded; the last unperturbed/perturbed pair is compared.
    gait_params : mapping
        ``gait_trajectory`` values (stride period, pulse timing).
    K_s, K_k, B_k : float
        Spring stiffness and target impedance (29) [N m/rad, N m/rad, N m s/rad].
    rmse_window : str
        ``"stride"`` (whole stride) or ``"pulse"`` (pulse + 0.2 s).

    Returns
    -------
    dict
        :func:`~sea_control.core.walking_metrics.impedance_rmse` and ``tracking_rmse`` keys,
        plus ``strides_used`` [unperturbed, perturbed]. ValueError when the signals are too short.
    """
    gp = gait_params
    iu, ip = compared_strides(int(strides))
    Tst = float(gp["stride_period_s"])
    T = float(t[1] - t[0])
    spn = int(round(Tst / T))
    ku, kp = iu * spn, ip * spn
    if kp + spn > len(t):
        raise ValueError(f"stride {ip} ends at sample {kp + spn}, beyond the {len(t)} samples given")
    su, sp = slice(ku, ku + spn), slice(kp, kp + spn)
    tt = t[su] - t[ku]
    th_s = theta_j - theta_a                                # spring deflection from the encoders
    window = None
    if rmse_window == "pulse":
        pd = gp["pulse.rise_s"] + gp["pulse.hold_s"] + gp["pulse.fall_s"] + 0.2
        t0 = gp["pulse.onset_pct"] / 100.0 * Tst
        window = (tt >= t0) & (tt < t0 + pd)
    out: Dict[str, Any] = dict(impedance_rmse(tt, th_s[sp], th_s[su], theta_j[sp], theta_j[su], K_s, K_k, B_k, window))
    out.update(tracking_rmse(theta_j[su], theta_j_des[su], tau_s[su], tau_s_des[su]))
    out["strides_used"] = [iu, ip]
    return out


def walking_run(cfg: Mapping[str, Mapping[str, Any]], seed: int = 0, check: bool = True,
                keep_signals: bool = False) -> Dict[str, Any]:
    """Simulate the strides of one configuration; metrics of the last unperturbed/perturbed pair.

    With ``keep_signals``, ``out["signals"]`` holds the :meth:`OSLLoop.run` arrays plus
    ``tau_s_des`` and ``theta_j_des`` (used by ``osl_dob_walking_limit``).
    """
    ex, gp = cfg["experiment"], dict(cfg["gait_trajectory"])
    gait = walking_gait(gp)
    loop = OSLLoop.build(cfg, seed=seed, check=check)
    p = loop.plant.nominal
    T, N, K_s = p.T_s, p.N, p.K_s
    Tst = float(gp["stride_period_s"])
    n_str = int(ex["strides"])
    n = int(round(n_str * Tst / T))
    d = int(cfg["plant_sim"]["latency_samples"])
    tk = np.arange(n + d + 3) * T
    lead = float(loop.fsf.reference_lead_samples) * T            # the FSF acts on x^(t_k + lead)
    fade = float(ex["fade_in_s"])

    th, thd, tau, taud, pulse = desired_trajectory(gait, tk, fade)
    ff = ModelInversionFF(p)
    V_ff, _ = ff.trajectory(tau, taud, th, thd)                    # (16): V[k] held over [t_k, t_k+1)
    thL, thdL, tauL, taudL, _ = desired_trajectory(gait, tk + lead, fade) if lead > 0 else (th, thd, tau, taud, pulse)
    phi_j_des, phi_j_dot_des = N * thL, N * thdL
    phi_a_des = N * (thL - tauL / K_s)                            # (3): theta_a,des = theta_j,des - tau_s,des / K_s
    phi_a_dot_des = N * (thdL - taudL / K_s)
    env = th + pulse
    dT = 1.0 / T

    def reference(t: float) -> Tuple[float, float, float, float, float]:
        k = min(int(round(t * dT)), len(tk) - 1)
        kv = min(k + d, len(tk) - 1)                               # issue V[k + d] at k (latency d)
        return phi_j_des[k], phi_j_dot_des[k], phi_a_des[k], phi_a_dot_des[k], V_ff[kv]

    r = loop.run(n * T, lambda t: env[min(int(round(t * dT)), len(env) - 1)], reference)
    out: Dict[str, Any] = {"spectral_radius": loop.spectral_radius(), "diverged": bool(r["diverged"])}
    if keep_signals:
        out["signals"] = dict(r, tau_s_des=tau[:len(r["t"])], theta_j_des=th[:len(r["t"])])
    if r["diverged"]:
        return out
    m = len(r["t"])
    out.update(walking_metrics(r["t"], r["theta_j"], r["theta_a"], r["tau_s"], th[:m], tau[:m], n_str, gp,
                               K_s, cfg["fsf_controller"]["K_k"], cfg["fsf_controller"]["B_k"], ex["rmse_window"]))
    out["peak_V_cmd"] = float(np.max(np.abs(r["V_cmd"])))
    su = slice(out["strides_used"][0] * int(round(Tst / T)), (out["strides_used"][0] + 1) * int(round(Tst / T)))
    out["peak_tau_ref_nm"] = float(np.max(np.abs(tau[su])))
    return out


def run(params: Mapping[str, Mapping[str, Any]], seed: int = 0) -> Dict[str, Any]:
    """Metrics (see module docstring); ParamError for a predicted-unstable DOB, before simulating."""
    cfgs = configurations(params)
    record_effective(params, cfgs)                      # summary.json: the values the run uses
    bad = metric_problems(int(params["experiment"]["strides"]), float(params["experiment"]["fade_in_s"]),
                          params["gait_trajectory"])
    if bad:
        raise ParamError("; ".join(bad))
    for cfg in cfgs.values():
        OSLLoop.build(cfg, seed=seed, check=True)
    per = {name: walking_run(cfg, seed=seed, check=False) for name, cfg in cfgs.items()}
    on = per["dob_on"]
    metrics: Dict[str, Any] = {k: on.get(k, float("nan")) for k in ("impedance_rmse_nm", "angle_tracking_rmse_deg", "torque_tracking_rmse_nm")}
    metrics["latency_samples"] = int(params["plant_sim"]["latency_samples"])
    metrics["dob_on_setting"] = {k: cfgs["dob_on"]["dob"][k] for k in ("variant", "f_q_hz", "zeta", "latency_samples")}
    metrics["per_config"] = per
    return metrics


def format_table(summary: Mapping[str, Any]) -> str:
    m = summary["metrics"]
    lines = [f"osl_walking_perturbation (latency {m['latency_samples']} samples; dob_on = {m['dob_on_setting']})",
             f"{'configuration':14s} {'impedance RMSE (37) Nm':>24s} {'angle RMSE deg':>15s} {'torque RMSE Nm':>15s}"]
    for name, r in m["per_config"].items():
        if r.get("diverged"):
            lines.append(f"{name:14s} diverged")
            continue
        lines.append(f"{name:14s} {r['impedance_rmse_nm']:24.2f} {r['angle_tracking_rmse_deg']:15.3f} {r['torque_tracking_rmse_nm']:15.2f}")
    lines.append(f"paper (DOB 5 Hz, zeta 1.5): impedance RMSE {summary['paper']['impedance_rmse_nm']} Nm")
    return "\n".join(lines)
