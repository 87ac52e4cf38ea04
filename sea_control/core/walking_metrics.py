"""Time-domain impedance accuracy of the walking perturbation test, eqs. (34)-(37) (paper 001).

Harris et al. (RA-L 2024), Section III-B: a perturbed and an unperturbed
step are compared sample by sample (same phase of the gait cycle):

    Delta theta_s = theta_{s,p} - theta_{s,u}                       (34)
    Delta tau_s   = K_s Delta theta_s                               (35)
    Delta tau_k   = K_k Delta theta_j + B_k Delta theta_j'          (36)
    eps_tau       = Delta tau_k - Delta tau_s                       (37)

with theta_s = theta_j - theta_a the spring deflection (joint frame).
The paper reports RMS(eps_tau) = 4.17 Nm.

Misprint (36): the text prints ``K_k Delta theta_s + B_k Delta theta_s'``.
The ideal knee impedance (29) maps the joint-angle perturbation to torque;
with Delta theta_s the error (37) would be (K_k - K_s) Delta theta_s
+ B_k Delta theta_s' whatever the controller does. We use Delta theta_j, the perturbation the
environment imposes, consistent with (26): theta_j / tau_s -> 1/(K_k + B_k s).

Array in, dict out; the bag analysis tool uses the same functions.

Examples
--------
>>> t = np.arange(0.0, 1.2, 1e-3)
>>> dth = 0.05 * np.sin(np.pi * t / 1.2) ** 2          # joint perturbation [rad]
>>> th_s_u = np.zeros_like(t); th_s_p = (50.0 * dth) / 191.0   # ideal stiffness only
>>> r = impedance_rmse(t, th_s_p, th_s_u, dth, np.zeros_like(t), K_s=191.0, K_k=50.0, B_k=0.0)
>>> r["impedance_rmse_nm"] < 1e-12
True
"""
from __future__ import annotations

from typing import Dict, Optional

import numpy as np

Array = np.ndarray


def _rms(x: Array) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x**2)))


def impedance_error(
    t: Array,
    theta_s_p: Array,
    theta_s_u: Array,
    theta_j_p: Array,
    theta_j_u: Array,
    K_s: float,
    K_k: float,
    B_k: float,
) -> Dict[str, Array]:
    """Per-sample quantities of (34)-(37).

    Parameters
    ----------
    t : array, s
        Time within the step (both steps sampled at the same phases).
    theta_s_p, theta_s_u : array, rad
        Spring deflection theta_j - theta_a (joint frame), perturbed / unperturbed step.
    theta_j_p, theta_j_u : array, rad
        Joint angle, perturbed / unperturbed step.
    K_s : float, N m/rad
        Spring stiffness.
    K_k, B_k : float, N m/rad and N m s/rad
        Target knee stiffness and damping (29).

    Returns
    -------
    dict of arrays
        ``d_theta_s``, ``d_tau_s`` (35), ``d_tau_k`` (36), ``eps_tau`` (37) [N m].
    """
    t = np.asarray(t, float)
    arrs = [np.asarray(a, float) for a in (theta_s_p, theta_s_u, theta_j_p, theta_j_u)]
    for a in arrs:
        if a.shape != t.shape:
            raise ValueError(f"impedance_error: every signal must have the shape of t {t.shape}, got {a.shape}")
    d_theta_s = arrs[0] - arrs[1]                        # (34)
    d_tau_s = K_s * d_theta_s                            # (35)
    d_theta_j = arrs[2] - arrs[3]
    d_theta_j_dot = np.gradient(d_theta_j, t)
    d_tau_k = K_k * d_theta_j + B_k * d_theta_j_dot      # (36), with Delta theta_j (see module note)
    eps_tau = d_tau_k - d_tau_s                          # (37)
    return {"d_theta_s": d_theta_s, "d_tau_s": d_tau_s, "d_tau_k": d_tau_k, "eps_tau": eps_tau}


def impedance_rmse(
    t: Array,
    theta_s_p: Array,
    theta_s_u: Array,
    theta_j_p: Array,
    theta_j_u: Array,
    K_s: float,
    K_k: float,
    B_k: float,
    window: Optional[Array] = None,
) -> Dict[str, float]:
    """RMS of eps_tau (37) [N m], optionally over a boolean ``window`` of samples.

    Returns ``{"impedance_rmse_nm", "peak_d_tau_k_nm", "peak_d_tau_s_nm"}``.
    """
    e = impedance_error(t, theta_s_p, theta_s_u, theta_j_p, theta_j_u, K_s, K_k, B_k)
    sel = np.ones(np.shape(t), bool) if window is None else np.asarray(window, bool)
    return {
        "impedance_rmse_nm": _rms(e["eps_tau"][sel]),
        "peak_d_tau_k_nm": float(np.max(np.abs(e["d_tau_k"][sel]))),
        "peak_d_tau_s_nm": float(np.max(np.abs(e["d_tau_s"][sel]))),
    }


def tracking_rmse(theta_j: Array, theta_j_ref: Array, tau_s: Array, tau_ref: Array) -> Dict[str, float]:
    """Angle [deg] and torque [N m] tracking RMSE of an (unperturbed) step.

    >>> tracking_rmse(np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3))["torque_tracking_rmse_nm"]
    1.0
    """
    return {
        "angle_tracking_rmse_deg": float(np.degrees(_rms(np.asarray(theta_j) - np.asarray(theta_j_ref)))),
        "torque_tracking_rmse_nm": _rms(np.asarray(tau_s) - np.asarray(tau_ref)),
    }
