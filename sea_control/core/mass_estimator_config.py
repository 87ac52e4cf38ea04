"""Configuration of the load-mass estimators of :mod:`sea_control.core.mass_estimation`.

Kim & Lee, "Implementation of Mass-Independent Impedance Control for RFSEA
Using a Linkage Arm", IEEE Access 7 (2019), Section III-B: :class:`EstimatorConfig`
(the RLS (24)-(30) and LMS/NLMS settings, checked with a reason for every
invalid value), the node parameters of the estimators (:func:`estimator_specs`)
and the configuration from a resolved node section (:func:`config_from`).
Re-exported by :mod:`sea_control.core.mass_estimation`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional

from sea_control.core.mass_calibration import G
from sea_control.params import ParamError, ParamSpec


@dataclass(frozen=True)
class EstimatorConfig:
    """Configuration shared by the RLS, LMS and NLMS load-mass estimators.

    Attributes
    ----------
    r : float
        Nominal load radius r [m] (linkage geometry, nominal).
    J_a0 : float
        Initial arm-inertia estimate J_a [kg m^2] (nominal).
    m0 : float
        Initial mass estimate [kg].
    r_I : float
        Load point-inertia radius [m] (0: paper's (26) exactly).
    lam : float
        RLS forgetting factor lambda, 0 < lambda <= 1 (24).
    P0_J, P0_m : float
        Initial covariance of J_a [kg^2 m^4] and m [kg^2] (RLS).
    P_max : float
        Upper bound of trace(P) (RLS), no windup.
    reset_on_window : bool
        Reset the mass covariance at every rising edge of ``active`` (RLS).
    mu : float
        LMS step [1/(N m)^2 per sample] or NLMS normalised step (0, 2).
    lms_prior_weight : bool
        LMS/NLMS: scale the J_a step by P0_J/P0_m, the weighting of the RLS's
        initial covariance (a preconditioned LMS), so a baseline can be given
        the same J_a prior as the RLS. False: the plain LMS of the paper.
    eps : float
        NLMS regularisation [(N m/kg)^2].
    sigma_min_sq : float
        Excitation threshold on sigma^T sigma; weaker samples are skipped.
    tau_scale : float
        Torque-chain calibration factor applied to tau_L [-].
    m_max : float
        Physical upper bound of the load mass [kg]; estimates are not clipped
        (a clipped estimate hides a fault) but ``out_of_range`` reports it.
    g : float
        Gravity [m/s^2].
    """

    r: float = 0.2
    J_a0: float = 0.05
    m0: float = 0.0
    r_I: float = 0.0
    lam: float = 1.0
    P0_J: float = 1e-6
    P0_m: float = 1e3
    P_max: float = 1e4
    reset_on_window: bool = True
    mu: float = 6e-4
    lms_prior_weight: bool = False
    eps: float = 1e-3
    sigma_min_sq: float = 1e-6
    tau_scale: float = 1.0
    m_max: float = 50.0
    g: float = G

    def reasons(self) -> List[str]:
        """Every reason this configuration is invalid (empty if valid)."""
        out: List[str] = []
        for k, v in self.__dict__.items():
            if isinstance(v, float) and not math.isfinite(v):
                out.append(f"{k} = {v!r} is not finite: expected a finite number")
        if not (0.0 < self.lam <= 1.0):
            out.append(f"lam = {self.lam!r} is out of range: forgetting factor lambda must satisfy 0 < lambda <= 1 (24)")
        if self.m0 < 0.0:
            out.append(f"m0 = {self.m0!r} is a negative mass: expected m0 >= 0 kg")
        if self.m_max <= 0.0:
            out.append(f"m_max = {self.m_max!r}: expected a positive mass bound in kg")
        if self.r <= 0.0:
            out.append(f"r = {self.r!r}: expected a positive load radius in m")
        if self.r_I < 0.0:
            out.append(f"r_I = {self.r_I!r}: expected r_I >= 0 m")
        if self.J_a0 < 0.0:
            out.append(f"J_a0 = {self.J_a0!r} is a negative inertia: expected J_a0 >= 0 kg m^2")
        if self.P0_J <= 0.0 or self.P0_m <= 0.0:
            out.append(f"P0_J = {self.P0_J!r}, P0_m = {self.P0_m!r}: initial covariances must be > 0")
        if self.P_max < self.P0_J + self.P0_m:
            out.append(f"P_max = {self.P_max!r} < P0_J + P0_m = {self.P0_J + self.P0_m!r}: the bound must admit the initial covariance")
        if self.mu <= 0.0:
            out.append(f"mu = {self.mu!r}: expected a positive step size")
        if self.eps <= 0.0 or self.sigma_min_sq < 0.0:
            out.append(f"eps = {self.eps!r}, sigma_min_sq = {self.sigma_min_sq!r}: expected eps > 0 and sigma_min_sq >= 0")
        if self.tau_scale <= 0.0:
            out.append(f"tau_scale = {self.tau_scale!r}: expected a positive calibration factor")
        if self.g <= 0.0:
            out.append(f"g = {self.g!r}: expected g > 0 m/s^2")
        return out

    def checked(self) -> "EstimatorConfig":
        """Return self, or raise ParamError with every reason."""
        r = self.reasons()
        if r:
            raise ParamError("mass estimator: " + "; ".join(r))
        return self


def estimator_specs(prefix: str = "mass_estimator.") -> List[ParamSpec]:
    """ParamSpec list for the estimators (one table entry per parameter).

    The estimator itself is chosen by the caller: ``state_estimator.estimator`` in the graph
    (until session 18 a ``mass_estimator.method`` stood here too, which the graph ignored).

    >>> [s.name for s in estimator_specs()][:2]
    ['mass_estimator.lam', 'mass_estimator.P0_J']
    """
    d = EstimatorConfig()
    p = prefix
    return [
        ParamSpec(p + "lam", d.lam, "RLS forgetting factor lambda (24)", "", 0.0, 1.0, min_exclusive=True),
        ParamSpec(p + "P0_J", d.P0_J, "RLS initial covariance of J_a", "kg^2 m^4", 0.0, 1e6, min_exclusive=True),
        ParamSpec(p + "P0_m", d.P0_m, "RLS initial/reset covariance of m", "kg^2", 0.0, 1e8, min_exclusive=True),
        ParamSpec(p + "P_max", d.P_max, "RLS bound on trace(P) (no windup)", "", 0.0, 1e9, min_exclusive=True),
        ParamSpec(p + "reset_on_window", d.reset_on_window, "RLS: reset the mass covariance at each window start"),
        ParamSpec(p + "m0", d.m0, "initial mass estimate", "kg", 0.0, 1000.0),
        ParamSpec(p + "load_inertia", True, "put the load inertia m r^2 theta'' in the mass regressor (r_I = r)"),
        ParamSpec(p + "lms_mu", d.mu, "LMS step size mu", "1/(N m)^2", 0.0, 1.0, min_exclusive=True),
        ParamSpec(p + "lms_prior_weight", d.lms_prior_weight, "LMS/NLMS: weight the J_a step by P0_J/P0_m (the RLS prior)"),
        ParamSpec(p + "nlms_mu", 0.05, "NLMS normalised step size", "", 0.0, 2.0, min_exclusive=True, max_exclusive=True),
        ParamSpec(p + "sigma_min_sq", d.sigma_min_sq, "excitation threshold on sigma^T sigma", "(N m/kg)^2", 0.0, 1e6),
        ParamSpec(p + "m_max", d.m_max, "physical upper bound of the load mass (reported)", "kg", 0.0, 1000.0, min_exclusive=True),
    ]


def config_from(values: Mapping[str, Any], r: float, J_a0: float, prefix: str = "mass_estimator.", method: Optional[str] = None) -> EstimatorConfig:
    """EstimatorConfig from a resolved section dict and the nominal geometry.

    >>> config_from({"mass_estimator.lam": 0.99}, r=0.2, J_a0=0.05).lam
    0.99
    """
    d = EstimatorConfig()
    v: Dict[str, Any] = {k[len(prefix):]: x for k, x in values.items() if k.startswith(prefix)}
    method = method or "rls"
    mu = v.get("nlms_mu", 0.05) if method == "nlms" else v.get("lms_mu", d.mu)
    return EstimatorConfig(
        r=r, J_a0=J_a0, m0=float(v.get("m0", d.m0)), r_I=r if v.get("load_inertia", True) else 0.0,
        lam=float(v.get("lam", d.lam)), P0_J=float(v.get("P0_J", d.P0_J)), P0_m=float(v.get("P0_m", d.P0_m)),
        P_max=float(v.get("P_max", d.P_max)), reset_on_window=bool(v.get("reset_on_window", d.reset_on_window)),
        mu=float(mu), lms_prior_weight=bool(v.get("lms_prior_weight", d.lms_prior_weight)), sigma_min_sq=float(v.get("sigma_min_sq", d.sigma_min_sq)), m_max=float(v.get("m_max", d.m_max)),
    ).checked()
