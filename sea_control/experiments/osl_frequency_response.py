"""Experiment ``osl_frequency_response``: Table III of paper 001, offline.

Harris et al. (RA-L 2024), Sec. III-A/C: wavelets in theta_j imposed by the
environment motor (0.5-50 Hz, 0.1 rad, >= 2 s pauses, 5 repetitions per
frequency), least-squares phasors of theta_j and tau_s, theta_j/tau_s against
the designed compliance (26); magnitude RMSPE, phase RMSE and combined RMSPE
at 0.5 Hz, over [0.5, 5] and over (0.5, 50] Hz.

Three controller configurations run on the same (calibrated) testbed:

- ``dob_off``: the paper's controller without DOB (FSF (22) on the measured
  state, no latency compensation): compare with Table III "Off";
- ``dob_paper``: the paper's DOB (21) at f_q = 10 Hz, zeta = 0.7 with that FSF:
  compare with Table III "On" (the calibration check);
- ``dob_on``: our default design, the ``dob`` and ``fsf_controller`` sections
  as configured (latency-aware ``zpet`` DOB at 120 Hz with a leaky Q, FSF on
  the d-step prediction; docs/readme/osl_dob_experiments.md);
- ``dob_on_no_predictor`` / ``dob_on_predictor`` (with ``compare_predictor``):
  the same with the FSF predictor toggled, for comparison.

Before anything is simulated, each DOB configuration's loop (true plant, its
latency, DOB, FSF) is checked: a predicted-unstable one raises ParamError
with the predicted pole magnitude. The largest stable f_q for zeta 0.7 and
1.5 is computed for the paper's discretisation and for our default.
"""
from __future__ import annotations

import copy
from typing import Any, Dict, Mapping, Tuple

import numpy as np

from sea_control.core.dob_stability import max_stable_cutoff
from sea_control.core.freq_id import experiment_schedule, identify, table3_metrics, wavelet_signal
from sea_control.experiments.osl_loop import OSLLoop, osl_configurations, osl_tables, record_effective
from sea_control.params import ParamSpec, ParamTable

BANDS = ("0.5", "0.5-5", "0.5-50")
METRICS = ("magnitude_rmspe_pct", "phase_rmse_deg", "combined_rmspe_pct")


def _t3(mag: Tuple[float, float, float], ph: Tuple[float, float, float], comb: Tuple[float, float, float]) -> Dict[str, Dict[str, float]]:
    return {b: {"magnitude_rmspe_pct": mag[i], "phase_rmse_deg": ph[i], "combined_rmspe_pct": comb[i]} for i, b in enumerate(BANDS)}


#: Table III and Sec. IV of the paper.
PAPER: Dict[str, Any] = {
    "dob_off": _t3((28.0, 34.7, 46.2), (15.6, 12.2, 30.1), (36.3, 38.7, 53.2)),
    "dob_paper": _t3((7.2, 11.8, 31.1), (2.88, 14.9, 21.7), (8.9, 28.3, 47.0)),
    "dob_on": _t3((7.2, 11.8, 31.1), (2.88, 14.9, 21.7), (8.9, 28.3, 47.0)),
    "dob_max_stable_cutoff_hz": {"paper": {"0.7": 10.0, "1.5": 5.0}},
    "note": "paper figures: Table III (DOB On at f_q = 10 Hz, zeta = 0.7) and Sec. IV (trial-and-error DOB limits)",
}


def table3_bands_covered(v: Mapping[str, Any]) -> Any:
    """The frequency grid must start at 0.5 Hz and reach past 5 Hz (Table III bands)."""
    if v["f_lo_hz"] != 0.5 or v["f_hi_hz"] <= 5.0:
        return f"f_lo_hz = {v['f_lo_hz']}, f_hi_hz = {v['f_hi_hz']}: expected f_lo_hz = 0.5 and f_hi_hz > 5 Hz (Table III bands)"
    return None


def linear_grid_fills_bands(v: Mapping[str, Any]) -> Any:
    """A linear grid needs a frequency in (0.5, 5] Hz besides 0.5 Hz (the [0.5, 5] band)."""
    if v.get("spacing") == "linear" and v["step_hz"] > 5.0:
        return f"step_hz = {v['step_hz']} Hz with spacing linear: expected <= 5 Hz, so that [0.5, 5] Hz holds more than 0.5 Hz"
    return None


def experiment_table() -> ParamTable:
    """Section ``experiment`` of the frequency-response test."""
    S = ParamSpec
    return ParamTable("experiment", [
        S("f_lo_hz", 0.5, "lowest wavelet frequency", "Hz", 0.01, 200.0),
        S("f_hi_hz", 50.0, "highest wavelet frequency", "Hz", 0.01, 220.0),
        S("spacing", "log", "wavelet frequency grid: log (per_decade) or linear (step_hz); the paper does not state its grid",
          "", choices=("log", "linear")),
        S("per_decade", 5, "log-spaced frequencies per decade (Table III's band edges 0.5, 5, 50 Hz merged in when within f_lo_hz..f_hi_hz); spacing log", "", 1, 50),
        S("step_hz", 1.0, "linear grid: f_lo_hz, then every multiple of step_hz up to f_hi_hz (band edges 0.5, 5, 50 Hz merged in); spacing linear", "Hz", 0.05, 50.0),
        S("repetitions", 5, "wavelets per frequency (paper: 5)", "", 1, 50),
        S("cycles", 6.0, "sine cycles per wavelet (first/last cycle tapered and not fitted)", "", 3.0, 100.0),
        S("min_wavelet_s", 1.0, "shortest wavelet duration", "s", 0.0, 100.0),
        S("pause_s", 2.0, "pause between wavelets (paper: >= 2 s)", "s", 0.0, 100.0),
        S("amplitude_rad", 0.1, "wavelet amplitude in theta_j (paper: 0.1)", "rad", 1e-4, 1.0),
        S("paper_f_q_hz", 10.0, "the paper's DOB cutoff for dob_paper", "Hz", 0.1, 200.0),
        S("paper_zeta", 0.7, "the paper's DOB damping for dob_paper", "", 0.05, 10.0),
        S("design_for_plant_latency", True, "set dob/fsf_controller latency_samples (and dob.v_supply) to the plant's", ""),
        S("cutoff_scan_max_hz", 220.0, "upper end of the max-stable-cutoff scan", "Hz", 1.0, 225.0),
        S("run_paper_configs", True, "also run dob_off and dob_paper (the paper's controller)", ""),
        S("compare_predictor", True, "also run dob_on_predictor: our DOB with the FSF on the d-step prediction", ""),
    ], checks=(table3_bands_covered, linear_grid_fills_bands))


def tables() -> Dict[str, ParamTable]:
    """Sections: plant_sim, fsf_controller, dob (defaults: config/osl_testbed.yaml), experiment."""
    return osl_tables({"experiment": experiment_table()})


def configurations(params: Mapping[str, Mapping[str, Any]]) -> Dict[str, Dict[str, Dict[str, Any]]]:
    """The three controller configurations (resolved section dicts) of this experiment."""
    cfgs = osl_configurations(params)
    base, ex = cfgs["dob_on"], cfgs["dob_on"]["experiment"]
    if ex["compare_predictor"]:
        pr = copy.deepcopy(base)
        pr["fsf_controller"]["predictor.enable"] = not base["fsf_controller"]["predictor.enable"]
        cfgs["dob_on_predictor" if pr["fsf_controller"]["predictor.enable"] else "dob_on_no_predictor"] = pr
    return cfgs


def frequency_response(cfg: Mapping[str, Mapping[str, Any]], seed: int = 0, check: bool = True) -> Dict[str, Any]:
    """Run the wavelet test for one configuration; Table III metrics and the Bode points.

    Raises ParamError (before simulating) if the loop is predicted unstable and ``check``.
    """
    ex = cfg["experiment"]
    loop = OSLLoop.build(cfg, seed=seed, check=check)
    rho = loop.spectral_radius()
    sched = experiment_schedule(ex)
    amp = ex["amplitude_rad"]
    r = loop.run(sched[-1].t1 + 0.1, lambda t: wavelet_signal(t, sched, amp))
    num, den = loop.fsf.design.compliance_tf()                       # (26)
    out: Dict[str, Any] = {"spectral_radius": rho, "diverged": bool(r["diverged"])}
    if r["diverged"]:
        out["diverged_at_s"] = float(r["t"][-1])
        return out
    idf = identify(r["t"], r["theta_j"], r["tau_s"], sched)
    fs = np.array(sorted(idf))
    H = np.array([complex(idf[x]["H_re"], idf[x]["H_im"]) for x in fs])
    Hd = np.polyval(num, 2j * np.pi * fs) / np.polyval(den, 2j * np.pi * fs)
    out.update(table3_metrics(fs, H, Hd))
    out["bode"] = {
        "f_hz": fs.tolist(),
        "mag_ratio": (np.abs(H) / np.abs(Hd)).tolist(),
        "phase_err_deg": np.degrees(np.angle(H / Hd)).tolist(),
        "mag_sd_rel": [idf[x]["mag_sd"] / abs(h) for x, h in zip(fs, Hd)],
        "phase_sd_deg": [idf[x]["phase_sd_deg"] for x in fs],
    }
    out["peak_V_cmd"] = float(np.max(np.abs(r["V_cmd"])))
    return out


def stability_limits(cfgs: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> Dict[str, Dict[str, float]]:
    """Largest stable f_q [Hz] at zeta 0.7 and 1.5: paper's DOB (paper FSF), our default (our FSF)."""
    out: Dict[str, Dict[str, float]] = {}
    src = {"default": cfgs["dob_on"], "paper": cfgs.get("dob_paper", cfgs["dob_on"])}
    for name, cfg in src.items():
        loop = OSLLoop.build(cfg, check=False)
        variant = "paper" if name == "paper" else cfg["dob"]["variant"]
        hi = cfg["experiment"]["cutoff_scan_max_hz"]
        out[name] = {z: max_stable_cutoff(loop.plant.true, loop.dob.filter.p, cfg["plant_sim"]["latency_samples"],
                                          loop.fsf, float(z), variant, f_hi=hi, dob_latency=cfg["dob"]["latency_samples"],
                                          b_extra=loop._b_extra(), q_dc=cfg["dob"]["q_dc"] if name == "default" else 1.0)
                     for z in ("0.7", "1.5")}
    return out


def run(params: Mapping[str, Mapping[str, Any]], seed: int = 0) -> Dict[str, Any]:
    """Metrics of the experiment (see module docstring); ParamError for a predicted-unstable DOB."""
    cfgs = configurations(params)
    record_effective(params, cfgs)                      # summary.json: the values the run uses
    for name, cfg in cfgs.items():                      # reject before simulating anything
        OSLLoop.build(cfg, seed=seed, check=True)
    on = OSLLoop.build(cfgs["dob_on"], check=False)
    metrics: Dict[str, Any] = {
        "gains": {k: getattr(on.fsf.design, k) for k in ("K1", "K2", "B1", "B2")},
        "latency_samples": int(params["plant_sim"]["latency_samples"]),
        "dob_max_stable_cutoff_hz": stability_limits(cfgs),
    }
    for name, cfg in cfgs.items():
        res = frequency_response(cfg, seed=seed, check=False)
        metrics.setdefault("bode", {})[name] = res.pop("bode", None)
        metrics.setdefault("spectral_radius", {})[name] = res.pop("spectral_radius")
        metrics[name] = res
    metrics["dob_on_setting"] = {k: cfgs["dob_on"]["dob"][k] for k in ("variant", "f_q_hz", "zeta", "latency_samples")}
    return metrics


def format_table(summary: Mapping[str, Any]) -> str:
    """Table III layout: ours beside the paper, per configuration and band."""
    m, p = summary["metrics"], summary["paper"]
    short = {"magnitude_rmspe_pct": "Mag. RMSPE %", "phase_rmse_deg": "Phase RMSE deg", "combined_rmspe_pct": "Combined RMSPE %"}
    lines = [f"osl_frequency_response (latency {m['latency_samples']} samples; dob_on = {m['dob_on_setting']})",
             f"{'':18s}{'band':>8s} | " + " | ".join(f"{c + ' ours':>15s} {'paper':>6s}" for c in ("off", "paper-DOB", "default")),
             ]
    for met in METRICS:
        for b in BANDS:
            cells = []
            for c, pc in (("dob_off", "dob_off"), ("dob_paper", "dob_paper"), ("dob_on", "dob_on")):
                ours = m.get(c, {}).get(b, {}).get(met, float("nan")) if c in m and not m[c].get("diverged") else float("nan")
                cells.append(f"{ours:15.1f} {p[pc][b][met]:6.1f}")
            lines.append(f"{short[met]:18s}{b:>8s} | " + " | ".join(cells))
    c = m["dob_max_stable_cutoff_hz"]
    lines.append("max stable f_q [Hz] (computed):  " + ", ".join(
        f"{k} zeta={z}: {v:.1f}" for k in c for z, v in c[k].items()) + "   (paper, found by trial: 10 @ 0.7, 5 @ 1.5)")
    return "\n".join(lines)
