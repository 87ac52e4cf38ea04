"""Experiment ``rfsea_force_step``: Fig. 4 of paper 000, P-only vs P+DOB at 5 N desired.

``sea_experiment rfsea_force_step [--set section.param=value] [--seed N] [--out DIR]``

The load is locked (``plant_sim.arm_locked``), as a force-tracking bench test
needs: the spring force is held at the desired force by the force loop alone.
The same true plant (friction, mismatch, quantisation, noise, latency) runs
twice from the same seed, once with the P controller + feedforward alone
(``dob.enabled = false``) and once with the DOB added. The steady bias is the
mean of the *measured* spring force (what Fig. 4 plots) minus the desired
force over the last ``force_step.settle_window`` seconds; the bias of the true
force on the load is reported beside it (it also contains the spring-rate
mismatch, which no controller that uses the spring as its sensor can see).
"""
from __future__ import annotations

from typing import Any, Dict, Mapping

import numpy as np

from sea_control.core.force_control import ForceController, force_table
from sea_control.params import ParamSpec, ParamTable
from sea_sim.rfsea_linkage import RFSEAPlant, plant_table

PAPER: Dict[str, Any] = {"p_only_bias_n": 0.8, "p_dob_bias_n": 0.0, "F_desired_n": 5.0,
                         "note": "Fig. 4: P-only biased by about 0.8 N; P+DOB follows the desired force"}


def tables() -> Dict[str, ParamTable]:
    S = ParamSpec
    exp = ParamTable("force_step", [
        S("F_desired", 5.0, "desired force step (Fig. 4: 5 N)", "N", -800.0, 800.0),
        S("t_step", 0.5, "time of the step", "s", 0.0, 100.0),
        S("duration", 4.0, "length of each run", "s", 0.1, 600.0),
        S("settle_window", 1.5, "window at the end over which the bias is averaged", "s", 0.01, 600.0),
    ], checks=(lambda v: None if v["settle_window"] < v["duration"] - v["t_step"] else
               f"settle_window = {v['settle_window']} s must be shorter than duration - t_step = {v['duration'] - v['t_step']} s",))
    return {"plant_sim": plant_table(), "dob": force_table(), "force_step": exp}


def run_once(plant_params: Mapping[str, Any], dob_params: Mapping[str, Any], exp: Mapping[str, Any], seed: int) -> Dict[str, np.ndarray]:
    """One force-step run; returns time, desired, measured and true force, and the DOB estimate."""
    pp = dict(plant_params)
    pp["arm_locked"] = True
    plant = RFSEAPlant(pp, seed=seed)
    fc = ForceController(dob_params)
    n = int(round(exp["duration"] / plant.T_s))
    out = {k: np.zeros(n) for k in ("t", "F_d", "F_s", "F_true", "d_hat", "tau_m")}
    for k in range(n):
        y = plant.measure()
        F_d = exp["F_desired"] if y.t >= exp["t_step"] - 1e-12 else 0.0
        tau = fc.update(F_d, y.F_s)
        tr = plant.truth()
        out["t"][k], out["F_d"][k], out["F_s"][k], out["F_true"][k], out["d_hat"][k], out["tau_m"][k] = (
            y.t, F_d, y.F_s, tr["F_l"], fc.d_hat, tau)
        plant.step(tau)
    return out


def run(params: Mapping[str, Mapping[str, Any]], seed: int = 0) -> Dict[str, Any]:
    """Both runs; metrics ``p_only_bias_n``, ``p_dob_bias_n`` (measured force) and their true-force twins."""
    exp = params["force_step"]
    metrics: Dict[str, Any] = {}
    for label, on in (("p_only", False), ("p_dob", True)):
        dp = dict(params["dob"])
        dp["dob.enabled"] = on
        r = run_once(params["plant_sim"], dp, exp, seed)
        w = r["t"] >= exp["duration"] - exp["settle_window"] - 1e-12
        Fd = exp["F_desired"]
        metrics[f"{label}_bias_n"] = float(np.mean(r["F_s"][w]) - Fd)
        metrics[f"{label}_true_bias_n"] = float(np.mean(r["F_true"][w]) - Fd)
        metrics[f"{label}_ripple_rms_n"] = float(np.std(r["F_s"][w]))
        after = r["t"] >= exp["t_step"]
        err = np.abs(r["F_s"][after] - Fd)
        outside = np.nonzero(err > 0.1 * abs(Fd))[0]
        metrics[f"{label}_settle_s"] = float(r["t"][after][outside[-1]] - exp["t_step"]) if outside.size else 0.0
    return metrics


def format_table(summary: Mapping[str, Any]) -> str:
    m, p = summary["metrics"], summary["paper"]
    Fd = summary["parameters"]["force_step"]["F_desired"]
    rows = [
        f"rfsea_force_step (Fig. 4), desired force {Fd:g} N, seed {summary['seed']}",
        f"{'metric':34s} {'this run':>10s} {'paper':>8s}",
        f"{'P-only steady bias (measured) [N]':34s} {m['p_only_bias_n']:10.4f} {'~' + str(p['p_only_bias_n']):>8s}",
        f"{'P+DOB steady bias (measured) [N]':34s} {m['p_dob_bias_n']:10.4f} {'~0':>8s}",
        f"{'P-only bias, true force [N]':34s} {m['p_only_true_bias_n']:10.4f} {'-':>8s}",
        f"{'P+DOB bias, true force [N]':34s} {m['p_dob_true_bias_n']:10.4f} {'-':>8s}",
        f"{'P-only ripple rms [N]':34s} {m['p_only_ripple_rms_n']:10.4f} {'-':>8s}",
        f"{'P+DOB ripple rms [N]':34s} {m['p_dob_ripple_rms_n']:10.4f} {'-':>8s}",
        f"{'P+DOB settling to 10 % [s]':34s} {m['p_dob_settle_s']:10.3f} {'-':>8s}",
        "target: |P+DOB bias| < 0.02 N",
    ]
    return "\n".join(rows)
