"""Load-mass estimation for the RFSEA linkage arm: RLS (24)-(30), LMS/NLMS baselines.

Kim & Lee, "Implementation of Mass-Independent Impedance Control for RFSEA
Using a Linkage Arm", IEEE Access 7 (2019), Section III-B, eqs. (18), (23)-(30).

Linear-in-parameters arm model (18), written as a regression (25)-(26):

    tau_L = J_a theta'' - m g r cos(theta)                              (18)
          = sigma^T Theta,   sigma = [theta'', -g r cos(theta)]^T,       (26)
                              Theta = [J_a, m]^T

With ``r_I > 0`` the load's own inertia ``m r_I^2`` (a point mass at radius
``r_I``, which (18) leaves out) is moved into the mass regressor,
``sigma_m = r_I^2 theta'' - g r cos(theta)``. J_a then is the arm alone and
does not change with the load, so it can keep its information from one
estimation window to the next (see the reset policy below).

RLS, (28)-(30), with forgetting factor lambda in (0, 1]:

    K_k     = P_{k-1} sigma_k / (lambda + sigma_k^T P_{k-1} sigma_k)     (29)
    Theta_k = Theta_{k-1} + K_k (tau_L,k - sigma_k^T Theta_{k-1})       (28)
    P_k     = (P_{k-1} - K_k sigma_k^T P_{k-1}) / lambda                 (30)

(29) is the paper's form multiplied through by lambda.

Policies (the "window trap" and windup)
---------------------------------------
- *Gating*: estimation only runs while ``active`` (the +-0.3 s windows around
  the lowest points, :mod:`sea_control.core.gating`). Outside, nothing changes:
  no forgetting, so P cannot grow while there is no data.
- *Reset at the window start* (``reset_on_window=True``): on every rising edge
  of ``active`` the mass part of P is reset to ``P0_m`` and its cross-covariance
  zeroed; the J_a part is kept. In a 0.6 s window theta'' and cos(theta) are
  nearly collinear; with lambda near 1 and no reset the old load's data keep
  most of their weight (the window trap). The load only changes between
  windows, so the window's own data are the relevant ones; with the reset,
  lambda = 1 inside the window gives the least-squares fit of that window with
  the previous estimate as a weak prior.
- *J_a prior*: J_a cannot be separated from m inside one window and is only
  weakly excited elsewhere; left free it drifts and moves the mass estimate by
  a few percent from run to run. ``P0_J`` (default 1e-6 kg^2 m^4, one standard
  deviation 1e-3 kg m^2, about 5 % of the arm's nominal 0.02 kg m^2) keeps it
  near the nominal value, so the remaining error is a pure torque-chain scale.
- *Covariance bound*: trace(P) is kept <= ``P_max`` by scaling P down (only
  when forgetting with lambda < 1 and weak excitation would grow it).
- *Excitation check*: a sample with ``sigma^T sigma < sigma_min_sq`` or a
  non-finite input is skipped and counted (``n_skipped``), never propagated.
- *Calibration*: ``tau_scale`` multiplies the measured torque, see
  :func:`calibrate_tau_scale` (a torque-chain scale from a known reference load).

The configuration (:class:`EstimatorConfig`, its parameter specs
:func:`estimator_specs` and :func:`config_from`) is in
:mod:`sea_control.core.mass_estimator_config`, the calibration helpers in
:mod:`sea_control.core.mass_calibration`; both are re-exported here.

Examples
--------
>>> import numpy as np
>>> est = RLSMassEstimator(r=0.2, r_I=0.2, J_a0=0.06)
>>> t = np.arange(0.0, 0.6, 1e-3)
>>> th = 0.3 * np.sin(2 * np.pi * t); thdd = -(2 * np.pi) ** 2 * th
>>> tau = 0.06 * thdd + 5.0 * (0.04 * thdd - 9.81 * 0.2 * np.cos(th))
>>> for a, b, c in zip(th, thdd, tau):
...     m_hat = est.update(a, b, c, True)
>>> round(m_hat, 3)
5.0
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, List, Mapping, Optional

from sea_control.core.mass_calibration import calibrate_tau_scale, lms_mu_for_time_constant  # noqa: F401 (re-exported)
from sea_control.core.mass_estimator_config import G, EstimatorConfig, config_from, estimator_specs  # noqa: F401 (re-exported)
from sea_control.params import ParamError


def regressor(theta: float, theta_ddot: float, r: float, r_I: float = 0.0, g: float = G) -> tuple:
    """Regressor sigma of (26), optionally with the load inertia in the mass column.

    Parameters
    ----------
    theta : float
        Arm angle theta [rad] (0 = horizontal, as in (17)).
    theta_ddot : float
        Arm angular acceleration [rad/s^2].
    r : float
        Load radius r of (17) [m].
    r_I : float
        Radius of the load's point inertia m r_I^2 [m]; 0 reproduces (26).
    g : float
        Gravity [m/s^2].

    Returns
    -------
    (sigma_J, sigma_m) : tuple of float
        [rad/s^2, N m/kg].

    >>> [round(v, 6) for v in regressor(0.0, 1.0, 0.2)]
    [1.0, -1.962]
    """
    return theta_ddot, r_I * r_I * theta_ddot - g * r * math.cos(theta)


class _Base:
    """Common state handling: gating edges, excitation check, skip counting."""

    def __init__(self, cfg: Optional[EstimatorConfig] = None, **kw: Any) -> None:
        self.cfg = self._checked(replace(cfg or EstimatorConfig(), **kw))
        self._pending: Optional[EstimatorConfig] = None
        self.reset()

    def _checked(self, cfg: EstimatorConfig) -> EstimatorConfig:
        """``cfg`` validated for this estimator (ParamError with the reason otherwise)."""
        return cfg.checked()

    def reset(self) -> None:
        """Restore the initial estimate (and covariance)."""
        self.J_a_hat: float = self.cfg.J_a0
        self.m_hat: float = self.cfg.m0
        self.was_active: bool = False
        self._window_start: bool = False   # a window began and none of its samples was used yet
        self.n_updates: int = 0
        self.n_skipped: int = 0

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate ``changes`` (EstimatorConfig field names) now, apply at the next update.

        Raises
        ------
        ParamError
            Unknown name or invalid value; nothing is changed.
        """
        unknown = [k for k in changes if k not in EstimatorConfig.__dataclass_fields__]
        if unknown:
            raise ParamError(f"mass estimator: unknown parameter(s) {unknown}: expected one of {list(EstimatorConfig.__dataclass_fields__)}")
        self._pending = self._checked(replace(self._pending or self.cfg, **changes))

    @property
    def out_of_range(self) -> bool:
        """True if the estimate is outside [0, m_max] kg (reported, not clipped)."""
        return not (0.0 <= self.m_hat <= self.cfg.m_max)

    def _prepare(self, theta: float, theta_ddot: float, tau_L: float, active: bool) -> Optional[tuple]:
        if self._pending is not None:
            self.cfg, self._pending = self._pending, None
        if active and not self.was_active:
            self._window_start = True    # kept until a sample is used: a skipped first sample must not
        self.was_active = bool(active)   # cancel the window's covariance reset
        if not active:
            return None
        if not (math.isfinite(theta) and math.isfinite(theta_ddot) and math.isfinite(tau_L)):
            self.n_skipped += 1
            return None
        c = self.cfg
        s_J, s_m = regressor(theta, theta_ddot, c.r, c.r_I, c.g)
        if s_J * s_J + s_m * s_m < c.sigma_min_sq:
            self.n_skipped += 1
            return None
        self.n_updates += 1
        rising, self._window_start = self._window_start, False
        return rising, float(s_J), float(s_m), float(c.tau_scale * tau_L)


class RLSMassEstimator(_Base):
    """Recursive least squares (24)-(30) for Theta = [J_a, m].

    Hook interface: ``update(theta, theta_ddot, tau_L, active) -> m_hat`` [kg].
    Construct with an :class:`EstimatorConfig` and/or its fields as keywords.

    >>> est = RLSMassEstimator(lam=0.98, P0_m=10.0, P_max=20.0)
    >>> for _ in range(10000):                    # constant input: J_a unexcited, P bounded
    ...     _ = est.update(0.0, 0.0, 0.0, True)
    >>> est.m_hat, est.P00 + est.P11 <= 20.0 + 1e-9
    (0.0, True)
    >>> _ = est.update(math.pi / 2, 0.0, 0.0, True)   # sigma = 0: skipped, counted
    >>> est.n_skipped
    1
    """

    def reset(self) -> None:
        super().reset()
        c = self.cfg
        self.P00, self.P01, self.P11 = c.P0_J, 0.0, c.P0_m  # P (30), symmetric 2x2

    def update(self, theta: float, theta_ddot: float, tau_L: float, active: bool) -> float:
        """One sample; returns m_hat [kg].

        Parameters
        ----------
        theta : float  arm angle [rad]
        theta_ddot : float  arm acceleration [rad/s^2] (Kalman estimate)
        tau_L : float  measured arm torque tau_L = f(phi) F_l (14) [N m]
        active : bool  gate: True inside an estimation window
        """
        prep = self._prepare(theta, theta_ddot, tau_L, active)
        if prep is None:
            return self.m_hat
        rising, s0, s1, tau = prep
        c = self.cfg
        if rising and c.reset_on_window:
            self.P01, self.P11 = 0.0, c.P0_m                   # forget the old load, keep J_a
        lam = c.lam
        Ps0 = self.P00 * s0 + self.P01 * s1                    # P_{k-1} sigma_k
        Ps1 = self.P01 * s0 + self.P11 * s1
        den = lam + s0 * Ps0 + s1 * Ps1                        # lambda + sigma^T P sigma  (29)
        K0, K1 = Ps0 / den, Ps1 / den                          # K_k  (29)
        e = tau - (s0 * self.J_a_hat + s1 * self.m_hat)        # e_k  (25)
        self.J_a_hat += K0 * e                                 # Theta_k  (28)
        self.m_hat += K1 * e
        self.P00 = (self.P00 - K0 * Ps0) / lam                 # P_k  (30)
        self.P01 = (self.P01 - K0 * Ps1) / lam
        self.P11 = (self.P11 - K1 * Ps1) / lam
        tr = self.P00 + self.P11
        if tr > c.P_max:                                       # covariance bound: no windup
            f = c.P_max / tr
            self.P00, self.P01, self.P11 = self.P00 * f, self.P01 * f, self.P11 * f
        return self.m_hat

    @property
    def P(self) -> List[List[float]]:
        """Covariance (inverse correlation matrix) P_k of (30)."""
        return [[self.P00, self.P01], [self.P01, self.P11]]


class LMSMassEstimator(_Base):
    """LMS baseline, Theta += mu sigma e; ``normalized=True`` gives NLMS.

    LMS: Theta_k = Theta_{k-1} + mu sigma_k e_k.
    NLMS: Theta_k = Theta_{k-1} + mu sigma_k e_k / (eps + sigma_k^T sigma_k), 0 < mu < 2.
    Same hook interface as :class:`RLSMassEstimator`; no covariance, so nothing to reset
    at window starts. A plain-LMS sample with mu sigma^T sigma >= 2 would make the
    update diverge; it is skipped and counted in ``n_skipped``.

    >>> est = LMSMassEstimator(mu=0.5, normalized=True)
    >>> for _ in range(200):
    ...     _ = est.update(0.0, 0.0, -9.81 * 0.2 * 2.0, True)   # static 2 kg
    >>> round(est.m_hat, 3)
    2.0
    """

    def __init__(self, cfg: Optional[EstimatorConfig] = None, normalized: bool = False, **kw: Any) -> None:
        self.normalized = bool(normalized)
        super().__init__(cfg, **kw)

    def _checked(self, cfg: EstimatorConfig) -> EstimatorConfig:
        cfg = cfg.checked()
        if self.normalized and not (0.0 < cfg.mu < 2.0):
            raise ParamError(f"NLMS: mu = {cfg.mu!r} is out of range: expected 0 < mu < 2 (normalised step)")
        return cfg

    def update(self, theta: float, theta_ddot: float, tau_L: float, active: bool) -> float:
        """One sample; returns m_hat [kg]. Arguments as :meth:`RLSMassEstimator.update`."""
        prep = self._prepare(theta, theta_ddot, tau_L, active)
        if prep is None:
            return self.m_hat
        _, s0, s1, tau = prep
        c = self.cfg
        e = tau - (s0 * self.J_a_hat + s1 * self.m_hat)        # e_k (25)
        w_J = c.P0_J / c.P0_m if c.lms_prior_weight else 1.0   # D = diag(w_J, 1): RLS prior weighting
        ss = w_J * s0 * s0 + s1 * s1                           # sigma^T D sigma
        if not self.normalized and c.mu * ss >= 2.0:          # LMS step unstable for this sample
            self.n_skipped += 1                                # (mu sigma^T sigma >= 2): skip, count
            self.n_updates -= 1
            return self.m_hat
        step = c.mu / (c.eps + ss) if self.normalized else c.mu
        self.J_a_hat += step * w_J * s0 * e
        self.m_hat += step * s1 * e
        return self.m_hat


def make_estimator(method: str, cfg: EstimatorConfig) -> _Base:
    """``"rls"``, ``"lms"`` or ``"nlms"`` estimator from one config.

    >>> type(make_estimator("nlms", EstimatorConfig(mu=0.1))).__name__
    'LMSMassEstimator'
    """
    if method == "rls":
        return RLSMassEstimator(cfg)
    if method in ("lms", "nlms"):
        return LMSMassEstimator(cfg, normalized=(method == "nlms"))
    raise ParamError(f"mass estimator method {method!r}: expected one of rls, lms, nlms")
