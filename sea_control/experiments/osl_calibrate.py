"""Calibrate the simulated OSL testbed against paper 001 (friction and loop latency).

Fits the gearbox Coulomb friction F_c, stiction F_s, viscous friction b_g
(motor frame) and the loop latency d (samples) so that

1. the DOB-off wavelet test reproduces the paper's whole DOB-off column of
   Table III (magnitude RMSPE, phase RMSE, combined RMSPE in the three bands);
2. the computed stability limit of the paper's own DOB discretisation (21)
   matches what the paper found on hardware (Sec. IV): about 10 Hz at
   zeta = 0.7 and 5 Hz at zeta = 1.5.

Cost: sum over the 9 Table III cells of ((ours - paper) / paper)^2, plus
``w_limits`` x the squared log-ratio of the computed limit at zeta 0.7 to
10 Hz and half that weight for zeta 1.5 against 5 Hz (found in the walking
test, not the wavelet test), plus a large penalty if the paper's DOB at
10 Hz / 0.7 is predicted unstable or marginal (limit below LIMIT_FLOOR_HZ =
10.3 Hz): it ran on the hardware.
For each latency d in the range, (F_c, F_s - F_c, b_g) is fitted by
Nelder-Mead in log coordinates; the best d wins.

``--form impedance`` fits the cells read on tau_s / theta_j instead of the
admittance (:func:`sea_control.core.freq_id.table3_metrics`); it reports the
paper's DOB at 10 Hz / 0.7 in both readings at the fitted friction, the check
that rules that reading out (docs/readme/issue2_audit.md, "Session 7").

Usage::

    python -m sea_control.experiments.osl_calibrate [--d 2 3 4 5] [--form admittance|impedance] [--out runs/calibration.json]

The result (JSON) holds the fitted values, the per-cell fit and the limits;
the fitted values are written into ``config/osl_testbed.yaml`` by hand (the
file is the default scenario; see docs/readme/osl_dob_experiments.md).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np
from scipy.optimize import minimize

from sea_control.core.freq_id import table3_metrics
from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params

#: Reduced test for the fit: all bands covered, 1 repetition (the simulation is seeded).
#: The paper's DOB ran at 10 Hz / zeta 0.7, so its computed limit must lie above that, with a small margin.
LIMIT_FLOOR_HZ = 10.3
FIT_EXPERIMENT = {"per_decade": 5, "repetitions": 1, "pause_s": 1.0, "cycles": 6.0, "run_paper_configs": True}


def base_params(d: int, friction: Mapping[str, float], experiment: Optional[Mapping[str, Any]] = None) -> Dict[str, Dict[str, Any]]:
    """Resolved parameters: testbed defaults with latency ``d`` and the given friction."""
    plant = {"latency_samples": d, **friction}
    return resolve_params(fr.tables(), None, {"plant_sim": plant, "experiment": dict(FIT_EXPERIMENT, **(experiment or {}))})


def paper_limits(d: int, linear: Optional[Mapping[str, Any]] = None) -> Dict[str, float]:
    """Largest stable f_q [Hz] of the paper's DOB, ``{"0.7": x, "1.5": y}``, at latency d.

    They depend on the linear loop only (``linear``: e.g. ``friction.viscous_nms``,
    ``mismatch.J``), not on Coulomb friction or stiction."""
    return fr.stability_limits(fr.configurations(base_params(d, dict(linear or {}))))["paper"]


def evaluate(d: int, F_c: float, F_s: float, b_g: float, seed: int = 0, limits: bool = True) -> Dict[str, Any]:
    """DOB-off Table III metrics and (optionally) the paper-DOB stability limits for one candidate."""
    params = base_params(d, {"friction.coulomb_nm": F_c, "friction.stiction_nm": F_s, "friction.viscous_nms": b_g})
    cfgs = fr.configurations(params)
    off = fr.frequency_response(cfgs["dob_off"], seed=seed, check=False)
    out: Dict[str, Any] = {"d": d, "F_c": F_c, "F_s": F_s, "b_g": b_g, "dob_off": off}
    if limits:
        out["limits"] = fr.stability_limits(cfgs)["paper"]
    return out


def reread(res: Mapping[str, Any], form: str) -> Mapping[str, Any]:
    """A frequency_response result with its Table III cells read in ``form`` (from its Bode points)."""
    if form == "admittance" or res.get("diverged"):
        return res
    b = res["bode"]
    r = np.asarray(b["mag_ratio"]) * np.exp(1j * np.radians(b["phase_err_deg"]))  # H / H_d per frequency
    return {**res, **table3_metrics(np.asarray(b["f_hz"]), r, np.ones_like(r), form=form)}


def cell_cost(off: Mapping[str, Any], bands: Sequence[str] = fr.BANDS) -> float:
    """The Table III part of :func:`cost`: relative squared errors of the DOB-off cells over ``bands``."""
    P = fr.PAPER["dob_off"]
    return sum(((off[b][m] - P[b][m]) / P[b][m]) ** 2 for b in bands for m in fr.METRICS)


def cost(ev: Mapping[str, Any], w_limits: float = 1.0, form: str = "admittance") -> float:
    """Fit cost of one evaluation (see module docstring); inf if the loop diverged."""
    off = reread(ev["dob_off"], form)
    if off.get("diverged"):
        return math.inf
    c = cell_cost(off)
    if "limits" in ev:
        for z, target, w in (("0.7", 10.0, w_limits), ("1.5", 5.0, 0.5 * w_limits)):
            lim = max(ev["limits"][z], 0.1)
            c += w * math.log(lim / target) ** 2
        if ev["limits"]["0.7"] < LIMIT_FLOOR_HZ:  # the paper ran its DOB at 10 Hz, zeta 0.7: it was stable
            c += 10.0 * (1.0 + LIMIT_FLOOR_HZ - ev["limits"]["0.7"])
    return c


def fit_latency(d: int, x0: Sequence[float] = (3.5, 0.5, 2e-3), maxiter: int = 40, w_limits: float = 1.0,
                form: str = "admittance", lim: Optional[Dict[str, float]] = None) -> Dict[str, Any]:
    """Nelder-Mead over log(F_c), log(F_s - F_c), log(b_g) at fixed latency d, cells read in ``form``;
    ``lim``: :func:`paper_limits` at x0's b_g, if the caller has them."""
    if lim is None:
        lim = paper_limits(d, {"friction.viscous_nms": float(x0[2])})   # at x0's b_g (not on Coulomb/stiction)
    cache: Dict[tuple, float] = {}

    def f(z: np.ndarray) -> float:
        F_c, dF, b_g = (float(np.exp(v)) for v in z)
        key = tuple(np.round(z, 6))
        if key not in cache and (F_c + dF > 5.0 or b_g > 0.1):
            cache[key] = 1e3                      # outside the fit's search box (F_s <= 5 N m, b_g <= 0.1 N m s/rad)
        if key not in cache:
            ev = evaluate(d, F_c, F_c + dF, b_g, limits=False)
            ev["limits"] = paper_limits(d, {"friction.viscous_nms": b_g})
            cache[key] = cost(ev, w_limits, form)
        return cache[key]

    res = minimize(f, np.log(np.asarray(x0, float)), method="Nelder-Mead",
                   options={"maxiter": maxiter, "xatol": 0.02, "fatol": 1e-3})
    F_c, dF, b_g = (float(np.exp(v)) for v in res.x)
    best = evaluate(d, F_c, F_c + dF, b_g)
    best["cost"] = cost(best, w_limits, form)
    best["form"] = form
    best["dob_off"] = reread(best["dob_off"], form)
    if form != "admittance":                  # the validation in both readings, at the fitted friction
        paper = fr.frequency_response(fr.configurations(base_params(d, {
            "friction.coulomb_nm": F_c, "friction.stiction_nm": F_c + dF, "friction.viscous_nms": b_g}))["dob_paper"], check=False)
        best["dob_paper"] = {"admittance": reread(paper, "admittance"), form: reread(paper, form)}
    best["n_evaluations"] = len(cache)
    best["limits_at_x0"] = lim
    return best


def fit_report(best: Mapping[str, Any]) -> List[str]:
    """Per-cell comparison lines (ours vs paper) of a fitted evaluation."""
    lines = [f"d = {best['d']} samples, F_c = {best['F_c']:.3f} N m, F_s = {best['F_s']:.3f} N m, "
             f"b_g = {best['b_g']:.2e} N m s/rad (motor frame), cost = {best.get('cost', float('nan')):.3f}"
             + (f", DOB-off cells read as {best['form']}" if best.get("form", "admittance") != "admittance" else "")]
    for m in fr.METRICS:
        cells = [f"{b}: {best['dob_off'][b][m]:.1f} ({fr.PAPER['dob_off'][b][m]:.1f})" for b in fr.BANDS]
        lines.append(f"  {m:20s} " + ", ".join(cells))
    for form, res in best.get("dob_paper", {}).items():
        cells = [f"{b}: {res[b]['magnitude_rmspe_pct']:.1f} ({fr.PAPER['dob_paper'][b]['magnitude_rmspe_pct']:.1f})"
                 for b in fr.BANDS] if not res.get("diverged") else ["diverged"]
        lines.append(f"  paper DOB 10 Hz, magnitude_rmspe_pct read as {form}: " + ", ".join(cells))
    if "limits" in best:
        lines.append(f"  paper-DOB max stable f_q: zeta 0.7 -> {best['limits']['0.7']:.1f} Hz (10), "
                     f"zeta 1.5 -> {best['limits']['1.5']:.1f} Hz (5)")
    return lines


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--d", type=int, nargs="+", default=[2, 3, 4, 5])
    ap.add_argument("--maxiter", type=int, default=40)
    ap.add_argument("--x0", type=float, nargs=3, default=[3.5, 0.5, 2e-3], metavar=("F_C", "F_S_MINUS_F_C", "B_G"))
    ap.add_argument("--w-limits", type=float, default=1.0)
    ap.add_argument("--form", choices=("admittance", "impedance"), default="admittance",
                    help="read the Table III cells on theta_j/tau_s (the paper's) or on tau_s/theta_j")
    ap.add_argument("--out", default="runs/calibration.json")
    args = ap.parse_args(argv)
    from sea_control.params import ParamError, writable_file, write_file

    err = writable_file(args.out)   # checked before the fit (minutes of it), so that no result is lost
    if err:
        print(f"osl_calibrate: error: --out {args.out}: {err}", file=sys.stderr)
        return 2
    if not all(math.isfinite(x) and x > 0 for x in args.x0):
        print(f"osl_calibrate: error: --x0 {' '.join(map(repr, args.x0))}: expected three positive numbers "
              "(F_c, F_s - F_c [N m], b_g [N m s/rad]; the fit runs on their logarithms)", file=sys.stderr)
        return 2
    results = []
    try:
        # a latency the FSF loop cannot run at is refused before any fit; the limits at x0's b_g are the fit's
        # first step (~1 s each), computed here once
        lims = {d: paper_limits(d, {"friction.viscous_nms": float(args.x0[2])}) for d in args.d}
        for d in args.d:
            best = fit_latency(d, x0=args.x0, maxiter=args.maxiter, w_limits=args.w_limits, form=args.form, lim=lims[d])
            results.append(best)
            print("\n".join(fit_report(best)), flush=True)
    except ParamError as e:
        print(f"osl_calibrate: error: {e}", file=sys.stderr)
        return 2
    winner = min(results, key=lambda r: r["cost"])
    print("\nbest:\n" + "\n".join(fit_report(winner)))
    err = write_file(args.out, json.dumps({"best": winner, "per_latency": results}, indent=2, default=float))
    if err:   # the path changed during the fit, or the disk is full
        print(f"osl_calibrate: error: cannot write --out {args.out}: {err} "
              "(the result is the 'best' printed above)", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
