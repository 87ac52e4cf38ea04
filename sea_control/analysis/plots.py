"""Plots of ``sea_analyze`` (matplotlib, Agg backend), each written as PNG and SVG.

- ``bode``: |theta_j / tau_s| [rad/(N m)] and phase [deg] against frequency
  (log axis), measured points with one-SD bars per run, the desired
  compliance (26), and a third panel with the magnitude error [%] beside the
  paper's Table III magnitude RMSPE per band (DOB on and off);
- ``mass``: m_hat [kg] against time with the true mass, the estimation
  windows shaded and the paper's RLS error band around the true mass;
- ``time``: joint angle [deg] and torque [N m] against time, the
  perturbation (walking) or the wavelets (frequency response) marked;
- ``timing``: histograms of the loop latency and period [ms].
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, List, Mapping, Sequence, Tuple

import numpy as np


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, out: Path, name: str) -> List[Path]:
    files = []
    for ext in ("png", "svg"):
        f = out / f"{name}.{ext}"
        fig.savefig(f, dpi=110, bbox_inches="tight")
        files.append(f)
    _plt().close(fig)
    return files


def _label(s: Mapping[str, Any]) -> str:
    from sea_control.analysis.cli import run_name

    name, what = run_name(s), s.get("configuration") or s["experiment"]
    return name if name == what else f"{name}: {what}"      # a bag named after its configuration once


def bode(series: Sequence[Mapping[str, Any]], summaries: Sequence[Mapping[str, Any]], out: Path) -> List[Path]:
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 9.0), sharex=True)
    drawn_des = False
    for s, summ in zip(series, summaries):
        b = s.get("bode")
        if not b:
            continue
        H = np.asarray(b["H"])
        if not drawn_des:
            ax[0].loglog(b["f_des"], np.abs(b["H_des"]), "k-", lw=1.5, label="desired (26)")
            ax[1].semilogx(b["f_des"], np.degrees(np.angle(b["H_des"])), "k-", lw=1.5, label="desired (26)")
            drawn_des = True
        lab = _label(summ)
        ax[0].errorbar(b["f_hz"], np.abs(H), yerr=b["mag_sd"], fmt="o", ms=4, capsize=3, label=lab)
        ax[1].errorbar(b["f_hz"], np.degrees(np.angle(H)), yerr=b["phase_sd_deg"], fmt="o", ms=4, capsize=3, label=lab)
        Hd = np.interp(b["f_hz"], b["f_des"], np.abs(b["H_des"]))
        ax[2].semilogx(b["f_hz"], 100.0 * (np.abs(H) - Hd) / Hd, "o-", ms=4, label=lab)
    paper = summaries[0].get("paper", {}) if summaries else {}
    spans = {"0.5": (0.45, 0.55), "0.5-5": (0.5, 5.0), "0.5-50": (0.5, 50.0)}
    for key, style, name in (("table3_dob_on", "g--", "paper DOB on"), ("table3_dob_off", "r:", "paper DOB off")):
        t3 = paper.get(key) or {}
        for i, (band, (lo, hi)) in enumerate(spans.items()):
            v = (t3.get(band) or {}).get("magnitude_rmspe_pct")
            if v is not None:
                ax[2].hlines([v, -v], lo, hi, colors=style[0], linestyles=style[1:], lw=1.2,
                             label=f"{name}: Table III mag. RMSPE" if i == 0 else None)
    ax[0].set_ylabel("|theta_j / tau_s| [rad/(N m)]")
    ax[1].set_ylabel("phase [deg]")
    ax[2].set_ylabel("magnitude error [%]")
    ax[2].set_xlabel("frequency [Hz]")
    ax[0].set_title("Rendered vs desired compliance theta_j / tau_s (mean +- 1 SD over repetitions)")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7, loc="best")
    return _save(fig, out, "bode")


def mass(series: Sequence[Mapping[str, Any]], summaries: Sequence[Mapping[str, Any]], out: Path) -> List[Path]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    for i, (s, summ) in enumerate(zip(series, summaries)):
        m = s.get("mass")
        if not m:
            continue
        t = np.asarray(m["t"])
        if i == 0:
            ax.step(t, m["m_true"], "k-", where="post", lw=1.5, label="true mass")
            act = np.asarray(m["active"], bool)
            ax.fill_between(t, 0, 1, where=act, transform=ax.get_xaxis_transform(), color="0.85", label="estimation window")
            rls = (summ.get("paper") or {}).get("rls_err_pct")
            if rls:
                mt = np.asarray(m["m_true"])
                ax.fill_between(t, mt * (1 - rls / 100), mt * (1 + rls / 100), color="tab:green", alpha=0.25,
                                label=f"paper RLS error +-{rls} %")
        ax.plot(t, m["m_hat"], lw=1.0, label=f"m_hat, {_label(summ)} ({summ['metrics'].get('estimator', '')})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("load mass [kg]")
    ax.set_title("Load-mass estimate vs true mass")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return _save(fig, out, "mass")


def time_series(series: Sequence[Mapping[str, Any]], summaries: Sequence[Mapping[str, Any]], out: Path) -> List[Path]:
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8.0, 5.5), sharex=True)
    any_torque = False
    for i, (s, summ) in enumerate(zip(series, summaries)):
        ts = s.get("time")
        if not ts:
            continue
        t = np.asarray(ts["t"])
        lab = _label(summ)
        if "theta_j" in ts:
            ax[0].plot(t, np.degrees(ts["theta_j"]), lw=0.8, label=f"theta_j measured, {lab}")
            ax[1].plot(t, ts["tau_s"], lw=0.8, label=f"tau_s measured, {lab}")
            any_torque = True
        else:
            ax[0].plot(t, np.degrees(ts["theta"]), lw=0.8, label=f"arm angle theta_hat, {lab}")
        if i == 0 and "theta_ref" in ts:
            ax[0].plot(t, np.degrees(ts["theta_ref"]), "k--", lw=0.8, label="nominal (reference)")
            ax[1].plot(t, ts["tau_ref"], "k--", lw=0.8, label="nominal (reference)")
        if i == 0 and "perturbation" in ts:
            p = np.abs(np.asarray(ts["perturbation"])) > 1e-4
            for a in ax:
                a.fill_between(t, 0, 1, where=p, transform=a.get_xaxis_transform(), color="tab:orange", alpha=0.2,
                               label="perturbation pulse")
    ax[0].set_ylabel("angle [deg]")
    ax[1].set_ylabel("torque [N m]" if any_torque else "(no torque topic)")
    ax[1].set_xlabel("time [s]")
    ax[0].set_title("Joint angle and torque")
    for a in ax:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc="best")
    return _save(fig, out, "time")


def hist_range(xs: Sequence[np.ndarray]) -> Tuple[float, float]:
    """Common histogram range of finite samples ``xs`` (one array per run).

    It spans the data but at most three times the largest p99 of abs(x) on either
    side of zero, so that a lockstep run's start-up wait of seconds does not squeeze
    every bar of a millisecond histogram into one bin.

    >>> hist_range([np.r_[np.ones(999), 2000.0]])
    (0.0, 3.0)
    >>> hist_range([np.array([-2.0, -1.0])])
    (-2.0, 0.0)
    """
    sized = [x for x in xs if x.size]
    if not sized:
        return 0.0, 1.0
    lim = max(3.0 * float(np.percentile(np.abs(x), 99)) for x in sized)
    if lim <= 0.0:                                   # p99 zero: the data themselves decide
        lim = max(float(np.abs(x).max()) for x in sized) or 1.0
    lo = max(min(0.0, min(float(x.min()) for x in sized)), -lim)
    hi = min(max(0.0, max(float(x.max()) for x in sized)), lim)
    return (lo, hi) if hi > lo else (lo, lo + lim)


def timing(series: Sequence[Mapping[str, Any]], summaries: Sequence[Mapping[str, Any]], out: Path) -> List[Path]:
    """Histograms of the loop latency and the measurement period [ms], one per run.

    The axis is :func:`hist_range`; the samples outside it and the non-finite ones are
    counted in the legend (with the extreme value), not dropped silently."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(9.0, 3.5))
    for a, key, name in ((ax[0], "latency_s", "loop latency"), (ax[1], "period_s", "measurement period")):
        raw = [np.asarray((s.get("loop") or {}).get(key, []), float) * 1e3 for s in series]
        xs = [x[np.isfinite(x)] for x in raw]
        lo, hi = hist_range(xs)
        for x, r, summ in zip(xs, raw, summaries):
            if not x.size:
                continue
            p50, p99 = np.percentile(x, [50, 99])
            above, below, bad = int(np.count_nonzero(x > hi)), int(np.count_nonzero(x < lo)), r.size - x.size
            notes = ([f"{above} beyond the axis, max {x.max():.4g} ms"] if above else []) + \
                    ([f"{below} below the axis, min {x.min():.4g} ms"] if below else []) + \
                    ([f"{bad} not finite"] if bad else [])
            a.hist(x, bins=60, range=(lo, hi), alpha=0.6,
                   label="\n".join([_label(summ), f"p50 {p50:.3g}, p99 {p99:.3g} ms", *notes]))
            a.axvline(p99, ls="--", lw=0.8, color="k")
        a.set_xlabel(f"{name} [ms]")
    ax[0].set_ylabel("samples")
    ax[0].set_title("measurement -> command (recorder receive times)", fontsize=9)
    ax[1].set_title("between measurements (dashed: p99)", fontsize=9)
    for a in ax:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=6.5, loc="upper right")
    return _save(fig, out, "timing")


def make_plots(series: Sequence[Mapping[str, Any]], summaries: Sequence[Mapping[str, Any]], out: Path) -> List[Path]:
    """Every plot the runs have data for; returns the files written."""
    files: List[Path] = []
    if any(s.get("bode") for s in series):
        files += bode(series, summaries, out)
    if any(s.get("mass") for s in series):
        files += mass(series, summaries, out)
    if any(s.get("time") for s in series):
        files += time_series(series, summaries, out)
    if any((s.get("loop") or {}).get("latency_s") is not None for s in series):
        files += timing(series, summaries, out)
    return files
