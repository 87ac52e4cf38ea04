"""Test the transmission-hysteresis hypothesis against Table III (DOB off) of paper 001.

Harris et al. (RA-L 2024), Table III and Sec. IV. Hypothesis (issue 2, sec. 7):
the DOB-off error comes from a hysteretic stage between the knee motor encoder
and the spring (:mod:`sea_sim.transmission`), not from motor-side friction.

This script reuses the helper-B experiment code by import
(:mod:`sea_control.experiments.osl_frequency_response`, which runs
:class:`~sea_control.experiments.osl_loop.OSLLoop` and the stability scan of
:mod:`sea_control.core.dob_stability`): it only sets plant overrides.

1. ``bound``: the analytic DC sensitivity of the encoder-based tau_s to a
   motor-node torque X (joint frame), K_s / (K_s + K1 + K2), and the largest
   magnitude change any element between encoder and spring can cause
   (X bounded by the spring torque: K_eff in [0, K_s] at the motor node).
2. ``scan``: DOB-off Table III cells on a grid of stage stiffness K_g and
   breakaway F_b (plausible and deliberately implausible values), motor-side
   friction at plausible values, latency 4 samples.
3. ``view``: at 0.5 Hz, the compliance error from the encoders (the paper's
   metric) beside the one from the true spring torque (a sensor behind the stage).
4. ``fit``: Nelder-Mead over log K_g, log F_b on the 9 DOB-off cells (the cell
   part of :mod:`sea_control.experiments.osl_calibrate`'s cost: sum of squared
   relative errors; its stability-limit terms are not used here).

Usage::

    python -m sea_sim.osl_hysteresis_fit bound
    python -m sea_sim.osl_hysteresis_fit scan [--per-decade 2] [--out runs/hysteresis_scan.json]
    python -m sea_sim.osl_hysteresis_fit fit  [--maxiter 20]
    python -m sea_sim.osl_hysteresis_fit view [--K-g 3000] [--F-b 3]   # encoder vs true torque at 0.5 Hz

Examples
--------
>>> b = dc_bound()
>>> round(b["sensitivity"], 5), round(b["max_mag_change_pct"], 2)
(0.01012, 1.01)
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import sys
from dataclasses import replace
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params
from sea_control.experiments.osl_loop import OSLLoop
from sea_control.params import ParamError

#: Motor-side friction at plausible values for an ActPack-class motor (motor frame, N m, N m s/rad).
PLAUSIBLE_MOTOR_FRICTION: Dict[str, float] = {
    "friction.coulomb_nm": 0.02, "friction.stiction_nm": 0.03, "friction.viscous_nms": 4.7e-3}
#: Short wavelet test for scanning/fitting (all three Table III bands covered, 1 repetition).
FIT_EXPERIMENT: Dict[str, Any] = {"per_decade": 2, "repetitions": 1, "pause_s": 1.0, "cycles": 6.0,
                                  "run_paper_configs": True, "compare_predictor": False}
#: Plausible OSL-class output stage (joint frame; assumptions in docs/readme/osl_transmission.md).
#: Not a fit: no stage value moves the encoder-based DOB-off error near Table III (see :func:`dc_bound`).
PLAUSIBLE_STAGE: Dict[str, Any] = {"enable.transmission_hysteresis": True, "transmission.stiffness_nm_rad": 3000.0,
                                   "transmission.breakaway_nm": 3.0, "transmission.elements": 3,
                                   "transmission.slip_fraction": 0.5, "transmission.backlash_rad": 0.0}


def params_for(plant: Mapping[str, Any], experiment: Optional[Mapping[str, Any]] = None, d: int = 4) -> Dict[str, Dict[str, Any]]:
    """Resolved sections: testbed defaults + latency d + plausible motor friction + ``plant``."""
    pl = {"latency_samples": d, **PLAUSIBLE_MOTOR_FRICTION, **plant}
    return resolve_params(fr.tables(), None, {"plant_sim": pl, "experiment": dict(FIT_EXPERIMENT, **(experiment or {}))})


def dc_bound(d: int = 4) -> Dict[str, float]:
    """DC sensitivity of the encoder tau_s to a motor-node torque, and the largest stage effect.

    At DC the FSF (22) gives -(K1 + K2) theta_a + K2 theta_j + tau_load + X = 0 at the
    motor node (joint frame). With tau_s = K_s (theta_j - theta_a) from the encoders,
    d tau_s / d X = -K_s / (K_s + K1 + K2). An element between the encoder and the
    spring changes the motor's load stiffness from K_s to K_eff in [0, K_s]
    (K_eff = K_s K_g / (K_s + K_g) elastic, ~0 when it slips), so the rendered DC
    stiffness K_s K1 / (K1 + K2 + K_eff) changes by at most the K_eff = 0 value.
    """
    loop = OSLLoop.build(fr.configurations(params_for({}, d=d))["dob_off"], check=False)
    g = loop.fsf.design
    Ks = loop.plant.true.K_s
    K1, K2 = g.K1, g.K2
    k_design = Ks * K1 / (K1 + K2 + Ks)
    k_slip = Ks * K1 / (K1 + K2)
    return {"K1": K1, "K2": K2, "K_s": Ks, "sensitivity": Ks / (Ks + K1 + K2),
            "X_needed_for_28pct_nm": 0.28 * k_design * 0.1 * (Ks + K1 + K2) / Ks,
            "max_mag_change_pct": 100.0 * (1.0 - k_design / k_slip)}


def evaluate(plant: Mapping[str, Any], experiment: Optional[Mapping[str, Any]] = None, d: int = 4,
             limits: bool = False, seed: int = 0) -> Dict[str, Any]:
    """DOB-off Table III cells (and optionally the paper-DOB stability limits) for plant overrides.

    Returns ``{"plant_sim": the plant values set (params-table names), "dob_off": the cells,
    "dob_max_stable_cutoff_hz": {"paper": {zeta: Hz}}}`` (the last with ``limits``)."""
    cfgs = fr.configurations(params_for(plant, experiment, d))
    off = fr.frequency_response(cfgs["dob_off"], seed=seed, check=False)
    # the plant values of the run, as the params tables name them (plant_sim.<param>; was "plant" + "d")
    out: Dict[str, Any] = {"plant_sim": {"latency_samples": d, **PLAUSIBLE_MOTOR_FRICTION, **plant}, "dob_off": off}
    if limits:   # sea_experiment's key for the same numbers (was "limits")
        out["dob_max_stable_cutoff_hz"] = {"paper": fr.stability_limits(cfgs)["paper"]}
    return out


def encoder_vs_true(plant: Mapping[str, Any], f_hz: float = 0.5, d: int = 4, seed: int = 0) -> Dict[str, float]:
    """0.5 Hz DOB-off compliance error seen from the encoders (the paper's tau_s) and from the true spring torque.

    Runs the DOB-off loop on one frequency (2 wavelets) and identifies theta_j / tau_s twice:
    with tau_s = K_s (phi_j - phi_a) / N (what the paper and the controller see) and with the
    true spring torque behind the stage (what a torque sensor at the spring would see).
    Returns magnitude ratio - 1 [%] and phase error [deg] of each against (26).
    """
    from sea_control.core.freq_id import identify, wavelet_schedule, wavelet_signal
    cfg = fr.configurations(params_for(plant, d=d))["dob_off"]
    ex = cfg["experiment"]
    loop = OSLLoop.build(cfg, seed=seed, check=False)
    sched = wavelet_schedule(np.array([f_hz]), 2, ex["cycles"], ex["min_wavelet_s"], ex["pause_s"])
    r = loop.run(sched[-1].t1 + 0.1, lambda t: wavelet_signal(t, sched, ex["amplitude_rad"]))
    num, den = loop.fsf.design.compliance_tf()
    Hd = np.polyval(num, 2j * np.pi * f_hz) / np.polyval(den, 2j * np.pi * f_hz)
    out: Dict[str, float] = {}
    for name, key in (("encoder", "tau_s"), ("true", "tau_s_true")):
        idf = identify(r["t"], r["theta_j"], r[key], sched)[f_hz]
        ratio = complex(idf["H_re"], idf["H_im"]) / Hd
        out[f"{name}_mag_err_pct"] = 100.0 * (abs(ratio) - 1.0)
        out[f"{name}_phase_err_deg"] = math.degrees(math.atan2(ratio.imag, ratio.real))
    out["tau_true_peak_nm"] = float(np.max(np.abs(r["tau_s_true"])))
    out["tau_encoder_peak_nm"] = float(np.max(np.abs(r["tau_s"])))
    return out


def cost(ev: Mapping[str, Any]) -> float:
    """Sum over the 9 DOB-off cells of ((ours - paper) / paper)^2 (inf if diverged)."""
    off = ev["dob_off"]
    if off.get("diverged"):
        return math.inf
    from sea_control.experiments.osl_calibrate import cell_cost

    return float(cell_cost(off))


def cells(ev: Mapping[str, Any]) -> List[float]:
    """The 9 DOB-off cells in Table III order (metric-major)."""
    return [ev["dob_off"][b][m] for m in fr.METRICS for b in fr.BANDS]


def stage(K_g: float, F_b: float, n: int = 3, alpha: float = 1.0, backlash: float = 0.0) -> Dict[str, Any]:
    """Plant overrides that switch the stage on with these values (joint frame)."""
    return {"enable.transmission_hysteresis": True, "transmission.stiffness_nm_rad": K_g,
            "transmission.breakaway_nm": F_b, "transmission.elements": n,
            "transmission.slip_fraction": alpha, "transmission.backlash_rad": backlash}


def scan(K_g: Sequence[float], F_b: Sequence[float], backlash: Sequence[float] = (0.0,),
         experiment: Optional[Mapping[str, Any]] = None, alpha: float = 1.0) -> List[Dict[str, Any]]:
    """Evaluate the grid (plus the stage-off reference first); prints one line each."""
    rows = []
    grid = [({}, "stage off")] + [(stage(k, f, alpha=alpha, backlash=b), stage_label(k, f, b))
                                  for k, f, b in itertools.product(K_g, F_b, backlash)]
    width = max(len(name) for _, name in grid)
    for pl, name in grid:
        ev = evaluate(pl, experiment)
        ev["cost"] = cost(ev)
        rows.append(ev)
        c = cells(ev) if not ev["dob_off"].get("diverged") else [float("nan")] * 9
        print(f"{name:{width}s} cost={ev['cost']:.3f} | " + " ".join(f"{x:5.1f}" for x in c), flush=True)
    return rows


def stage_label(K_g: float, F_b: float, backlash: float) -> str:
    """A grid point as the options that give it: ``--K-g 3000 --F-b 3 --backlash 0`` (was ``K_g=3000 F_b=3 b=0``)."""
    return f"--K-g {K_g:g} --F-b {F_b:g} --backlash {backlash:g}"


def fit(x0: Sequence[float] = (2000.0, 5.0), maxiter: int = 20,
        experiment: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """Nelder-Mead on log K_g, log F_b (3 elements, no backlash), plausible motor friction, d = 4."""
    from scipy.optimize import minimize
    memo: Dict[tuple, float] = {}

    def f(z: np.ndarray) -> float:
        K_g, F_b = float(np.exp(z[0])), float(np.exp(z[1]))
        key = (round(K_g, 3), round(F_b, 4))
        if key not in memo:
            memo[key] = cost(evaluate(stage(K_g, F_b), experiment)) if (1.0 <= K_g <= 1e7 and F_b <= 500) else 1e3
        return memo[key]

    res = minimize(f, np.log(np.asarray(x0, float)), method="Nelder-Mead",
                   options={"maxiter": maxiter, "xatol": 0.05, "fatol": 1e-3})
    K_g, F_b = (float(v) for v in np.exp(res.x))
    best = evaluate(stage(K_g, F_b), experiment, limits=True)
    best["cost"] = cost(best)
    best["n_evaluations"] = len(memo)
    return best


#: The options that set a parameter of the params tables (option -> section, parameter): a refused
#: value is named by the option the user typed and the ``section.param`` key it sets.
OPTION_KEYS: Dict[str, Tuple[str, str]] = {
    "--K-g": ("plant_sim", "transmission.stiffness_nm_rad"),
    "--F-b": ("plant_sim", "transmission.breakaway_nm"),
    "--backlash": ("plant_sim", "transmission.backlash_rad"),
    "--alpha": ("plant_sim", "transmission.slip_fraction"),
    "--per-decade": ("experiment", "per_decade"),
}
#: The modes each option acts in (given with another mode it would be ignored, silently) and its default.
OPTION_MODES: Dict[str, Tuple[Tuple[str, ...], Any]] = {
    "--K-g": (("scan", "view"), [191.0, 1000.0, 3000.0, 10000.0]),
    "--F-b": (("scan", "view"), [1.0, 5.0, 20.0]),
    "--backlash": (("scan", "view"), [0.0]),
    "--alpha": (("scan", "view"), 1.0),
    "--per-decade": (("scan", "fit"), FIT_EXPERIMENT["per_decade"]),
    "--maxiter": (("fit",), 20),
}
#: The header of the nine DOB-off cells (scan rows, fit's last line).
CELLS_HEADER = "cells: mag 0.5 [0.5,5] (0.5,50] | phase ... | combined ...; paper: " + " ".join(
    f"{x:5.1f}" for x in [fr.PAPER["dob_off"][b][m] for m in fr.METRICS for b in fr.BANDS])


def _dest(opt: str) -> str:
    return opt.lstrip("-").replace("-", "_")


def option_reason(opt: str, value: Any) -> Optional[str]:
    """Why ``value`` of option ``opt`` (one of :data:`OPTION_KEYS`) is refused by its parameter's table, or None.

    >>> option_reason("--K-g", 0.0)
    '--K-g 0: plant_sim.transmission.stiffness_nm_rad = 0.0 is out of range: expected 1 <= --K-g <= 1e+07 N m/rad'
    >>> option_reason("--F-b", 3.0) is None
    True
    """
    section, key = OPTION_KEYS[opt]
    spec = fr.tables()[section][key]
    r = fr.tables()[section].validate_one(key, value)
    if r is None:
        return None
    r = r.replace(f"expected {spec.range_text()}", f"expected {replace(spec, name=opt).range_text()}")
    shown = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{opt} {shown}: {r}"


def check_options(a: argparse.Namespace, given: Sequence[str]) -> Optional[str]:
    """Why the parsed options cannot be used (before any run, so no result is computed and lost), or None.

    ``given``: the options on the command line. One given with a mode that ignores it, a value its
    parameter's table refuses (named by the option and the ``section.param`` key), a grid point the
    plant table's cross-checks refuse, and ``--maxiter`` below 1 are refused.
    """
    for opt in given:
        modes = OPTION_MODES[opt][0]
        if a.mode not in modes:
            return f"{opt} has no effect in mode {a.mode}: expected it only with {' or '.join(modes)}"
    for opt in OPTION_KEYS:
        v = getattr(a, _dest(opt))
        for x in (v if isinstance(v, list) else [v]):
            r = option_reason(opt, x)
            if r:
                return r
    if a.maxiter < 1:
        return f"--maxiter {a.maxiter} is out of range: expected an integer >= 1 (Nelder-Mead iterations)"
    if a.mode in ("scan", "view"):
        for k, f, b in itertools.product(a.K_g, a.F_b, a.backlash):
            try:
                params_for(stage(k, f, alpha=a.alpha, backlash=b), {"per_decade": a.per_decade})
            except ParamError as e:
                return f"{stage_label(k, f, b)} --alpha {a.alpha:g}: {e}"
    return None


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="osl_hysteresis_fit", description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", choices=("bound", "scan", "fit", "view"), metavar="MODE",
                    help="bound, scan, fit or view (see the module docstring)")
    ap.add_argument("--per-decade", type=int, help="wavelet frequencies per decade (experiment.per_decade); scan, fit")
    ap.add_argument("--K-g", type=float, nargs="+", help="stage stiffness K_g [N m/rad] (plant_sim.transmission.stiffness_nm_rad); scan, view")
    ap.add_argument("--F-b", type=float, nargs="+", help="stage breakaway F_b [N m] (plant_sim.transmission.breakaway_nm); scan, view")
    ap.add_argument("--backlash", type=float, nargs="+", help="stage backlash [rad] (plant_sim.transmission.backlash_rad); scan, view")
    ap.add_argument("--alpha", type=float, help="share of K_g in the slip elements (plant_sim.transmission.slip_fraction); scan, view")
    ap.add_argument("--maxiter", type=int, help="Nelder-Mead iterations; fit")
    ap.add_argument("--out", default=None, help="JSON file of the result")
    a = ap.parse_args(argv)
    given = [opt for opt in OPTION_MODES if getattr(a, _dest(opt)) is not None]
    for opt in OPTION_MODES:
        if getattr(a, _dest(opt)) is None:
            setattr(a, _dest(opt), OPTION_MODES[opt][1])
    from sea_control.params import writable_file

    err = check_options(a, given)
    if err is None and a.out is not None:   # checked before the scan or fit, so no result is lost
        if a.out == "":
            err = "--out is empty: expected a file name (or leave --out out: the result is only printed)"
        elif a.out.endswith(("/", os.sep)):   # Path() drops the separator: it wrote a file of that name
            err = f"--out {a.out}: ends with {a.out[-1]!r}, a directory: expected a file name"
        elif writable_file(a.out):
            err = f"--out {a.out}: {writable_file(a.out)}"
    if err:
        print(f"osl_hysteresis_fit: error: {err}", file=sys.stderr)
        return 2
    try:
        return _run(a)
    except (ParamError, ValueError) as e:   # a stage or plant value the tables refuse: their reason, one line
        print(f"osl_hysteresis_fit: error: {e}", file=sys.stderr)
        return 2


def _run(a: argparse.Namespace) -> int:
    ex = {"per_decade": a.per_decade}
    if a.mode == "bound":
        res: Any = dc_bound()
        print(json.dumps(res, indent=2))
    elif a.mode == "view":
        res = {stage_label(k, f, b): encoder_vs_true(stage(k, f, alpha=a.alpha, backlash=b))
               for k, f, b in itertools.product(a.K_g, a.F_b, a.backlash)}
        width = max(len(name) for name in res)
        print(f"0.5 Hz, DOB off, --alpha {a.alpha:g}: encoder (the paper's metric) and true spring torque")
        for name, v in res.items():
            print(f"{name:{width}s} " + " ".join(f"{kk}={vv:.2f}" for kk, vv in v.items()), flush=True)
    elif a.mode == "scan":
        print(f"{CELLS_HEADER}   (--alpha {a.alpha:g})")
        res = scan(a.K_g, a.F_b, a.backlash, ex, a.alpha)
    else:
        res = fit(maxiter=a.maxiter, experiment=ex)
        print(json.dumps({k: res[k] for k in ("plant_sim", "cost", "dob_max_stable_cutoff_hz", "n_evaluations")},
                         indent=2, default=float))
        print(CELLS_HEADER)
        print("ours: " + " ".join(f"{x:5.1f}" for x in cells(res)))
    if a.out:
        from sea_control.params import write_file

        err = write_file(a.out, json.dumps(res, indent=2, default=float))
        if err:   # the path changed meanwhile, or the disk is full
            print(f"osl_hysteresis_fit: error: cannot write --out {a.out}: {err} "
                  "(the result is printed above)", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
