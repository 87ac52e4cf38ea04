"""Force control of the RFSEA: P + feedforward, DOB (8)-(10), arm PID + gravity FF (31), paper 000.

Signals are in the actuator's force units: the commanded actuator force
F_m = N_m tau_m [N] and the spring force F_s = -K_s x_s [N].

Force DOB (Fig. 3). The nominal plant is derived from (1)-(2) with the load
locked (see :mod:`sea_control.core.rfsea_model`): P_n(s) = K_n / (M_n s^2 +
B_n s + K_n) with M_n = N_m^2 J_m + M_s, B_n = N_m^2 B_m + B_s, K_n = K_s. The
printed (9) divides M_n and B_n by ``N_m k_tau rho + eta^-1``, whose k_tau and
rho the paper never defines; with F_m as the input that factor is 1. Q is the
second-order Butterworth (10), Q(s) = 1 / ((s/w_c)^2 + 1.4142 (s/w_c) + 1).
Both Q and Q P_n^-1 are discretised once (bilinear, prewarped at w_c) and

    d_hat_k = [Q P_n^-1](F_s)_k - [Q](F_m)_{k-1-d},    F_m,k = F_c,k - d_hat_k

with d the command latency of the drive: F_s at t_k is first affected by the
command that acted over [t_{k-1}, t_k), i.e. F_m,{k-1-d} (the DOB's model of
the delay).

Arm position loop (Figs. 1, 7, 8): a PID on the arm angle gives a torque,
converted to force by f(phi)^-1 (14), plus the gravity feedforward (31) with
the estimated mass, F_l = -f(phi)^-1 tau_g(m_hat, theta) (sign: see
:func:`sea_control.core.linkage.gravity_ff_force`).
"""
from __future__ import annotations

import math
from collections import deque
from typing import Any, Deque, Dict, List, Mapping, Optional, Tuple

import numpy as np

from sea_control.core.linkage import f_phi, geometry_from, gravity_ff_force, linkage_closes, linkage_specs, tau_g
from sea_control.core.rfsea_model import RFSEAParams, params_from, rfsea_nominal_specs
from sea_control.params import ParamSpec, ParamTable


def _bilinear(num: np.ndarray, den: np.ndarray, dt: float, w_warp: float) -> Tuple[np.ndarray, np.ndarray]:
    """Second-order num/den (descending s) -> z-domain (b, a), a[0] = 1, prewarped at w_warp [rad/s]."""
    c = w_warp / math.tan(w_warp * dt / 2.0)        # s = c (z - 1) / (z + 1)
    n = np.concatenate([np.zeros(3 - len(num)), num])
    d = np.concatenate([np.zeros(3 - len(den)), den])
    # s^2 -> c^2 (z-1)^2, s -> c (z-1)(z+1), 1 -> (z+1)^2 ; coefficients of z^2, z, 1
    basis = np.array([[c * c, -2 * c * c, c * c], [c, 0.0, -c], [1.0, 2.0, 1.0]])
    b, a = n @ basis, d @ basis
    return b / a[0], a / a[0]


class _TF2:
    """Direct-form-I second-order section."""

    def __init__(self, b: np.ndarray, a: np.ndarray) -> None:
        self.b0, self.b1, self.b2 = (float(x) for x in b)
        self.a1, self.a2 = float(a[1]), float(a[2])
        self.reset()

    def reset(self, x0: float = 0.0, y0: float = 0.0) -> None:
        self.x1 = self.x2 = x0
        self.y1 = self.y2 = y0

    def update(self, x: float) -> float:
        y = self.b0 * x + self.b1 * self.x1 + self.b2 * self.x2 - self.a1 * self.y1 - self.a2 * self.y2
        self.x2, self.x1, self.y2, self.y1 = self.x1, x, self.y1, y
        return y


def force_specs() -> List[ParamSpec]:
    """Section ``dob``: force P controller + feedforward and the DOB."""
    S = ParamSpec
    return [
        S("force.K_p", 1.0, "P gain of the force loop (F_m per N of force error)", "", 0.0, 100.0),
        S("force.ff_gain", 1.0, "feedforward of the desired force (P_n(0) = 1)", "", 0.0, 2.0),
        S("force.ref_filter_hz", 0.0, "first-order 'feedforward filter' on F_d (0 = off)", "Hz", 0.0, 200.0),
        S("dob.enabled", True, "use the disturbance observer (Fig. 3)"),
        S("dob.f_c_hz", 25.0, "cutoff w_c / 2 pi of the Butterworth Q (10) (paper: empirical)", "Hz", 0.05, 200.0),
        S("dob.delay_samples", 1, "latency d the DOB assumes for the command", "samples", 0, 100),
        S("dob.d_max", 897.2, "bound on the disturbance estimate", "N", 0.0, 1e5, min_exclusive=True),
    ]


def q_below_nyquist(v: Mapping[str, Any]) -> Optional[str]:
    """Cross-check: the Q cutoff must lie below the Nyquist frequency 1 / (2 T_s)."""
    ny = 0.5 / v["nominal.T_s"]
    if v["dob.f_c_hz"] >= ny:
        return f"dob.f_c_hz = {v['dob.f_c_hz']} Hz must be below the Nyquist frequency {ny:g} Hz of nominal.T_s"
    return None


def force_table(section: str = "dob") -> ParamTable:
    return ParamTable(section, list(rfsea_nominal_specs()) + force_specs(), checks=(q_below_nyquist,))


class ForceDOB:
    """Disturbance observer on the force loop, with P_n derived from the model and Q of (10).

    Parameters
    ----------
    p : RFSEAParams
        Nominal model (gives P_n (8)-(9) and T_s).
    f_c_hz : float
        Q cutoff [Hz].
    delay_samples : int
        Command latency d [samples].
    d_max : float
        Bound on |d_hat| [N] (so the DOB cannot wind up through saturation).

    Examples
    --------
    >>> dob = ForceDOB(RFSEAParams(), 4.0)
    >>> for _ in range(5000):
    ...     d = dob.update(F_s=1.0, F_m=0.0)     # steady 1 N that no command explains
    >>> round(d, 6)
    1.0
    """

    def __init__(self, p: RFSEAParams, f_c_hz: float, delay_samples: int = 1, d_max: float = 897.2) -> None:
        if not 0.0 < f_c_hz < 0.5 / p.T_s:
            raise ValueError(f"ForceDOB: f_c_hz = {f_c_hz} Hz: expected 0 < f_c < Nyquist {0.5 / p.T_s:g} Hz")
        w = 2.0 * math.pi * f_c_hz
        q_den = np.array([1.0 / w**2, 1.4142 / w, 1.0])                     # (10)
        qpinv_num = np.array([p.M_n, p.B_n, p.K_n]) / p.K_n                  # Q P_n^-1
        self.Q = _TF2(*_bilinear(np.array([1.0]), q_den, p.T_s, w))
        self.QPinv = _TF2(*_bilinear(qpinv_num, q_den, p.T_s, w))
        self.d_max = d_max
        self.delay = int(delay_samples)
        self.reset()

    def reset(self, F_0: Optional[float] = None) -> None:
        """Zero state, or (``F_0`` [N]) the steady state of a constant force F_s = F_m = F_0 (d_hat = 0)."""
        x0 = 0.0 if F_0 is None else float(F_0)
        self.Q.reset(x0, x0)
        self.QPinv.reset(x0, x0)
        self.u_hist: Deque[float] = deque([x0] * (self.delay + 1), maxlen=self.delay + 1)
        self.d_hat = 0.0
        self.primed = F_0 is not None

    def update(self, F_s: float, F_m: float) -> float:
        """d_hat_k from the measured force F_s(t_k) [N]; ``F_m`` is the command of the *previous* sample [N].

        The first call after ``reset()`` starts from the steady state at F_s (no start-up transient)."""
        if not self.primed:
            self.reset(F_s)
            F_m = F_s
        self.u_hist.append(F_m)                      # u_hist[0] = F_m from d samples before the last
        d = self.QPinv.update(F_s) - self.Q.update(self.u_hist[0])
        self.d_hat = max(-self.d_max, min(self.d_max, d))
        return self.d_hat


class ForceController:
    """P + feedforward force controller with an optional DOB; outputs the motor torque.

    tau_m = F_m / N_m,  F_m = ff_gain F_r + K_p (F_r - F_s) - d_hat,
    with F_r = F_d, or F_d through a first-order low-pass (``force.ref_filter_hz``),
    the "feedforward filter" of Fig. 4.

    Examples
    --------
    >>> fc = ForceController({"dob.enabled": False, "force.K_p": 2.0})
    >>> round(fc.update(F_d=5.0, F_s=5.0) * 9425, 6)         # at the set point: F_m = F_d
    5.0
    """

    def __init__(self, params: Optional[Mapping[str, Any]] = None) -> None:
        self.table = force_table()
        self.params: Dict[str, Any] = self.table.resolve(dict(params or {}))
        self._configure()

    def _configure(self) -> None:
        v = self.params
        self.nominal = params_from(v)
        self.dob = ForceDOB(self.nominal, v["dob.f_c_hz"], v["dob.delay_samples"], v["dob.d_max"]) if v["dob.enabled"] else None
        self.K_p, self.ff = v["force.K_p"], v["force.ff_gain"]
        f_r = v["force.ref_filter_hz"]
        self.a_ref = 1.0 - math.exp(-2.0 * math.pi * f_r * self.nominal.T_s) if f_r > 0.0 else 1.0
        self.F_r: Optional[float] = None
        self.F_m_prev = 0.0
        self.d_hat = 0.0

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate (ParamError, nothing changed), then rebuild the filters."""
        self.params = self.table.resolve(dict(changes), base=self.params)
        self._configure()

    def reset(self) -> None:
        self._configure()

    def update(self, F_d: float, F_s: float) -> float:
        """Motor torque command [N m] for desired force F_d [N] and measured spring force F_s [N]."""
        self.F_r = F_d if self.F_r is None else self.F_r + self.a_ref * (F_d - self.F_r)
        F_c = self.ff * self.F_r + self.K_p * (self.F_r - F_s)
        if self.dob is not None:
            if not self.dob.primed:
                self.F_m_prev = F_s
            self.d_hat = self.dob.update(F_s, self.F_m_prev)
        F_m = F_c - self.d_hat
        self.F_m_prev = F_m
        return F_m / self.nominal.N_m


def arm_specs() -> List[ParamSpec]:
    """Section ``arm_controller``: the arm-angle PID (torque gains) and the gravity feedforward."""
    S = ParamSpec
    return [
        S("pid.K_p", 30.0, "P gain on the arm angle", "N m/rad", 0.0, 1e4),
        S("pid.K_i", 30.0, "I gain on the arm angle", "N m/(rad s)", 0.0, 1e5),
        S("pid.K_d", 4.0, "D gain on the arm rate (on the measurement, desired rate fed forward)", "N m s/rad", 0.0, 1e3),
        S("pid.i_max", 20.0, "bound on the integral term", "N m", 0.0, 1e3),
        S("gravity_ff", True, "add the gravity feedforward (31) with the estimated mass"),
    ]


def arm_table(section: str = "arm_controller") -> ParamTable:
    return ParamTable(section, list(rfsea_nominal_specs()) + list(linkage_specs()) + arm_specs(),
                      checks=(linkage_closes,))


class ArmPID:
    """PID on the arm angle -> actuator force F_pid = tau_pid / f(phi) [N], plus F_ff of (31).

    Bumpless feedforward transfer. Between estimation windows the mass
    estimate m_hat is held, so after a load change the integrator absorbs the
    gravity torque the stale feedforward misses. When m_hat then changes, the
    feedforward torque -tau_g(m_hat, theta) (17) changes by
    -r g cos(theta) (m_hat - m_prev); the same amount is moved out of the
    integrator, i_term += tau_g(m_hat, theta) - tau_g(m_prev, theta), so that
    i_term + feedforward torque is continuous at the switch (the estimate
    re-splits the held torque, it does not add to it). The integrator bound
    ``pid.i_max`` still applies afterwards. Only when ``gravity_ff`` is on;
    ``reset()`` forgets m_prev (the first update after it never adjusts).

    Examples
    --------
    >>> pid = ArmPID({"pid.K_i": 0.0, "pid.K_d": 0.0, "pid.K_p": 10.0})
    >>> F_pid, F_ff = pid.update(theta_d=0.1, theta=0.0, theta_dot_d=0.0, theta_dot=0.0, m_hat=0.0)
    >>> round(F_pid, 2), abs(F_ff)                    # 1 N m through f(phi) = 0.0485 m
    (20.62, 0.0)
    """

    def __init__(self, params: Optional[Mapping[str, Any]] = None) -> None:
        self.table = arm_table()
        self.params: Dict[str, Any] = self.table.resolve(dict(params or {}))
        self._configure()

    def _configure(self) -> None:
        v = self.params
        self.geometry = geometry_from(v)
        self.T_s = params_from(v).T_s
        self.K_p, self.K_i, self.K_d, self.i_max = v["pid.K_p"], v["pid.K_i"], v["pid.K_d"], v["pid.i_max"]
        self.ff_on = bool(v["gravity_ff"])
        self.i_term = 0.0
        self.m_prev: Optional[float] = None

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate (ParamError, nothing changed), then apply (the integral is kept)."""
        i, m = self.i_term, self.m_prev
        self.params = self.table.resolve(dict(changes), base=self.params)
        self._configure()
        self.i_term = max(-self.i_max, min(self.i_max, i))
        self.m_prev = m

    def reset(self) -> None:
        self.i_term = 0.0
        self.m_prev = None

    def update(self, theta_d: float, theta: float, theta_dot_d: float, theta_dot: float, m_hat: float) -> Tuple[float, float]:
        """(F_pid, F_ff) [N] for the desired and estimated arm angle [rad], rate [rad/s] and mass [kg]."""
        e = theta_d - theta
        g = self.geometry
        if self.ff_on and self.m_prev is not None and m_hat != self.m_prev:
            self.i_term += tau_g(m_hat, theta, g) - tau_g(self.m_prev, theta, g)     # bumpless transfer
        self.m_prev = m_hat
        self.i_term = max(-self.i_max, min(self.i_max, self.i_term + self.K_i * e * self.T_s))
        tau = self.K_p * e + self.i_term + self.K_d * (theta_dot_d - theta_dot)
        F_pid = tau / f_phi(theta - g.alpha_0, g)
        F_ff = gravity_ff_force(m_hat, theta, g) if self.ff_on else 0.0
        return F_pid, F_ff
