"""Wavelet frequency-response identification and the Table III metrics (paper 001, Sec. III-A).

Harris et al. (RA-L 2024), Section III-A: single-frequency wavelets in joint
angle theta_j (0.5-50 Hz, 0.1 rad) with >= 2 s pauses, 5 repetitions per
frequency; a least-squares fit turns the time series of theta_j and tau_s
into phasors, whose ratio is a point estimate of the integral admittance
theta_j / tau_s, eq. (24)/(26). Performance is the root mean squared
percent error (RMSPE) against the desired transfer function:

- magnitude RMSPE: errors of the magnitudes alone, (|H| - |H_d|) / |H_d|;
- phase RMSE [deg]: errors of the phases alone, angle(H) - angle(H_d);
- combined RMSPE: the magnitude of the complex difference, |H - H_d| / |H_d|.

The errors are read on the admittance theta_j / tau_s, the transfer function
the paper identifies and plots (Fig. 3). Its text says the combined error
subtracts "desired and measured impedance values"; ``form="impedance"`` reads
all three metrics on tau_s / theta_j instead. That reading is not the paper's:
on the calibrated testbed it puts the paper's DOB at 10 Hz over (0.5, 50] Hz
at two to three and a half times Table III's 31.1 % magnitude RMSPE, also after
refitting the friction in that form (``python -m
sea_control.experiments.osl_calibrate --form impedance``,
``test_osl_experiments_table3.py::test_table3_is_read_on_the_admittance``).

Table III's bands: ``"0.5"`` = the f = 0.5 Hz point, ``"0.5-5"`` =
f in [0.5, 5] Hz, ``"0.5-50"`` = f in (0.5, 50] Hz.

Array in, dict out: the offline experiments and the bag analysis tool use the
same functions (one implementation of each metric).

Examples
--------
>>> t = np.arange(0.0, 4.0, 1e-3)
>>> x = 0.1 * np.cos(2 * np.pi * 2.0 * t - 0.3) + 0.05
>>> X = phasor_fit(t, x, 2.0)
>>> round(abs(X), 6), round(float(np.angle(X)), 6)
(0.1, -0.3)
>>> f = np.array([0.5, 1.0, 5.0, 50.0])
>>> m = table3_metrics(f, 1.1 * np.ones(4), np.ones(4))
>>> round(m["0.5-5"]["magnitude_rmspe_pct"], 9), m["0.5-50"]["phase_rmse_deg"]
(10.0, 0.0)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

Array = np.ndarray

#: Table III band names -> (f_lo, f_hi, lo_inclusive).
BANDS: Dict[str, Tuple[float, float, bool]] = {
    "0.5": (0.5, 0.5, True),
    "0.5-5": (0.5, 5.0, True),
    "0.5-50": (0.5, 50.0, False),
}


def phasor_fit(t: Array, x: Array, f_hz: float, detrend: bool = True) -> complex:
    """Least-squares phasor X of ``x(t) ~ Re(X e^{j 2 pi f t}) + c0 (+ c1 t)``.

    Parameters
    ----------
    t : array, s
        Sample times.
    x : array
        Signal (any units; the phasor has the same units).
    f_hz : float, Hz
        The wavelet frequency.
    detrend : bool
        Also fit an offset and a linear trend (drift during the window).

    Returns
    -------
    complex
        X = a - j b for x = a cos(wt) + b sin(wt) + ...

    Examples
    --------
    >>> t = np.linspace(0, 1, 1001)
    >>> round(abs(phasor_fit(t, 2 * np.sin(2 * np.pi * 3 * t), 3.0)), 6)
    2.0
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"phasor_fit: t and x must be 1-D of equal length, got {t.shape} and {x.shape}")
    if not f_hz > 0:
        raise ValueError(f"phasor_fit: f_hz = {f_hz!r}: expected > 0 Hz")
    w = 2.0 * np.pi * f_hz
    cols = [np.cos(w * t), np.sin(w * t)]
    if detrend:
        tc = t - t.mean()
        cols += [np.ones_like(t), tc]
    M = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(M, x, rcond=None)
    return complex(coef[0], -coef[1])


@dataclass(frozen=True)
class Wavelet:
    """One wavelet of the identification schedule.

    Attributes
    ----------
    f_hz : float, Hz
    t0, t1 : float, s
        Start and end of the wavelet (the pause follows t1).
    repetition : int
    """

    f_hz: float
    t0: float
    t1: float
    repetition: int = 0


def wavelet_schedule(
    freqs_hz: Sequence[float],
    repetitions: int = 5,
    cycles: float = 6.0,
    min_duration_s: float = 0.5,
    pause_s: float = 2.0,
    t_start: float = 0.5,
) -> List[Wavelet]:
    """Schedule: for each frequency, ``repetitions`` wavelets separated by pauses.

    Each wavelet lasts ``max(cycles / f, min_duration_s)`` seconds (whole cycles).

    >>> s = wavelet_schedule([1.0, 10.0], repetitions=2, cycles=4, pause_s=1.0)
    >>> [(w.f_hz, round(w.t0, 2), round(w.t1, 2)) for w in s][:3]
    [(1.0, 0.5, 4.5), (1.0, 5.5, 9.5), (10.0, 10.5, 11.0)]
    """
    out: List[Wavelet] = []
    t = float(t_start)
    for f in freqs_hz:
        n_cyc = max(float(cycles), float(np.ceil(min_duration_s * f)))
        dur = n_cyc / f
        for r in range(repetitions):
            out.append(Wavelet(float(f), t, t + dur, r))
            t += dur + pause_s
    return out


def _active(t: float, schedule: Sequence[Wavelet], taper_cycles: float) -> Optional[Tuple[Wavelet, float, float, float]]:
    """``(wavelet, tau, env, d env/dt)`` of the wavelet running at ``t`` (None in a pause): tau [s]
    since its start and its cosine taper over the first and last ``taper_cycles`` cycles."""
    for w in schedule:
        if w.t0 <= t < w.t1:
            tau = t - w.t0
            dur = w.t1 - w.t0
            tw = min(taper_cycles / w.f_hz, dur / 2.0)
            env, denv = 1.0, 0.0
            if tau < tw:
                env = 0.5 * (1.0 - np.cos(np.pi * tau / tw))
                denv = 0.5 * np.pi / tw * np.sin(np.pi * tau / tw)
            elif tau > dur - tw:
                env = 0.5 * (1.0 - np.cos(np.pi * (dur - tau) / tw))
                denv = -0.5 * np.pi / tw * np.sin(np.pi * (dur - tau) / tw)
            return w, tau, env, denv
    return None


def wavelet_signal(t: float, schedule: Sequence[Wavelet], amplitude: float = 0.1, taper_cycles: float = 1.0) -> float:
    """theta_j(t) of the schedule: Tukey-tapered sine wavelets, 0 in the pauses [rad].

    The first and last ``taper_cycles`` of each wavelet are cosine-tapered so the
    imposed angle, velocity and acceleration start and end at zero.

    >>> s = [Wavelet(1.0, 0.0, 4.0)]
    >>> round(wavelet_signal(2.25, s), 6), wavelet_signal(5.0, s)
    (0.1, 0.0)
    """
    a = _active(t, schedule, taper_cycles)
    if a is None:
        return 0.0
    w, tau, env, _ = a
    return float(amplitude * env * np.sin(2.0 * np.pi * w.f_hz * tau))


def wavelet_rate(t: float, schedule: Sequence[Wavelet], amplitude: float = 0.1, taper_cycles: float = 1.0) -> float:
    """Time derivative of :func:`wavelet_signal` [rad/s] (a commanded rate for the environment motor).

    The experiments do not pass it (they command positions only; see :mod:`sea_sim.osl_env`).

    >>> s = [Wavelet(1.0, 0.0, 4.0)]
    >>> round(wavelet_rate(2.0, s), 6), round(2 * np.pi * 0.1, 6)
    (0.628319, 0.628319)
    """
    a = _active(t, schedule, taper_cycles)
    if a is None:
        return 0.0
    w, tau, env, denv = a
    wf = 2.0 * np.pi * w.f_hz
    return float(amplitude * (denv * np.sin(wf * tau) + env * wf * np.cos(wf * tau)))


def identify(
    t: Array,
    theta_j: Array,
    tau_s: Array,
    schedule: Sequence[Wavelet],
    skip_cycles: float = 1.0,
) -> Dict[float, Dict[str, float]]:
    """Point estimates of theta_j / tau_s [rad/(N m)] per frequency, mean and SD over repetitions.

    For each wavelet the phasors of theta_j and tau_s are fitted over the
    wavelet window minus the first and last ``skip_cycles`` (the tapers);
    their ratio is one estimate. Per frequency, returns the complex mean
    (``H_re``, ``H_im``), the mean and SD of the magnitude and phase [deg] of
    the repetitions, and their number ``n``.

    >>> t = np.arange(0, 10, 1e-3)
    >>> s = [Wavelet(2.0, 1.0, 4.0, 0), Wavelet(2.0, 5.0, 8.0, 1)]
    >>> th = np.array([wavelet_signal(x, s) for x in t])
    >>> r = identify(t, th, 50.0 * th, s)
    >>> round(r[2.0]["mag"], 6), r[2.0]["n"]
    (0.02, 2)
    """
    t = np.asarray(t, float)
    theta_j = np.asarray(theta_j, float)
    tau_s = np.asarray(tau_s, float)
    est: Dict[float, List[complex]] = {}
    for w in schedule:
        pad = min(skip_cycles / w.f_hz, 0.25 * (w.t1 - w.t0))
        sel = (t >= w.t0 + pad) & (t < w.t1 - pad)
        if sel.sum() < 8:
            raise ValueError(f"identify: wavelet at {w.f_hz} Hz [{w.t0}, {w.t1}) s has {int(sel.sum())} samples: expected >= 8")
        X = phasor_fit(t[sel], theta_j[sel], w.f_hz)
        T = phasor_fit(t[sel], tau_s[sel], w.f_hz)
        if T == 0:
            raise ValueError(f"identify: tau_s has no component at {w.f_hz} Hz")
        est.setdefault(w.f_hz, []).append(X / T)
    out: Dict[float, Dict[str, float]] = {}
    for f, hs in est.items():
        h = np.asarray(hs)
        ph = np.degrees(np.unwrap(np.angle(h)))
        m = h.mean()
        out[f] = {
            "H_re": float(m.real),
            "H_im": float(m.imag),
            "mag": float(np.abs(h).mean()),
            "mag_sd": float(np.abs(h).std(ddof=1)) if len(h) > 1 else 0.0,
            "phase_deg": float(ph.mean()),
            "phase_sd_deg": float(ph.std(ddof=1)) if len(h) > 1 else 0.0,
            "n": len(h),
        }
    return out


def _band_mask(f_hz: Array, band: str) -> Array:
    lo, hi, lo_incl = BANDS[band]
    tol = 1e-9
    if band == "0.5":
        return np.abs(f_hz - lo) <= tol
    above = f_hz >= lo - tol if lo_incl else f_hz > lo + tol
    return above & (f_hz <= hi + tol)


def error_metrics(H_meas: Array, H_des: Array) -> Dict[str, float]:
    """Magnitude RMSPE [%], phase RMSE [deg] and combined RMSPE [%] of complex arrays.

    >>> round(error_metrics(np.array([1j]), np.array([1.0]))["combined_rmspe_pct"], 3)
    141.421
    """
    Hm = np.asarray(H_meas, complex).ravel()
    Hd = np.asarray(H_des, complex).ravel()
    mag = (np.abs(Hm) - np.abs(Hd)) / np.abs(Hd)
    dph = np.angle(Hm / Hd)  # wrapped to (-pi, pi]
    comb = np.abs(Hm - Hd) / np.abs(Hd)
    return {
        "magnitude_rmspe_pct": float(100.0 * np.sqrt(np.mean(mag**2))),
        "phase_rmse_deg": float(np.degrees(np.sqrt(np.mean(dph**2)))),
        "combined_rmspe_pct": float(100.0 * np.sqrt(np.mean(comb**2))),
    }


def table3_metrics(f_hz: Array, H_meas: Array, H_des: Array, form: str = "admittance") -> Dict[str, Dict[str, float]]:
    """Table III metrics in its three bands.

    Parameters
    ----------
    f_hz : (n,) array, Hz
    H_meas : (n,) or (n_rep, n) complex array
        Measured theta_j / tau_s (per-frequency estimates, or every repetition).
    H_des : (n,) complex array
        Desired (designed) compliance at ``f_hz``, e.g. (26).
    form : {"admittance", "impedance"}
        ``"admittance"`` (the paper's, default): errors of theta_j / tau_s;
        ``"impedance"``: errors of the reciprocals tau_s / theta_j (module docstring).

    Returns
    -------
    dict
        ``{"0.5": {...}, "0.5-5": {...}, "0.5-50": {...}}``, each
        ``{magnitude_rmspe_pct, phase_rmse_deg, combined_rmspe_pct}``.

    Raises
    ------
    ValueError
        If a band holds no frequency, or ``form`` is neither reading.

    Examples
    --------
    A measured compliance 20 % low is a 25 % stiff impedance:

    >>> f = np.array([0.5, 5.0, 50.0])
    >>> round(table3_metrics(f, 0.8 * np.ones(3), np.ones(3), form="impedance")["0.5"]["magnitude_rmspe_pct"], 6)
    25.0
    """
    if form not in ("admittance", "impedance"):
        raise ValueError(f"table3_metrics: form = {form!r}: expected 'admittance' or 'impedance'")
    f = np.asarray(f_hz, float)
    Hm = np.atleast_2d(np.asarray(H_meas, complex))
    Hd = np.asarray(H_des, complex)
    if form == "impedance":
        Hm, Hd = 1.0 / Hm, 1.0 / Hd
    if Hm.shape[-1] != f.size or Hd.shape != f.shape:
        raise ValueError(f"table3_metrics: shapes f {f.shape}, H_meas {np.shape(H_meas)}, H_des {Hd.shape} do not agree")
    out: Dict[str, Dict[str, float]] = {}
    for band in BANDS:
        sel = _band_mask(f, band)
        if not sel.any():
            raise ValueError(f"table3_metrics: band {band!r} Hz holds none of the frequencies {f.tolist()}")
        out[band] = error_metrics(Hm[:, sel], np.broadcast_to(Hd[sel], Hm[:, sel].shape))
    return out


#: Table III's band edges [Hz]: every grid holds those within its range, so each band ends where the paper's does.
BAND_EDGES_HZ = (0.5, 5.0, 50.0)


def _with_band_edges(f: Array, f_lo: float, f_hi: float) -> Array:
    """``f`` with the :data:`BAND_EDGES_HZ` in [f_lo, f_hi] merged in (sorted, no duplicates)."""
    edges = [e for e in BAND_EDGES_HZ if f_lo <= e <= f_hi]
    return np.unique(np.concatenate((f, edges)))


def log_frequencies(f_lo: float = 0.5, f_hi: float = 50.0, per_decade: int = 5) -> Array:
    """Log-spaced frequencies [Hz] from f_lo to f_hi inclusive, with 0.5, 5 and 50 Hz merged in when in range.

    >>> log_frequencies(0.5, 50.0, 2).tolist()
    [0.5, 1.58, 5.0, 15.81, 50.0]
    >>> log_frequencies(0.5, 100.0, 1).tolist()     # 5 and 50 Hz are not on this grid: merged in
    [0.5, 5.0, 7.07, 50.0, 100.0]
    """
    n = int(round(np.log10(f_hi / f_lo) * per_decade)) + 1
    return _with_band_edges(np.round(np.logspace(np.log10(f_lo), np.log10(f_hi), n), 2), f_lo, f_hi)


def linear_frequencies(f_lo: float = 0.5, f_hi: float = 50.0, step_hz: float = 1.0) -> Array:
    """f_lo [Hz], then every multiple of ``step_hz`` above f_lo up to f_hi inclusive.

    The paper does not state its wavelet grid (Sec. III-A: "ranging from 0.5 to
    50 Hz"); a linear grid weights the (0.5, 50] band towards its upper decade.

    >>> linear_frequencies(0.5, 50.0, 10.0).tolist()     # 5 Hz, the edge of [0.5, 5], merged in
    [0.5, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0]
    """
    k = np.arange(np.floor(f_lo / step_hz) + 1, np.floor(f_hi / step_hz + 1e-9) + 1)
    return _with_band_edges(np.round(np.concatenate(([f_lo], k * step_hz)), 4), f_lo, f_hi)


def experiment_frequencies(ex: Mapping[str, Any]) -> Array:
    """The wavelet frequencies [Hz] of an ``experiment`` section.

    Keys ``f_lo_hz``, ``f_hi_hz``, ``spacing`` (``"log"``, the default, or
    ``"linear"``), ``per_decade`` (log) and ``step_hz`` (linear). A section
    recorded before ``spacing`` existed is read as log spaced.

    >>> experiment_frequencies({"f_lo_hz": 0.5, "f_hi_hz": 50.0, "per_decade": 1}).tolist()
    [0.5, 5.0, 50.0]
    """
    if ex.get("spacing", "log") == "linear":
        return linear_frequencies(ex["f_lo_hz"], ex["f_hi_hz"], ex.get("step_hz", 1.0))
    return log_frequencies(ex["f_lo_hz"], ex["f_hi_hz"], ex["per_decade"])


def experiment_schedule(ex: Mapping[str, Any]) -> List[Wavelet]:
    """The wavelet schedule of an ``experiment`` section (:func:`experiment_frequencies`,
    ``repetitions``, ``cycles``, ``min_wavelet_s``, ``pause_s``)."""
    return wavelet_schedule(experiment_frequencies(ex), ex["repetitions"], ex["cycles"], ex["min_wavelet_s"], ex["pause_s"])
