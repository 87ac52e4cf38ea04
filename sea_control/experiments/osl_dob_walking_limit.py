"""Experiment ``osl_dob_walking_limit``: time-domain stability limit of the paper's DOB (paper 001).

Harris et al. (RA-L 2024), Sec. IV: "By trial and error, the DOB was found to
be stable for f_q <= 10 Hz and zeta = 0.7 during the frequency domain wavelet
tests, and f_q <= 5 Hz and zeta = 1.5 for the level walking time domain test."
The linear analysis of the paper's discretisation (21) on the calibrated
testbed (:mod:`sea_control.core.dob_stability`) gives 10.3 Hz at zeta 0.7 and
14.1 Hz at zeta 1.5. Here the limit is *simulated* instead, on the nonlinear
calibrated testbed (saturation, stiction/Coulomb friction, latency, mismatch,
quantisation, noise), with the paper's controller (FSF (22) on the measured
state, DOB (21) ``variant = paper``, the ``dob_paper`` configuration of
:func:`~sea_control.experiments.osl_loop.osl_configurations`), in both tests:

- ``walking``: the walking perturbation test (34)-(37) of
  :mod:`~sea_control.experiments.osl_walking_perturbation` (80 kg, 1.2 s
  stride, feedforward (16), 5 deg pulses on strides 1, 3, ...);
- ``frequency``: the wavelet test of Table III (0.5-50 Hz, 0.1 rad, 2 s pauses).

Criterion ("unstable", stated once, applied to every grid point):

- *diverged*: |phi_a| > 500 rad (:meth:`OSLLoop.run`), or
- *saturation-locked*: the DOB estimate sits at its +-2 v_supply bound in more
  than ``clamp_frac_max`` of the evaluated samples, or the driver clips the
  command in more than ``vsat_frac_max`` of them, or
- *sustained oscillation*: the RMS of a spring-torque signal band-passed to
  [``band_lo_hz``, ``band_hi_hz``] = [8, 60] Hz (the loop's oscillatory modes,
  12-18 Hz here; the gait is below 6 Hz; slow stiction hunting is reported
  apart as ``hunt_nm``) exceeds a threshold. Walking: the signal is
  tau_s - tau_s,des from the first pulse (t = one stride) to the end, and the
  threshold is ``osc_ratio_max`` = 2 times the same RMS of the DOB-off loop on
  the same testbed (its own stick-slip transients excite the same modes).
  Frequency test: the signal is tau_s in the pauses after the wavelets, from
  ``settle_s`` after each wavelet, and the threshold ``fr_osc_max_nm`` =
  0.5 N m (10 % of the 5 N m torque of the 0.1 rad wavelet at low frequency);
  the DOB-off loop is at 0.001 N m there.

The thresholds are choices; ``threshold_sensitivity`` gives the limits with
each threshold's excess halved and doubled. The limit is the largest grid
f_q below the first unstable grid point. ``ablations`` repeats the walking
sweep with one effect switched off (or the latency set to 1) to find the
mechanism; ``supply_scan_v`` repeats it at lower driver supplies. Results: docs/readme/osl_dob_walking_limit.md.

Examples
--------
>>> sorted(tables())
['dob', 'experiment', 'fsf_controller', 'gait_trajectory', 'plant_sim']
>>> limit_from_rows([{"f_q_hz": 4.0, "unstable": False}, {"f_q_hz": 6.0, "unstable": True}])
(4.0, 6.0)
"""
from __future__ import annotations

import copy
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from scipy import signal

from sea_control.core.dob_stability import max_stable_cutoff
from sea_control.core.freq_id import log_frequencies, wavelet_schedule, wavelet_signal
from sea_control.core.gait import gait_table
from sea_control.experiments.osl_loop import OSLLoop, osl_configurations, osl_tables
from sea_control.experiments.osl_walking_perturbation import walking_run
from sea_control.params import ParamError, ParamSpec, ParamTable

PAPER: Dict[str, Any] = {
    "limit_hz": {"walking": {"1.5": 5.0}, "frequency": {"0.7": 10.0}},
    "note": "Sec. IV: stable for f_q <= 10 Hz at zeta 0.7 (wavelet test) and f_q <= 5 Hz at zeta 1.5 (walking test), by trial and error",
}

#: plant_sim overrides that switch one effect off (``latency``: the 1-sample minimum)
ABLATIONS: Dict[str, Dict[str, Any]] = {
    "saturation": {"enable.saturation": False},
    "stiction": {"enable.stiction": False},              # Stribeck peak off, Coulomb F_c stays
    "dry_friction": {"enable.coulomb": False, "enable.stiction": False},
    "latency": {"latency_samples": 1},
    "mismatch": {"enable.mismatch": False},
    "quantisation": {"enable.quantisation": False},
    "noise": {"enable.noise": False},
}
TESTS = ("walking", "frequency")


def _grid_ok(v: Mapping[str, Any]) -> Optional[str]:
    """Why the sweep grid is empty, or None (an empty one ran nothing, wrote its summary, then the table crashed)."""
    for k, what in (("zetas", "damping ratio zeta"), ("f_q_grid_hz", "DOB cutoff f_q")):
        if len(v[k]) < 1:
            return f"{k} is empty: expected at least one {what} to sweep"
    return None


def experiment_table() -> ParamTable:
    """Section ``experiment``: the sweep, the criterion and the two tests."""
    S = ParamSpec
    return ParamTable("experiment", [
        S("zetas", [0.7, 1.5], "Q-filter damping ratios zeta (18) swept", "", 0.05, 10.0),
        S("f_q_grid_hz", [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 16.0, 18.0, 20.0, 25.0, 30.0],
          "DOB cutoffs f_q (18) swept, ascending", "Hz", 0.1, 200.0),
        S("tests", ["walking", "frequency"], "tests run: walking and/or frequency", ""),
        S("ablations", list(ABLATIONS), "effects switched off one at a time in the walking sweep (empty: none)", ""),
        S("fr_ablations", ["dry_friction"], "effects switched off one at a time in the frequency sweep (empty: none)", ""),
        S("strides", 6, "walking strides simulated (pulses on 1, 3, ...)", "", 2, 1000),
        S("fade_in_s", 0.6, "walking reference fade-in from rest", "s", 0.0, 10.0),
        S("band_lo_hz", 8.0, "lower edge of the oscillation band (walking)", "Hz", 0.1, 200.0),
        S("band_hi_hz", 60.0, "upper edge of the oscillation band (walking)", "Hz", 0.2, 220.0),
        S("osc_ratio_max", 2.0, "walking: unstable above this ratio of band RMS to the DOB-off loop's", "", 1.0, 100.0),
        S("clamp_frac_max", 0.01, "unstable if V^_d sits at +-2 v_supply in more than this fraction of samples", "", 0.0, 1.0),
        S("vsat_frac_max", 0.25, "unstable if the driver clips V_cmd in more than this fraction of samples", "", 0.0, 1.0),
        S("fr_per_decade", 5, "wavelet frequencies per decade, 0.5-50 Hz", "", 1, 50),
        S("fr_repetitions", 1, "wavelets per frequency", "", 1, 50),
        S("fr_pause_s", 2.0, "pause after each wavelet (paper: >= 2 s)", "s", 0.5, 100.0),
        S("fr_amplitude_rad", 0.1, "wavelet amplitude in theta_j (paper: 0.1)", "rad", 1e-4, 1.0),
        S("settle_s", 0.5, "frequency test: pause samples from this long after each wavelet are evaluated", "s", 0.0, 10.0),
        S("fr_osc_max_nm", 0.5, "frequency test: unstable above this band RMS of tau_s in the pauses (10 % of the 5 N m wavelet torque)", "N m", 0.0, 100.0),
        S("supply_scan_v", [41.0, 42.0, 44.0], "walking sweep repeated at these driver supplies (empty: none)", "V", 1.0, 1000.0),
        S("cutoff_scan_max_hz", 60.0, "upper end of the linear max-stable-cutoff scan", "Hz", 1.0, 225.0),
    ], checks=(_grid_ok,))


def tables() -> Dict[str, ParamTable]:
    """Sections plant_sim, fsf_controller, dob (config/osl_testbed.yaml), gait_trajectory, experiment."""
    return osl_tables({"gait_trajectory": gait_table(), "experiment": experiment_table()})


def _configs(params: Mapping[str, Mapping[str, Any]], plant_changes: Mapping[str, Any]) -> Dict[str, Dict[str, Dict[str, Any]]]:
    """``dob_off`` and ``dob_paper`` of the testbed with ``plant_changes`` applied (before the latency design)."""
    p = copy.deepcopy({k: dict(v) for k, v in params.items()})
    p["plant_sim"].update(plant_changes)
    ex = p["experiment"]
    p["experiment"] = {"design_for_plant_latency": True, "run_paper_configs": True, "paper_f_q_hz": 5.0,
                       "paper_zeta": 1.5, "strides": ex["strides"], "fade_in_s": ex["fade_in_s"], "rmse_window": "stride"}
    cfgs = osl_configurations(p)
    return {"dob_off": cfgs["dob_off"], "dob_paper": cfgs["dob_paper"]}


def _band_problem(ex: Mapping[str, Any], T_s: float) -> Optional[str]:
    """Why the oscillation band [band_lo_hz, band_hi_hz] cannot be used at the sample time ``T_s``, or None
    (it was a scipy traceback after the first sweep; a band edge above 0.45 f_s was clipped silently)."""
    lo, hi, top = float(ex["band_lo_hz"]), float(ex["band_hi_hz"]), 0.45 / T_s
    if not lo < hi:
        return f"experiment.band_lo_hz = {lo:g} Hz, band_hi_hz = {hi:g} Hz: expected band_lo_hz < band_hi_hz"
    if hi > top:
        return (f"experiment.band_hi_hz = {hi:g} Hz is above 0.45 of the sample rate ({top:g} Hz at T_s = {T_s:g} s): "
                f"expected band_hi_hz <= {top:g} Hz")
    return None


def _band_rms(x: np.ndarray, lo: float, hi: float, fs: float) -> Tuple[float, float]:
    """(RMS [unit of x], peak frequency [Hz]) of x band-passed to [lo, hi] (4th-order Butterworth, zero phase;
    :func:`_band_problem` holds lo < hi <= 0.45 fs)."""
    b, a = signal.butter(4, [lo, hi], btype="band", fs=fs)
    y = signal.filtfilt(b, a, x) if len(x) > 3 * max(len(a), len(b)) else np.zeros_like(x)
    spec = np.abs(np.fft.rfft(y * np.hanning(len(y))))
    f = np.fft.rfftfreq(len(y), 1.0 / fs)
    return float(np.sqrt(np.mean(y * y))), float(f[int(np.argmax(spec))])


def _saturation(r: Mapping[str, np.ndarray], sl: slice, v_supply: float) -> Dict[str, float]:
    return {"clamp_frac": float(np.mean(np.abs(r["V_hat"][sl]) >= 2.0 * v_supply * (1 - 1e-9))),
            "vsat_frac": float(np.mean(np.abs(r["V_cmd"][sl]) > v_supply))}


def walking_measure(cfg: Mapping[str, Mapping[str, Any]], seed: int = 0) -> Dict[str, Any]:
    """Walking test of one configuration: band RMS of tau_s - tau_s,des from the first pulse, saturation fractions."""
    ex = cfg["experiment"]
    r = walking_run(cfg, seed=seed, check=False, keep_signals=True)["signals"]
    T = float(r["t"][1] - r["t"][0])
    k0 = int(round(float(cfg["gait_trajectory"]["stride_period_s"]) / T))
    sl = slice(k0, len(r["t"]))
    out: Dict[str, Any] = {"diverged": bool(r["diverged"])}
    if r["diverged"] or len(r["t"]) <= k0 + 50:
        return dict(out, diverged=True, osc_nm=float("inf"), f_peak_hz=float("nan"), clamp_frac=1.0, vsat_frac=1.0)
    e = (r["tau_s"] - r["tau_s_des"])[sl]
    out["osc_nm"], out["f_peak_hz"] = _band_rms(e, ex["band_lo_hz"], ex["band_hi_hz"], 1.0 / T)
    out.update(_saturation(r, sl, float(cfg["plant_sim"]["v_supply"])))
    return out


def frequency_measure(cfg: Mapping[str, Mapping[str, Any]], seed: int = 0) -> Dict[str, Any]:
    """Wavelet test of one configuration: tau_s in the pauses after the wavelets, saturation fractions.

    ``osc_nm``: RMS of tau_s band-passed to [band_lo_hz, band_hi_hz] per pause (the criterion);
    ``hunt_nm``: RMS of tau_s with each pause's mean removed (includes slow stiction hunting).
    """
    ex = cfg["experiment"]
    sched = wavelet_schedule(log_frequencies(0.5, 50.0, ex["fr_per_decade"]), ex["fr_repetitions"], 6.0, 1.0,
                             ex["fr_pause_s"])
    amp = ex["fr_amplitude_rad"]
    loop = OSLLoop.build(cfg, seed=seed, check=False)
    t_end = sched[-1].t1 + ex["fr_pause_s"]
    r = loop.run(t_end, lambda t: wavelet_signal(t, sched, amp))
    t = r["t"]
    out: Dict[str, Any] = {"diverged": bool(r["diverged"])}
    if r["diverged"] or t[-1] < t_end - 0.1:
        return dict(out, diverged=True, osc_nm=float("inf"), hunt_nm=float("inf"), f_peak_hz=float("nan"),
                    clamp_frac=1.0, vsat_frac=1.0)
    fs = 1.0 / float(t[1] - t[0])
    ends = [w.t0 for w in sched[1:]] + [t_end]
    parts = [r["tau_s"][(t >= w.t1 + ex["settle_s"]) & (t < e)] for w, e in zip(sched, ends)]
    parts = [p for p in parts if len(p) > 60]
    res = np.concatenate([p - p.mean() for p in parts])
    band = [_band_rms(p, ex["band_lo_hz"], ex["band_hi_hz"], fs) for p in parts]
    n = np.array([len(p) for p in parts], float)
    out["osc_nm"] = float(np.sqrt(np.sum(n * np.array([b[0] for b in band]) ** 2) / np.sum(n)))
    out["f_peak_hz"] = max(band)[1]                       # peak frequency of the worst pause
    out["hunt_nm"] = float(np.sqrt(np.mean(res * res)))
    out.update(_saturation(r, slice(0, len(t)), float(cfg["plant_sim"]["v_supply"])))
    return out


def classify(m: Mapping[str, Any], ex: Mapping[str, Any], test: str, baseline_osc_nm: Optional[float]) -> Tuple[bool, str]:
    """(unstable, reason) of one measurement by the module's criterion ('' when stable).

    >>> ex = {"clamp_frac_max": 0.01, "vsat_frac_max": 0.25, "osc_ratio_max": 2.0, "fr_osc_max_nm": 0.5}
    >>> classify({"diverged": False, "clamp_frac": 0.0, "vsat_frac": 0.05, "osc_nm": 1.2}, ex, "walking", 1.0)
    (False, '')
    >>> classify({"diverged": False, "clamp_frac": 0.0, "vsat_frac": 0.05, "osc_nm": 2.5}, ex, "walking", 1.0)
    (True, 'oscillation 2.50 x DOB off')
    """
    if m["diverged"]:
        return True, "diverged"
    if m["clamp_frac"] > ex["clamp_frac_max"]:
        return True, f"V^_d clamped {100 * m['clamp_frac']:.1f} %"
    if m["vsat_frac"] > ex["vsat_frac_max"]:
        return True, f"driver saturated {100 * m['vsat_frac']:.1f} %"
    if test == "walking":
        ratio = m["osc_nm"] / float(baseline_osc_nm)
        return (True, f"oscillation {ratio:.2f} x DOB off") if ratio > ex["osc_ratio_max"] else (False, "")
    return (True, f"pause oscillation {m['osc_nm']:.2f} N m") if m["osc_nm"] > ex["fr_osc_max_nm"] else (False, "")


def limit_from_rows(rows: Sequence[Mapping[str, Any]]) -> Tuple[float, float]:
    """(largest stable f_q below the first unstable one, first unstable f_q) [Hz]; inf when none is unstable."""
    last, rows = 0.0, sorted(rows, key=lambda r: r["f_q_hz"])
    for r in rows:
        if r["unstable"]:
            return last, float(r["f_q_hz"])
        last = float(r["f_q_hz"])
    return last, float("inf")


def linear_limit(cfg: Mapping[str, Mapping[str, Any]], zeta: float, f_hi: float) -> float:
    """Largest stable f_q [Hz] of the paper's DOB predicted by the linear loop analysis (dob_stability)."""
    loop = OSLLoop.build(cfg, check=False)
    return max_stable_cutoff(loop.plant.true, loop.dob.filter.p, int(cfg["plant_sim"]["latency_samples"]), loop.fsf,
                             float(zeta), "paper", f_hi=f_hi, b_extra=loop._b_extra(), q_dc=1.0)


def sweep(params: Mapping[str, Mapping[str, Any]], test: str, plant_changes: Optional[Mapping[str, Any]] = None,
          seed: int = 0, dob_changes: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """One test over zetas x f_q grid: rows, simulated and linear limits, the DOB-off baseline.

    ``plant_changes`` go to ``plant_sim`` before the latency design, ``dob_changes`` to the
    paper DOB's ``dob`` section (e.g. ``{"v_supply": 1e4}``: no +-2 v_supply bound on V^_d).
    """
    ex = params["experiment"]
    cfgs = _configs(params, plant_changes or {})
    for c in cfgs.values():
        c["experiment"] = dict(c["experiment"], **ex)
    cfgs["dob_paper"]["dob"].update(dob_changes or {})
    measure = walking_measure if test == "walking" else frequency_measure
    base = measure(cfgs["dob_off"], seed)
    out: Dict[str, Any] = {"dob_off": base, "by_zeta": {}}
    for z in ex["zetas"]:
        rows: List[Dict[str, Any]] = []
        for f in sorted(ex["f_q_grid_hz"]):
            cfg = copy.deepcopy(cfgs["dob_paper"])
            cfg["dob"].update(f_q_hz=float(f), zeta=float(z))
            m = measure(cfg, seed)
            m["unstable"], m["reason"] = classify(m, ex, test, base["osc_nm"])
            m["f_q_hz"] = float(f)
            m["spectral_radius"] = OSLLoop.build(cfg, check=False).spectral_radius()
            rows.append(m)
        lim, first = limit_from_rows(rows)
        out["by_zeta"][str(z)] = {"limit_hz": lim, "first_unstable_hz": first, "rows": rows,
                                  "linear_limit_hz": linear_limit(cfgs["dob_paper"], z, ex["cutoff_scan_max_hz"])}
    return out


def sensitivity(s: Mapping[str, Any], ex: Mapping[str, Any], test: str) -> Dict[str, Dict[str, float]]:
    """Simulated limit [Hz] per zeta when the oscillation threshold is halved, kept or doubled (ratio for walking)."""
    key = "osc_ratio_max" if test == "walking" else "fr_osc_max_nm"
    out: Dict[str, Dict[str, float]] = {}
    for k in (0.5, 1.0, 2.0):
        val = 1.0 + (ex[key] - 1.0) * k if test == "walking" else ex[key] * k
        e2 = dict(ex, **{key: val})
        out[f"{val:g}"] = {z: limit_from_rows([dict(r, unstable=classify(r, e2, test, s["dob_off"]["osc_nm"])[0])
                                               for r in b["rows"]])[0] for z, b in s["by_zeta"].items()}
    return out


def run(params: Mapping[str, Mapping[str, Any]], seed: int = 0) -> Dict[str, Any]:
    """Walking and frequency sweeps on the calibrated testbed, the walking ablations and the supply scan."""
    ex = params["experiment"]
    bad = [t for t in ex["tests"] if t not in TESTS] + [a for a in ex["ablations"] + ex["fr_ablations"] if a not in ABLATIONS]
    if bad:
        raise ParamError(f"experiment.tests/ablations: unknown {bad}: expected tests from {TESTS}, ablations from {tuple(ABLATIONS)}")
    band = _band_problem(ex, float(params["plant_sim"]["nominal.T_s"]))
    if band:
        raise ParamError(band)
    m: Dict[str, Any] = {"latency_samples": int(params["plant_sim"]["latency_samples"]),
                         "v_supply": float(params["plant_sim"]["v_supply"]), "tests": {}, "ablations": {}, "fr_ablations": {}, "supply": {}}
    for test in ex["tests"]:
        m["tests"][test] = sweep(params, test, seed=seed)
    for name in ex["ablations"]:
        m["ablations"][name] = sweep(params, "walking", ABLATIONS[name], seed)
    for name in ex["fr_ablations"]:
        m["fr_ablations"][name] = sweep(params, "frequency", ABLATIONS[name], seed)
    for v in ex["supply_scan_v"]:
        m["supply"][f"{v:g}"] = sweep(params, "walking", {"v_supply": float(v)}, seed)
    m["limit_hz"] = {t: {z: v["limit_hz"] for z, v in s["by_zeta"].items()} for t, s in m["tests"].items()}
    m["linear_limit_hz"] = {z: v["linear_limit_hz"] for s in m["tests"].values() for z, v in s["by_zeta"].items()}
    m["threshold_sensitivity"] = {t: sensitivity(s, ex, t) for t, s in m["tests"].items()}
    return m


def _cell(r: Mapping[str, Any]) -> str:
    return ("U" if r["unstable"] else "s") + f" {r['osc_nm']:.2f}"


def format_table(summary: Mapping[str, Any]) -> str:
    """Grid tables (s/U, oscillation measure in N m), limits beside the paper's and the linear prediction."""
    m = summary["metrics"]
    lines = [f"osl_dob_walking_limit (paper's DOB (21) + paper's FSF; latency {m['latency_samples']} samples)"]
    sweeps = (list(m["tests"].items()) + [(f"walking, {a} off", s) for a, s in m["ablations"].items()]
              + [(f"frequency, {a} off", s) for a, s in m.get("fr_ablations", {}).items()]
              + [(f"walking, v_supply {v} V", s) for v, s in m["supply"].items()])
    for test, s in sweeps:
        zs = list(s["by_zeta"])
        lines.append(f"\n[{test}]  DOB off: {s['dob_off']['osc_nm']:.2f} N m   (s stable / U unstable, measure N m)")
        lines.append(f"{'f_q Hz':>7s} " + " ".join(f"{'zeta ' + z:>16s}" for z in zs))
        for i, r0 in enumerate(s["by_zeta"][zs[0]]["rows"]):
            lines.append(f"{r0['f_q_hz']:7.1f} " + " ".join(f"{_cell(s['by_zeta'][z]['rows'][i]):>16s}" for z in zs))
        for z in zs:
            b = s["by_zeta"][z]
            lines.append(f"zeta {z}: simulated limit {b['limit_hz']:.1f} Hz (first unstable {b['first_unstable_hz']:.1f}), "
                         f"linear {b['linear_limit_hz']:.1f} Hz")
    for t, sens in m.get("threshold_sensitivity", {}).items():
        lines.append(f"threshold sensitivity ({t}): " + "; ".join(f"{k}: " + ", ".join(f"zeta {z} {v:g} Hz" for z, v in d.items())
                                                                  for k, d in sens.items()))
    lines.append("\npaper (trial and error): walking 5 Hz at zeta 1.5; frequency test 10 Hz at zeta 0.7")
    return "\n".join(lines)


def markdown(summary: Mapping[str, Any]) -> str:
    """The README tables (docs/readme/osl_dob_walking_limit.md) from a ``summary.json``."""
    m = summary["metrics"]
    out: List[str] = []
    top = float(summary["parameters"]["experiment"]["cutoff_scan_max_hz"])

    def lin(v: float) -> str:
        return f">= {top:g}" if v >= top else f"{v:.1f}"

    def grid(title: str, s: Mapping[str, Any], extra: str = "") -> None:
        zs = list(s["by_zeta"])
        out.append(f"\n**{title}** (DOB off: {s['dob_off']['osc_nm']:.3f} N m{extra})\n")
        out.append("| f_q Hz | " + " | ".join(f"zeta {z}: verdict, measure N m, rho, reason" for z in zs) + " |")
        out.append("|---|" + "---|" * len(zs))
        for i, r0 in enumerate(s["by_zeta"][zs[0]]["rows"]):
            cells = []
            for z in zs:
                r = s["by_zeta"][z]["rows"][i]
                cells.append(f"{'**U**' if r['unstable'] else 's'} {r['osc_nm']:.2f}, {r['spectral_radius']:.3f}"
                             + (f", {r['reason']}" if r["reason"] else ""))
            out.append(f"| {r0['f_q_hz']:g} | " + " | ".join(cells) + " |")
        out.append("\n" + "; ".join(f"zeta {z}: simulated limit **{b['limit_hz']:g} Hz** (first unstable {b['first_unstable_hz']:g}), "
                                    f"linear {lin(b['linear_limit_hz'])} Hz" for z, b in s["by_zeta"].items()))

    for t, s in m["tests"].items():
        grid(f"{t} test, calibrated testbed", s)
    out.append("\n| scenario | walking zeta 0.7 (first unstable) | walking zeta 1.5 (first unstable) | linear zeta 0.7 / 1.5 |")
    out.append("|---|---|---|---|")
    rows = [("calibrated", m["tests"].get("walking"))] + [(f"{a} off", s) for a, s in m["ablations"].items()] \
        + [(f"v_supply {v} V", s) for v, s in m["supply"].items()]
    for name, s in rows:
        if s is None:
            continue
        b = s["by_zeta"]
        out.append(f"| {name} | " + " | ".join(f"{b[z]['limit_hz']:g} ({b[z]['first_unstable_hz']:g})" for z in b)
                   + " | " + " / ".join(lin(b[z]["linear_limit_hz"]) for z in b) + " |")
    for a, s in m.get("fr_ablations", {}).items():
        grid(f"frequency test, {a} off", s)
    for v, s in m["supply"].items():
        grid(f"walking test, v_supply {v} V", s, f", driver saturated {100 * s['dob_off']['vsat_frac']:.1f} % of samples")
    return "\n".join(out)


if __name__ == "__main__":
    import json
    import sys

    print(markdown(json.loads(open(sys.argv[1]).read())))
