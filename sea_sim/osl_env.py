"""Environment motor of the OSL testbed: imposes theta_j on the spring's joint side.

Paper 001, Sec. III and Fig. 1(a): a second OSL motor behind a 50:1 gearbox
"simulate[s] the environment" and applies wavelets and pulses in theta_j to the
knee SEA. Position control is our reading (Sec. III-A: "perturbations in joint
angle ... via the environment actuator"); the paper also feeds that motor a
feedforward voltage V_j^des (Fig. 2), which this model does not need.

Two modes:

- ``"ideal"`` (default): kinematic. Between samples theta_j follows the cubic
  Hermite segment from (theta_k, theta_dot_k) to (theta_cmd, theta_dot_cmd),
  reaching theta_cmd exactly at t_{k+1}. theta_dot_cmd is the commanded rate
  when the caller gives one, else the 3-point backward difference
  (3 theta_cmd - 4 theta_k + theta_{k-1}) / (2 T_s) (the secant on the first
  step). The velocity is continuous across samples. Pass the rate when it is
  known: the backward difference still lags, and the FSF predictor, which
  extrapolates phi_j from phi_j and phi_j', is sensitive to that. The
  experiments (``osl_frequency_response``, ``osl_walking_perturbation``,
  ``osl_dob_walking_limit``) and the node graph's ``/osl/environment_command``
  give the position only, as a position-controlled environment motor receives
  its set-points, so their results (the README's Table III block) include that
  lag; ``freq_id.wavelet_rate`` gives the wavelets' exact rate for a caller who
  wants the other choice.
- ``"motor"``: the same Hermite reference tracked by a critically damped
  position servo of bandwidth ``bandwidth_hz`` (with the reference's
  acceleration as feedforward), with the acceleration and the speed clipped at the environment motor's limits (joint frame).

Everything is joint frame (rad, rad/s). Integration runs on the plant's
substep grid.

Examples
--------
>>> env = EnvMotor(T_s=0.01, substeps=2)
>>> path = env.advance(0.1, None)      # from rest; end rate = secant 10 rad/s
>>> [round(th, 4) for th, _ in path]
[0.0375, 0.1]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional, Tuple


@dataclass
class EnvMotor:
    """Environment motor imposing theta_j (joint frame).

    Parameters
    ----------
    T_s : float
        Controller sample time [s].
    substeps : int
        Integration substeps per sample.
    mode : {"ideal", "motor"}
    max_speed_rad_s, max_accel_rad_s2 : float
        Joint-frame limits of the ``"motor"`` mode [rad/s], [rad/s^2].
    bandwidth_hz, damping_ratio : float
        Position-servo natural frequency [Hz] and damping [-] of the ``"motor"`` mode.
    """

    T_s: float
    substeps: int
    mode: str = "ideal"
    max_speed_rad_s: float = 6.5
    max_accel_rad_s2: float = 400.0
    bandwidth_hz: float = 30.0
    damping_ratio: float = 1.0
    theta: float = field(default=0.0, init=False)
    theta_dot: float = field(default=0.0, init=False)
    _ref: float = field(default=0.0, init=False)
    _ref_dot: float = field(default=0.0, init=False)
    _ref_prev: Optional[float] = field(default=None, init=False)

    def reset(self, theta: float = 0.0) -> None:
        """Rest at ``theta`` [rad]."""
        self.theta = self._ref = float(theta)
        self.theta_dot = self._ref_dot = 0.0
        self._ref_prev = None

    def advance(self, theta_cmd: float, theta_dot_cmd: Optional[float]) -> List[Tuple[float, float]]:
        """Integrate one sample; return (theta_j, theta_j_dot) at the end of each substep."""
        T = self.T_s
        n = self.substeps
        p0, v0 = self._ref, self._ref_dot
        p1 = float(theta_cmd)
        if theta_dot_cmd is not None:
            v1 = float(theta_dot_cmd)
        elif self._ref_prev is None:
            v1 = (p1 - p0) / T                                    # secant
        else:                                                     # 3-point backward difference, O(T^2)
            v1 = (3.0 * p1 - 4.0 * p0 + self._ref_prev) / (2.0 * T)
        out: List[Tuple[float, float]] = []
        h = T / n
        wn = 2.0 * math.pi * self.bandwidth_hz
        for i in range(1, n + 1):
            s = i / n
            s2, s3 = s * s, s * s * s
            # cubic Hermite reference through (p0, v0) -> (p1, v1)
            r = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * T * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * T * v1
            rd = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * T * v0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * T * v1) / T
            rdd = ((12 * s - 6) * p0 + (6 * s - 4) * T * v0 + (-12 * s + 6) * p1 + (6 * s - 2) * T * v1) / (T * T)
            if self.mode == "ideal":
                self.theta, self.theta_dot = r, rd
            else:
                a = rdd + wn * wn * (r - self.theta) + 2.0 * self.damping_ratio * wn * (rd - self.theta_dot)
                a = min(max(a, -self.max_accel_rad_s2), self.max_accel_rad_s2)
                v = self.theta_dot + h * a
                v = min(max(v, -self.max_speed_rad_s), self.max_speed_rad_s)
                self.theta += h * 0.5 * (self.theta_dot + v)
                self.theta_dot = v
            out.append((self.theta, self.theta_dot))
        self._ref_prev = p0
        self._ref, self._ref_dot = p1, v1
        return out
