"""Section IV scenario of paper 000: initial move, sinusoid with pauses, load changes, metrics.

Kim & Lee (IEEE Access 2019), Section IV: "Initially, a linkage arm moves from
the initial angle to the reference angle (0 deg) for 3 seconds, where the
initial load mass is estimated. After this process, to change the load mass,
the desired angle stops for one cycle after two cycles have been applied."
RFSEA "can only measure the torque for approximately 0.3 seconds before and
after the lowest points of the desired sinusoidal angle".

The paper prints neither the amplitude nor the period of the sinusoid; the
defaults (a 40 deg dip below horizontal, 2 s period) are our choice. theta is
positive downwards (see :mod:`sea_control.core.linkage`), so the lowest points
are the maxima of theta_ref.

Metrics (all computed on the logged per-sample arrays):

- window-end error: the estimate at the end of every estimation window (the
  value the controller keeps until the next window) against the true mass,
  in percent, for windows with a true mass > 0 (0 kg has no relative error;
  its absolute error is reported separately);
- lowest-point deviation: the maximum of theta (the deepest point) in each
  cycle of a load section minus the same cycle's maximum in the unloaded run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Sequence, Tuple

import numpy as np


@dataclass
class Scenario:
    """Timing of one run: initial move, then per load ``n_cycles`` dips and a pause.

    Parameters
    ----------
    masses : sequence of float
        True load masses per section [kg]; the first is on during the initial move.
    theta_init : float
        Initial arm angle [rad] (positive down).
    T0 : float
        Duration of the initial move to 0 rad [s] (paper: 3 s).
    amplitude : float
        Depth of each dip, theta_ref = A (1 - cos(2 pi t / P)) / 2 [rad].
    period : float
        Period P of the sinusoid [s].
    n_cycles, n_pause : int
        Dips per load (paper: 2) and pause cycles between loads (paper: 1).
    initial_only : bool
        Only the initial move (Fig. 9 runs).

    Examples
    --------
    >>> s = Scenario([0.0, 2.5], theta_init=0.5, T0=3.0, amplitude=0.7, period=2.0)
    >>> s.centres, s.load_times, s.t_end
    ([4.0, 6.0, 10.0, 12.0], [0.0, 8.0], 13.2)
    >>> [round(v, 3) for v in s.reference(4.0)]
    [0.7, 0.0, -3.454]
    """

    masses: Sequence[float]
    theta_init: float = math.radians(30.0)
    T0: float = 3.0
    amplitude: float = math.radians(40.0)
    period: float = 2.0
    n_cycles: int = 2
    n_pause: int = 1
    initial_only: bool = False
    tail_s: float = 0.2
    section_starts: List[float] = field(init=False)
    centres: List[float] = field(init=False)
    load_times: List[float] = field(init=False)
    t_end: float = field(init=False)

    def __post_init__(self) -> None:
        P, sec = self.period, (self.n_cycles + self.n_pause) * self.period
        n = 0 if self.initial_only else len(self.masses)
        self.section_starts = [self.T0 + i * sec for i in range(n)]
        self.centres = [round(s + (k + 0.5) * P, 9) for s in self.section_starts for k in range(self.n_cycles)]
        self.load_times = [0.0] + [round(s + (self.n_cycles + 0.5 * self.n_pause) * P, 9) for s in self.section_starts[:-1]]
        self.load_times = self.load_times[: max(1, n)]
        self.t_end = self.T0 if self.initial_only else round(self.section_starts[-1] + self.n_cycles * P + self.tail_s, 9)

    def reference(self, t: float) -> Tuple[float, float, float]:
        """theta_ref, its rate and acceleration at t [rad, rad/s, rad/s^2]."""
        if t < self.T0:                                   # minimum-jerk move theta_init -> 0
            T, s = self.T0, t / self.T0
            h = 10 * s**3 - 15 * s**4 + 6 * s**5
            hd = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
            hdd = (60 * s - 180 * s**2 + 120 * s**3) / (T * T)
            return self.theta_init * (1 - h), -self.theta_init * hd, -self.theta_init * hdd
        if self.initial_only or not self.section_starts:
            return 0.0, 0.0, 0.0
        sec = (self.n_cycles + self.n_pause) * self.period
        tl = (t - self.T0) % sec if t < self.section_starts[-1] + sec else t - self.section_starts[-1]
        if tl >= self.n_cycles * self.period:
            return 0.0, 0.0, 0.0
        w, A = 2 * math.pi / self.period, self.amplitude
        return 0.5 * A * (1 - math.cos(w * tl)), 0.5 * A * w * math.sin(w * tl), 0.5 * A * w * w * math.cos(w * tl)

    def section_of(self, t: float) -> int:
        """Index of the load section holding t (-1 during the initial move)."""
        return int(np.searchsorted(self.section_starts, t, side="right")) - 1

    def true_mass(self, t: float) -> float:
        i = int(np.searchsorted(self.load_times, t + 1e-12, side="right")) - 1
        return float(self.masses[max(i, 0)])


def window_end_errors(t: np.ndarray, m_hat: np.ndarray, m_true: np.ndarray, active: np.ndarray,
                      t_min: float) -> Dict[str, Any]:
    """Estimates at the end of each window after ``t_min`` against the true mass.

    Returns ``{"rel_pct": [...], "abs_kg_zero": [...], "mean_pct": float, "max_pct": float,
    "first_after_change_pct": [...]}`` (relative errors for m > 0 only).

    >>> t = np.arange(6.0); a = np.array([0, 1, 1, 0, 1, 0], bool)
    >>> r = window_end_errors(t, np.array([0, 1, 1.98, 2, 5.1, 5.1]), np.array([2, 2, 2, 5, 5, 5.0]), a, 0.0)
    >>> r["rel_pct"], r["first_after_change_pct"]
    ([1.0, 2.0], [2.0])
    """
    act = active.astype(bool)
    ends = np.flatnonzero(act[:-1] & ~act[1:])
    if act[-1]:
        ends = np.append(ends, act.size - 1)
    rel, absz, first = [], [], []
    prev_m = None
    for k in ends:
        if t[k] < t_min:
            continue
        m = float(m_true[k])
        if m > 0:
            e = 100.0 * abs(float(m_hat[k]) - m) / m
            rel.append(round(e, 4))
            if prev_m is not None and m != prev_m:
                first.append(round(e, 4))
        else:
            absz.append(round(abs(float(m_hat[k])), 5))
        prev_m = m
    return {"rel_pct": rel, "abs_kg_zero": absz, "mean_pct": float(np.mean(rel)) if rel else float("nan"),
            "max_pct": float(np.max(rel)) if rel else float("nan"), "first_after_change_pct": first}


def window_end_values(t: np.ndarray, m_hat: np.ndarray, active: np.ndarray, t_min: float) -> np.ndarray:
    """Estimates at the end of every window that ends after ``t_min`` [kg].

    >>> window_end_values(np.arange(4.0), np.array([0, 1, 2, 3.0]), np.array([0, 1, 0, 1], bool), 0.0)
    array([1., 3.])
    """
    act = active.astype(bool)
    ends = np.flatnonzero(act[:-1] & ~act[1:])
    if act[-1]:
        ends = np.append(ends, act.size - 1)
    return np.array([m_hat[k] for k in ends if t[k] >= t_min], dtype=float)


def error_at(t: np.ndarray, m_hat: np.ndarray, m_true: float, t_q: float) -> float:
    """Relative error [%] of the estimate at the last sample with t <= t_q; NaN if the run ended
    before t_q (more than one sample period before it), so that a short run is not read as if it
    had lasted that long.

    >>> error_at(np.arange(3.0), np.array([0.0, 1.0, 2.0]), 2.0, 1.5)
    50.0
    >>> error_at(np.arange(3.0), np.array([0.0, 1.0, 2.0]), 2.0, 3.5)
    nan
    """
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    if t.size == 0 or t_q > t[-1] + dt + 1e-9:
        return float("nan")
    k = int(np.searchsorted(t, t_q + 1e-9, side="right")) - 1
    return float(100.0 * abs(m_hat[k] - m_true) / m_true)


def lowest_points(t: np.ndarray, theta: np.ndarray, sc: Scenario) -> List[List[float]]:
    """Max theta [rad] of each dip, per load section: ``[[dip1, dip2], ...]``."""
    out = []
    for s in sc.section_starts:
        row = []
        for k in range(sc.n_cycles):
            sel = (t >= s + k * sc.period) & (t < s + (k + 1) * sc.period)
            row.append(float(np.max(theta[sel])))
        out.append(row)
    return out


def replay(estimator: Any, theta: Sequence[float], theta_ddot: Sequence[float], tau_L: Sequence[float],
           active: Sequence[bool]) -> np.ndarray:
    """Run an estimator passively over logged signals (same inputs the in-loop RLS saw)."""
    u = estimator.update
    return np.array([u(float(a), float(b), float(c), bool(d)) for a, b, c, d in zip(theta, theta_ddot, tau_L, active)])


def summarise_run(logs: Mapping[str, np.ndarray], sc: Scenario) -> Dict[str, Any]:
    """Window errors of every estimate column ``m_hat_*`` in ``logs``."""
    out = {}
    for k, v in logs.items():
        if k.startswith("m_hat_"):
            out[k[6:]] = window_end_errors(logs["t"], v, logs["m_true"], logs["active"], sc.T0)
    return out
