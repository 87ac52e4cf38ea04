"""Impedance model (11)-(13) with mass-compensated input torque (32)-(33).

Kim & Lee, "Implementation of Mass-Independent Impedance Control for RFSEA
Using a Linkage Arm", IEEE Access 7 (2019), Section III-B, Figs. 1 and 8.

Impedance model, (11)-(13):

    tau = B_d (theta_d' - theta_r') + K_d (theta_d - theta_r)          (11)
    theta_d = theta_r + Delta theta                                    (12)
    Delta theta = tau / (B_d s + K_d)                                  (13)

discretised with its pole matched (unit DC gain 1/K_d, exact for a step):

    a = exp(-K_d T_s / B_d)            (a = 0 for B_d = 0: a pure spring)
    Delta theta_k = a Delta theta_{k-1} + (1 - a) tau_k / K_d

Torque compensation, (32)-(33), written against the arm model (18) (the
torque tau_L = f(phi) F_l measured through the spring, (14)):

    tau_model(m) = (J_a + m r_I^2) theta'' - m g r cos(theta)          (18) + load inertia
    Delta m = m_hat - m_ref                                            (33)
    tau = s_c [k_s tau_meas - tau_model(m_ref) - Delta m (r_I^2 theta''_I - g r cos theta)]  (32)

with theta''_I the acceleration used for the inertia of Delta m (see below).

``s_c`` (``contact_sign``, default -1) turns the unexplained actuator torque into
the contact torque acting on the arm in +theta, so the arm yields the way an
uncompensated load pushes it; ``k_s`` is the torque-chain calibration
(``tau_scale``). The target impedance is set up for the reference load
``m_ref`` ("no angle under a no-load condition", Section IV).

Deviations from the paper. (32) is printed tau = tau_meas - g(Delta m, theta_a).
Here the input is also relieved of tau_model(m_ref), the torque the arm model
(18) explains for the reference load: the arm's own inertia J_a theta'' and
m_ref g r cos(theta). Without it the impedance model would yield to the arm's
own motion and weight, which is not an external torque; the paper's target
impedance is "set up to avoid generating any angle under a no-load condition"
(Section IV), which this term does for any m_ref. And tau_meas is read as the
actuator's torque, so s_c = -1 makes the contact torque on the arm (above).
Further, (32) compensates only the gravity torque
g(Delta m, theta) of (17). At the lowest point of the sinusoid the load's
inertia torque Delta m r^2 theta'' remains (m r^2 theta''/K_d: about
0.023 deg per kg at K_d = 150 N m/rad on the mass experiment's 40 deg, 3 s dip), so ``r_I`` (default r: a point load) adds it. A
compensation that overshoots the true mass renders a negative mass
(m - m_hat) r^2 s^2 + B_d s + K_d, which is unstable for an ideal position
loop (a position loop much stiffer than K_d follows theta_d closely, and
(J s^2 + K_v s + K_p)(B_d s + K_d) - K_p (m_hat - m) r^2 s^2 loses its s^2
coefficient). Therefore the load-inertia term uses the *desired* acceleration
``theta_ddot_ref`` when the caller passes it (feed-forward: no loop is closed
through an overshooting m_hat, and the true load inertia left in tau_meas is a
positive mass); without it, the measured theta'' low-passed at
``theta_ddot_lpf_hz`` is used (stable only while the overshoot is small).

Examples
--------
>>> imp = ImpedanceModel(K_d=150.0, B_d=0.0, T_s=1e-3, r=0.2, J_a=0.05)
>>> tau = imp.compensate(-9.81 * 0.2 * 5.0, 0.0, 0.0, 0.0)   # 5 kg, not estimated
>>> round(tau, 4), round(imp.update(tau), 5)
(9.81, 0.0654)
>>> imp.reset(); abs(imp.compensate(-9.81 * 0.2 * 5.0, 5.0, 0.0, 0.0)) < 1e-12   # estimated: no yield
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, List, Mapping, Optional

from sea_control.params import ParamError, ParamSpec

G: float = 9.81  #: gravity [m/s^2]


@dataclass(frozen=True)
class ImpedanceConfig:
    """Impedance-model and compensation parameters.

    Attributes
    ----------
    K_d : float  desired stiffness K_d [N m/rad], > 0 (11)
    B_d : float  desired damping B_d [N m s/rad], >= 0 (11)
    T_s : float  controller sample time [s]
    r : float  nominal load radius r of (17) [m]
    J_a : float  nominal arm inertia J_a of (18) [kg m^2]
    m_ref : float  reference mass m_ref of (33) [kg], >= 0
    r_I : float  load point-inertia radius [m]; 0 = paper's (32) (gravity only)
    theta_ddot_lpf_hz : float  first-order low-pass on theta'' in the inertia term [Hz]; 0 = off
    tau_scale : float  torque-chain calibration k_s [-]
    contact_sign : float  s_c, +1 or -1 [-]
    g : float  gravity [m/s^2]
    """

    K_d: float = 150.0
    B_d: float = 10.0
    T_s: float = 1e-3
    r: float = 0.2
    J_a: float = 0.05
    m_ref: float = 0.0
    r_I: float = 0.2
    theta_ddot_lpf_hz: float = 0.0
    tau_scale: float = 1.0
    contact_sign: float = -1.0
    g: float = G

    def reasons(self) -> List[str]:
        """Every reason this configuration is invalid (empty if valid)."""
        out = [f"{k} = {v!r} is not finite: expected a finite number" for k, v in self.__dict__.items() if not math.isfinite(v)]
        if out:
            return out
        if self.K_d <= 0.0:
            out.append(f"K_d = {self.K_d!r}: expected a desired stiffness K_d > 0 N m/rad (13)")
        if self.B_d < 0.0:
            out.append(f"B_d = {self.B_d!r}: expected a desired damping B_d >= 0 N m s/rad (13)")
        if self.T_s <= 0.0:
            out.append(f"T_s = {self.T_s!r}: expected a sample time > 0 s")
        if self.m_ref < 0.0:
            out.append(f"m_ref = {self.m_ref!r} is a negative mass: expected m_ref >= 0 kg (33)")
        if self.r <= 0.0 or self.r_I < 0.0:
            out.append(f"r = {self.r!r}, r_I = {self.r_I!r}: expected r > 0 m and r_I >= 0 m")
        if self.J_a < 0.0:
            out.append(f"J_a = {self.J_a!r} is a negative inertia: expected J_a >= 0 kg m^2")
        if self.theta_ddot_lpf_hz < 0.0 or (self.theta_ddot_lpf_hz > 0.0 and self.theta_ddot_lpf_hz >= 0.5 / self.T_s):
            out.append(f"theta_ddot_lpf_hz = {self.theta_ddot_lpf_hz!r}: expected 0 (off) or 0 < f < Nyquist {0.5 / self.T_s:g} Hz")
        if self.tau_scale <= 0.0:
            out.append(f"tau_scale = {self.tau_scale!r}: expected a positive calibration factor")
        if self.contact_sign not in (1.0, -1.0):
            out.append(f"contact_sign = {self.contact_sign!r}: expected +1 or -1")
        return out

    def checked(self) -> "ImpedanceConfig":
        r = self.reasons()
        if r:
            raise ParamError("impedance: " + "; ".join(r))
        return self


class ImpedanceModel:
    """Discrete impedance model (13) plus the compensation (32)-(33).

    Hook interface: ``update(tau) -> delta_theta`` [rad] and
    ``compensate(tau_meas, m_hat, theta, theta_ddot) -> tau`` [N m].
    Construct with an :class:`ImpedanceConfig` and/or its fields as keywords.
    """

    def __init__(self, cfg: Optional[ImpedanceConfig] = None, **kw: Any) -> None:
        self._apply(replace(cfg or ImpedanceConfig(), **kw).checked())
        self._pending: Optional[ImpedanceConfig] = None
        self.reset()

    def _apply(self, cfg: ImpedanceConfig) -> None:
        self.cfg = cfg
        self.a = math.exp(-cfg.K_d * cfg.T_s / cfg.B_d) if cfg.B_d > 0.0 else 0.0   # pole of (13)
        self.b = (1.0 - self.a) / cfg.K_d                                          # unit DC gain 1/K_d
        f = cfg.theta_ddot_lpf_hz
        self.a_f = math.exp(-2.0 * math.pi * f * cfg.T_s) if f > 0.0 else 0.0       # theta'' low-pass pole

    def reset(self) -> None:
        """Zero the impedance state and the theta'' filter."""
        self.delta_theta: float = 0.0
        self.theta_ddot_f: float = 0.0
        self._f_init = False

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate now (ParamError, nothing changed), apply at the next :meth:`update`."""
        unknown = [k for k in changes if k not in ImpedanceConfig.__dataclass_fields__]
        if unknown:
            raise ParamError(f"impedance: unknown parameter(s) {unknown}: expected one of {list(ImpedanceConfig.__dataclass_fields__)}")
        self._pending = replace(self._pending or self.cfg, **{k: float(v) for k, v in changes.items()}).checked()

    def update(self, tau: float) -> float:
        """Delta theta_k [rad] from the contact torque tau_k [N m], (13)."""
        if self._pending is not None:
            self._apply(self._pending)
            self._pending = None
        if not math.isfinite(tau):
            raise ParamError(f"impedance.update: tau = {tau!r} is not finite: expected a torque in N m")
        self.delta_theta = self.a * self.delta_theta + self.b * tau          # Delta theta = tau / (B_d s + K_d)
        return self.delta_theta

    def tau_model(self, m: float, theta: float, theta_ddot: float) -> float:
        """Model torque tau_L of (18) for a load m [kg], with the load inertia [N m].

        >>> round(ImpedanceModel().tau_model(2.0, 0.0, 0.0), 3)
        -3.924
        """
        c = self.cfg
        return (c.J_a + m * c.r_I * c.r_I) * theta_ddot - m * c.g * c.r * math.cos(theta)

    def compensate(self, tau_meas: float, m_hat: float, theta: float, theta_ddot: float,
                   theta_ddot_ref: Optional[float] = None) -> float:
        """Contact torque tau for the impedance model, (32)-(33) [N m].

        Parameters
        ----------
        tau_meas : float  measured arm torque tau_L = f(phi) F_l [N m]
        m_hat : float  estimated load mass [kg] (m_ref for "without estimation")
        theta : float  arm angle [rad]
        theta_ddot : float  arm acceleration estimate [rad/s^2]
        theta_ddot_ref : float, optional  desired arm acceleration [rad/s^2]; used for
            the inertia of Delta m when given (stable when m_hat overshoots)
        """
        if self.a_f > 0.0:
            if not self._f_init:
                self.theta_ddot_f, self._f_init = theta_ddot, True
            self.theta_ddot_f = self.a_f * self.theta_ddot_f + (1.0 - self.a_f) * theta_ddot
        else:
            self.theta_ddot_f = theta_ddot
        c = self.cfg
        dm = m_hat - c.m_ref                                                   # Delta m (33)
        thdd_I = self.theta_ddot_f if theta_ddot_ref is None else theta_ddot_ref
        g_dm = dm * (c.r_I * c.r_I * thdd_I - c.g * c.r * math.cos(theta))    # -g(Delta m, theta) + inertia
        return c.contact_sign * (c.tau_scale * tau_meas - self.tau_model(c.m_ref, theta, theta_ddot) - g_dm)  # (32)


def impedance_specs(prefix: str = "impedance.") -> List[ParamSpec]:
    """ParamSpec list of the impedance model and its compensation.

    >>> [s.name for s in impedance_specs()][:2]
    ['impedance.K_d', 'impedance.B_d']
    """
    d = ImpedanceConfig()
    p = prefix
    return [
        ParamSpec(p + "K_d", d.K_d, "desired stiffness K_d (11)", "N m/rad", 0.0, 1e5, min_exclusive=True),
        ParamSpec(p + "B_d", d.B_d, "desired damping B_d (11)", "N m s/rad", 0.0, 1e4),
        ParamSpec(p + "m_ref", d.m_ref, "reference mass m_ref of (33): the target impedance is set up for it", "kg", 0.0, 1000.0),
        ParamSpec(p + "inertia_comp", True, "also compensate the load inertia Delta m r^2 theta'' (beyond (32))"),
        ParamSpec(p + "theta_ddot_lpf_hz", 5.0, "low-pass of theta'' in the inertia compensation (0 = off)", "Hz", 0.0, 1e4),
        ParamSpec(p + "contact_sign", -1.0, "sign from actuator torque to contact torque on the arm (+1 or -1)", "", -1.0, 1.0,
                  step=2.0),
    ]
