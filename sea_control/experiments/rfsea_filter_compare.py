"""Kalman (20)-(22) vs low-pass baseline against the simulation's truth (Fig. 6 of paper 000).

The closed loop (:class:`RFSEALoop`, Kalman in the loop) tracks a slow
raised-cosine arm trajectory with a load; the low-pass baseline runs as a
passive observer on exactly the same encoder samples, so both see the same
noise. For each signal (motor acceleration theta_m'', spring acceleration
x_s'', arm rate theta', arm acceleration theta'') it reports

- the delay [ms]: the lag that maximises the cross-correlation of estimate
  and truth, both low-passed (zero phase) below ``f_split_hz`` so that the
  trajectory, not the vibration, is compared (parabolic interpolation);
- the RMS noise: the RMS of (estimate - truth) above ``f_split_hz`` (zero-phase
  high-pass), i.e. what the estimator adds to the signal's own vibration;
- the RMS error of estimate - truth, all frequencies, and below ``f_split_hz``
  (``rms_lf_error``: what a 0.6 s estimation window sees).

Examples
--------
>>> r = compare(duration=3.0)
>>> sorted(r)[:2]
['kalman', 'lowpass']
"""
from __future__ import annotations

from typing import Any, Dict, Mapping, Optional

import numpy as np
from scipy.signal import butter, filtfilt

from sea_control.core.lowpass import LowPassEstimator
from sea_control.experiments.rfsea_loop import RFSEALoop

SIGNALS = {"theta_m_ddot": "rad/s^2", "x_s_ddot": "m/s^2", "theta_dot": "rad/s", "theta_ddot": "rad/s^2"}


def delay_samples(est: np.ndarray, truth: np.ndarray, max_lag: int = 200) -> float:
    """Lag [samples] of ``est`` behind ``truth`` from the cross-correlation peak (sub-sample).

    >>> t = np.arange(2000) * 1e-3
    >>> round(delay_samples(np.sin(2 * np.pi * 2 * (t - 0.0123)), np.sin(2 * np.pi * 2 * t)), 1)
    12.3
    """
    n = est.size
    m = max_lag
    a = est[m:n - m] - est[m:n - m].mean()
    lags = np.arange(-m, m + 1)
    c = np.empty(lags.size)
    for j, L in enumerate(lags):                 # est[k] ~ truth[k - L]: same window for every lag
        b = truth[m - L:n - m - L]
        b = b - b.mean()  # noqa
        c[j] = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300)
    i = int(np.argmax(c))
    if 0 < i < len(c) - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        off = 0.5 * (c[i - 1] - c[i + 1]) / den if den != 0 else 0.0
    else:
        off = 0.0
    return float(lags[i] + off)


def _metrics(est: np.ndarray, truth: np.ndarray, T_s: float, f_split_hz: float, trim: int) -> Dict[str, float]:
    b, a = butter(4, f_split_hz * 2.0 * T_s)
    lo_e, lo_t = filtfilt(b, a, est), filtfilt(b, a, truth)
    err = est - truth
    hi = err - filtfilt(b, a, err)
    w = slice(trim, est.size - trim)
    d = delay_samples(lo_e[w], lo_t[w])
    lo_err = (err - hi)[w]
    return {"delay_ms": d * T_s * 1e3, "rms_error": float(np.sqrt(np.mean(err[w] ** 2))),
            "rms_lf_error": float(np.sqrt(np.mean(lo_err**2))),
            "rms_noise": float(np.sqrt(np.mean(hi[w] ** 2))), "rms_truth": float(np.sqrt(np.mean(truth[w] ** 2)))}


def compare(params: Optional[Mapping[str, Mapping[str, Any]]] = None, seed: int = 0, duration: float = 8.0,
            mass: float = 2.5, amplitude: float = 0.3, freq_hz: float = 0.25, skip: float = 1.0,
            f_split_hz: float = 5.0, record: Optional[Dict[str, Any]] = None) -> Dict[str, Dict[str, Dict[str, float]]]:
    """Run the loop and return {estimator: {signal: {delay_ms, rms_error, rms_noise, rms_lf_error, rms_truth}}}.

    If ``record`` is a dict, the per-sample series are stored in it (``t``, and
    ``kalman`` / ``lowpass`` / ``truth`` / ``raw`` -> {signal: array})."""
    params = {k: dict(v) for k, v in (params or {}).items()}
    ps = params.setdefault("plant_sim", {})
    ps.setdefault("load.masses", [mass])
    ps.setdefault("load.times", [0.0])
    loop = RFSEALoop(params, seed=seed, m_hat0=mass)
    se = loop.params["state_estimator"]
    lp = LowPassEstimator({k: v for k, v in se.items() if k.startswith(("lowpass.", "nominal.", "geometry."))})
    n = int(round(duration / loop.T_s))
    t = np.arange(n) * loop.T_s
    theta_r = amplitude * (1.0 - np.cos(2.0 * np.pi * freq_hz * t))
    theta_r_dot = amplitude * 2.0 * np.pi * freq_hz * np.sin(2.0 * np.pi * freq_hz * t)
    rec = {e: {s: np.zeros(n) for s in SIGNALS} for e in ("kalman", "lowpass", "truth")}
    raw = {"theta_m": np.zeros(n), "x_s": np.zeros(n)}
    for k in range(n):
        tr = loop.plant.truth()
        loop.step(float(theta_r[k]), float(theta_r_dot[k]), False)
        ek = loop.last_estimate
        el = lp.update(loop.last_meas)
        raw["theta_m"][k], raw["x_s"][k] = loop.last_meas.theta_m, loop.last_meas.x_s
        for s in SIGNALS:
            rec["kalman"][s][k] = getattr(ek, s)
            rec["lowpass"][s][k] = getattr(el, s)
            rec["truth"][s][k] = tr[s]
    if record is not None:
        record.update(rec)
        record["t"] = t
        dt = loop.T_s   # the "measurement" of Fig. 6: encoder twice differenced
        record["raw"] = {"theta_m_ddot": np.gradient(np.gradient(raw["theta_m"], dt), dt),
                         "x_s_ddot": np.gradient(np.gradient(raw["x_s"], dt), dt)}
    k0 = int(round(skip / loop.T_s))
    trim = int(round(0.5 / loop.T_s))
    return {e: {s: _metrics(rec[e][s][k0:], rec["truth"][s][k0:], loop.T_s, f_split_hz, trim) for s in SIGNALS}
            for e in ("kalman", "lowpass")}


def format_compare(r: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    lines = [f"{'signal':14s} {'units':8s} {'est.':8s} {'delay ms':>9s} {'rms noise':>11s} {'LF error':>11s} {'rms error':>11s} {'rms truth':>11s}"]
    for s, u in SIGNALS.items():
        for e in ("kalman", "lowpass"):
            m = r[e][s]
            lines.append(f"{s:14s} {u:8s} {e:8s} {m['delay_ms']:9.2f} {m['rms_noise']:11.4g} {m['rms_lf_error']:11.4g} {m['rms_error']:11.4g} {m['rms_truth']:11.4g}")
    return "\n".join(lines)


def plot_fig6(record: Mapping[str, Any], path: str, t0: float = 2.0, t1: float = 4.0) -> None:
    """Fig. 6 of the paper: motor and spring acceleration, low-pass vs Kalman vs measurement (and truth)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = record["t"]
    w = (t >= t0) & (t <= t1)
    fig, axs = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ax, s, lab in ((axs[0], "theta_m_ddot", "motor accel [rad/s^2]"), (axs[1], "x_s_ddot", "spring accel [m/s^2]")):
        ax.plot(t[w], record["raw"][s][w], color="0.8", lw=0.6, label="measurement (encoder, differenced)")
        ax.plot(t[w], record["truth"][s][w], color="k", lw=0.5, alpha=0.6, label="simulation truth")
        ax.plot(t[w], record["kalman"][s][w], color="tab:orange", lw=1.0, label="Kalman")
        ax.plot(t[w], record["lowpass"][s][w], color="tab:blue", lw=1.6, label="low-pass")
        lim = 3.0 * np.std(record["truth"][s][w]) + 1e-12
        ax.set_ylim(np.mean(record["truth"][s][w]) - lim, np.mean(record["truth"][s][w]) + lim)
        ax.set_ylabel(lab)
    axs[0].legend(fontsize=7, loc="upper right")
    axs[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="Kalman vs low-pass against the truth (Fig. 6 of paper 000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", default=None, help="write a Fig. 6-like PNG here")
    a = ap.parse_args()
    rec: Dict[str, Any] = {}
    print(format_compare(compare(seed=a.seed, record=rec)))
    if a.plot:
        plot_fig6(rec, a.plot)
        print(f"figure: {a.plot}")
