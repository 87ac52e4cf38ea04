"""Estimation gating for the RFSEA load-mass estimator (paper 000, Section IV).

Kim & Lee (IEEE Access 2019), Section IV: "RFSEA can only measure the torque
for approximately 0.3 seconds before and after the lowest points of the
desired sinusoidal angle" -- the foot is on the ground only then. The gate
opens in those windows (``half_width_s`` = 0.3 s around each lowest point of
the desired angle) and, inside them, only while the sample carries
information about the mass (excitation check):

- ``|cos(theta)| >= cos_min``: the gravity regressor -g r cos(theta) of (26)
  is not degenerate (near +-90 deg the torque says nothing about m);
- ``|tau_L| >= tau_min``: the torque is above the sensor's resolution;
- the inputs are finite.

The gate is a plain per-sample object: ``update(t, theta, tau_L) -> bool``.

Examples
--------
>>> gate = EstimationGate(WindowGate([1.0, 2.0], half_width_s=0.3))
>>> [gate.update(t, 0.0, -1.0) for t in (0.6, 0.75, 1.29, 1.5)]
[False, True, True, False]
>>> gate.update(1.0, 1.5707963, -1.0)        # arm vertical: no mass information
False
"""
from __future__ import annotations

import bisect
import math
from typing import List, Sequence, Tuple

from sea_control.params import ParamError, ParamSpec


class WindowGate:
    """Open within ``half_width_s`` of any of the sorted window centres ``centres_s``.

    Parameters
    ----------
    centres_s : sequence of float
        Times of the lowest points of the desired angle [s].
    half_width_s : float
        Half width of each window [s] (paper: about 0.3 s).

    >>> WindowGate([0.5], 0.1).update(0.45)
    True
    """

    def __init__(self, centres_s: Sequence[float], half_width_s: float = 0.3,
                 intervals_s: Sequence[Tuple[float, float]] = ()) -> None:
        c = [float(x) for x in centres_s]
        if any(not math.isfinite(x) for x in c):
            raise ParamError(f"gating: window centres {c} must be finite times in s")
        if c != sorted(c):
            raise ParamError("gating: window centres must be sorted in time")
        if not (half_width_s > 0.0 and math.isfinite(half_width_s)):
            raise ParamError(f"gating: half_width_s = {half_width_s!r}: expected a positive finite time in s")
        for a, b in intervals_s:
            if not (math.isfinite(a) and math.isfinite(b) and a <= b):
                raise ParamError(f"gating: interval ({a}, {b}) s: expected finite start <= end")
        self.centres: List[float] = c
        self.half_width_s = float(half_width_s)
        self.intervals: List[Tuple[float, float]] = [(float(a), float(b)) for a, b in intervals_s]

    def update(self, t: float) -> bool:
        """True if ``t`` [s] lies in a window (or in one of the extra ``intervals_s``, e.g. the initial phase)."""
        for a, b in self.intervals:
            if a <= t <= b:
                return True
        i = bisect.bisect_left(self.centres, t)
        for j in (i - 1, i):
            if 0 <= j < len(self.centres) and abs(t - self.centres[j]) <= self.half_width_s:
                return True
        return False

    def window_index(self, t: float) -> int:
        """Index of the window holding ``t``, or -1.

        >>> WindowGate([0.5, 2.0], 0.3).window_index(1.8)
        1
        """
        i = bisect.bisect_left(self.centres, t)
        for j in (i - 1, i):
            if 0 <= j < len(self.centres) and abs(t - self.centres[j]) <= self.half_width_s:
                return j
        return -1


class EstimationGate:
    """Window gate plus excitation check; ``update(t, theta, tau_L) -> active``.

    Parameters
    ----------
    windows : WindowGate
    cos_min : float
        Minimum |cos(theta)| (gravity regressor not degenerate) [-].
    tau_min : float
        Minimum |tau_L| the sensor resolves [N m].
    """

    def __init__(self, windows: WindowGate, cos_min: float = 0.2, tau_min: float = 0.0) -> None:
        if not (0.0 <= cos_min < 1.0):
            raise ParamError(f"gating: cos_min = {cos_min!r} is out of range: expected 0 <= cos_min < 1")
        if not (tau_min >= 0.0 and math.isfinite(tau_min)):
            raise ParamError(f"gating: tau_min = {tau_min!r}: expected a finite torque >= 0 N m")
        self.windows = windows
        self.cos_min = float(cos_min)
        self.tau_min = float(tau_min)

    def update(self, t: float, theta: float, tau_L: float) -> bool:
        """True if the estimator may use this sample."""
        if not (math.isfinite(theta) and math.isfinite(tau_L)):
            return False
        if not self.windows.update(t):
            return False
        return abs(math.cos(theta)) >= self.cos_min and abs(tau_L) >= self.tau_min


def gating_specs(prefix: str = "gating.") -> List[ParamSpec]:
    """ParamSpec list of the gate.

    >>> [s.name for s in gating_specs()]
    ['gating.half_width_s', 'gating.cos_min', 'gating.tau_min']
    """
    return [
        ParamSpec(prefix + "half_width_s", 0.3, "half width of the estimation window around each lowest point (paper: 0.3 s)", "s", 0.0, 10.0, min_exclusive=True),
        ParamSpec(prefix + "cos_min", 0.2, "excitation check: minimum |cos(theta)| of the gravity regressor", "", 0.0, 1.0, max_exclusive=True),
        ParamSpec(prefix + "tau_min", 0.0, "excitation check: minimum |tau_L| the sensor resolves", "N m", 0.0, 1e3),
    ]
