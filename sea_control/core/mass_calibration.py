"""Helpers around the load-mass estimators (paper 000): reference-load calibration, LMS step.

Kim & Lee (IEEE Access 2019), eq. (33) (the reference mass m_ref) and Fig. 9
(the LMS convergence the baseline is matched to). Used by
:mod:`sea_control.core.mass_estimation` (re-exported there) and the
``rfsea_mass_estimation`` experiment.
"""
from __future__ import annotations

import math

from sea_control.params import ParamError

G: float = 9.81  #: gravitational acceleration [m/s^2]


def lms_mu_for_time_constant(tau_s: float, r: float, T_s: float, g: float = G) -> float:
    """LMS step giving a mass-error time constant ``tau_s`` at theta = 0 [1/(N m)^2].

    The mass error decays as (1 - mu (g r)^2)^k, i.e. with time constant
    T_s / (mu (g r)^2). The paper's Fig. 9 LMS error falls from 57.77 % (1.5 s)
    to 17.18 % (2.0 s): tau = 0.5 / ln(57.77/17.18) = 0.41 s ("paper-like").

    >>> round(lms_mu_for_time_constant(0.41, 0.2, 1e-3) * 1e4, 3)
    6.336
    """
    if tau_s <= 0.0 or r <= 0.0 or T_s <= 0.0:
        raise ParamError(f"lms_mu_for_time_constant: tau_s = {tau_s}, r = {r}, T_s = {T_s}: expected all > 0")
    return T_s / (tau_s * (g * r) ** 2)


def calibrate_tau_scale(m_ref_kg: float, m_hat_raw_kg: float) -> float:
    """Torque-chain scale from a known reference load: tau_scale = m_ref / m_hat_raw.

    A relative error in the torque chain (spring rate K_s, lever f(phi), radius
    r) scales every estimate by the same factor, whatever the estimator. With
    a known reference mass on the arm, the factor is measured once and
    multiplies tau_L afterwards (a calibration of our own: the paper has none;
    the m_ref of (33) is the load the impedance is set up for, not a
    calibration mass).

    Raises
    ------
    ParamError
        If the reference mass is not positive or the raw estimate is not
        within a factor of 2 of it (no calibration from a failed run).

    >>> round(calibrate_tau_scale(5.0, 5.1), 4)
    0.9804
    """
    if not (m_ref_kg > 0.0 and math.isfinite(m_ref_kg)):
        raise ParamError(f"calibration: reference mass {m_ref_kg!r} kg: expected a known mass > 0 kg")
    if not (math.isfinite(m_hat_raw_kg) and 0.5 * m_ref_kg <= m_hat_raw_kg <= 2.0 * m_ref_kg):
        raise ParamError(f"calibration: raw estimate {m_hat_raw_kg!r} kg is not within a factor 2 of the reference {m_ref_kg} kg: calibration run failed")
    return m_ref_kg / m_hat_raw_kg
