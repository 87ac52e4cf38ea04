"""Band-limited least-squares prediction of the environment side for the FSF predictor.

Paper 001's testbed imposes theta_j with the environment motor, so the knee
controller cannot know phi_j over the latency horizon and must extrapolate it.
:class:`~sea_control.core.predictor.StatePredictor`'s polynomial extrapolation
(the cubic Hermite through the last two samples) is exact for cubics but its
error grows as (omega h)^4: with d = 4 (h = 4.5 samples, 10 ms) the sampled
loop is +15.7 % off (26) at 20 Hz (docs/readme/osl_plant_fsf_gait.md).

This module fits, instead, a linear predictor on the last ``window`` samples of
(phi_j, phi_j') that is exact for polynomials up to ``exact_order`` (the DC and
low-frequency behaviour) and, with the remaining taps, best over a band
[0, band_hz] in the metric the compliance sees, with a penalty on the
measurement-noise gain. For every predicted quantity q (the environment's part of
phi_a^ and phi_a'^ through the spring, and phi_j^, phi_j'^ at t_k + h T_s) and a
sinusoid phi_j = e^{j w t}:

    target   T_q(w):  x_a = (j w I - A_c)^-1 (e^{j w h T} I - e^{A_c h T}) E_c,  phi_j = e^{j w h T},  phi_j' = j w e^{j w h T}
    taps     z(w)  =  [e^{-j w n T}, j w e^{-j w n T}]  n = 0 .. window-1
    weight   W(w)  =  | K_s C_d(j w) (N K_t / R) N / D(j w) |,   D = J^ s^2 + (b^ + B1 + B2) s + (K_s + K1 + K2)   (24)

    minimise  mean_w W^2 |z(w) f_q - T_q(w)|^2 + lambda max(W)^2 (sigma_p^2 |f_pos|^2 + sigma_r^2 |f_rate|^2)
    subject to f_q exact for phi_j = tau^k, k = 0 .. exact_order

W is the relative compliance error caused by 1 V of command error per motor
radian of phi_j: a voltage error e_V adds the joint torque (N K_t / R) e_V at the
knee motor, which the FSF loop (24) turns into delta tau_s = -K_s (N K_t/R) e_V / D,
against tau_s = theta_j / C_d (26). The fit therefore spends its accuracy where
the compliance is sensitive: at low frequency, where the FSF stiffness
K1 + K2 + K_s is about 99 K_s. lambda trades the noise gain (measurement noise
sigma_p, sigma_r in the motor frame, the controller's assumption) against the
band error. With window 2 and exact_order 3 the four taps are fixed by the
constraints alone: the result is the cubic Hermite.

Measured (no friction, DOB off, no mismatch, d = 4, window 16, band 25 Hz,
exact_order 3, lambda 0.1): within 0.74 % of (26) in magnitude from 0.5 to 20 Hz,
against +15.7 % at 20 Hz for the Hermite (test/test_fsf.py).

Examples
--------
>>> from sea_control.core.osl_model import OSLParams
>>> from sea_control.core.fsf import design_fsf
>>> p = OSLParams()
>>> M = bandlimited_env_taps(p, design_fsf(50.0, 1.59, p), 4.5, window=2, band_hz=25.0, exact_order=3)
>>> M.shape                                   # 4 outputs x (phi_j, phi_j') of 2 samples
(4, 4)
>>> round(float(M[2, 0] + M[2, 2]), 12)       # phi_j^ is exact for a constant
1.0
"""
from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from scipy.linalg import expm

from sea_control.core.osl_model import OSLParams, knee_ss


def polynomial_response(p: OSLParams, h: float, order: int) -> np.ndarray:
    """(4, order+1): the four predicted quantities at t_k + h T_s for phi_j(t_k + tau) = tau^k.

    Rows: the environment's part of phi_a and phi_a' (through the spring, from
    rest), then phi_j and phi_j'.
    """
    Ac, _, Ec = knee_ss(p)
    hT = h * p.T_s
    n = order + 1
    M = np.zeros((2 + n, 2 + n))                      # [x_a; tau^0 .. tau^order / k!] chain of integrators
    M[:2, :2], M[:2, 2] = Ac, Ec[:, 0]
    for i in range(n - 1):
        M[2 + i, 3 + i] = 1.0
    E = expm(M * hT)[:2, 2:] * np.array([math.factorial(k) for k in range(n)])
    out = np.zeros((4, n))
    out[:2] = E
    for k in range(n):
        out[2, k] = hT**k
        out[3, k] = k * hT ** (k - 1) if k > 0 else 0.0
    return out


def compliance_sensitivity(p: OSLParams, design: Any, w: np.ndarray) -> np.ndarray:
    """W(w): relative error of theta_j/tau_s (26) per volt of command error per motor rad of phi_j."""
    s = 1j * w
    num, den = design.compliance_tf()
    C_d = np.polyval(num, s) / np.polyval(den, s)                                   # (26)
    D = p.J_hat * s**2 + (p.b_hat + design.B1 + design.B2) * s + (p.K_s + design.K1 + design.K2)  # (24) numerator
    return np.abs(p.K_s * C_d * (p.N * p.K_t / p.R) * p.N / D)


def bandlimited_env_taps(p: OSLParams, design: Any, h: float, window: int = 16, band_hz: float = 25.0,
                         exact_order: int = 3, noise_weight: float = 0.1, sigma_phi: float = 1.5e-4,
                         sigma_phi_dot: float = 0.05, n_grid: int = 256, use_rate: bool = True) -> np.ndarray:
    """Taps M (4, 2 window): [x_a env; phi_j^; phi_j'^] = M z, z = [phi_j_k, phi_j'_k, phi_j_{k-1}, ...].

    Parameters
    ----------
    p : OSLParams
        Nominal model.
    design : FSFDesign
        The FSF design whose compliance (26) weighs the fit.
    h : float
        Horizon [samples] (latency + offset).
    window : int
        Samples of history, >= 2.
    band_hz : float
        Upper end of the fitted band [Hz], 0 < band_hz <= Nyquist.
    exact_order : int
        The prediction is exact for polynomial motion up to this order (0-3);
        needs 2 window >= exact_order + 1.
    noise_weight : float
        lambda >= 0, weight of the noise gain against the band error.
    sigma_phi, sigma_phi_dot : float
        Assumed measurement noise of phi_j [rad] and phi_j' [rad/s], motor frame.
    n_grid : int
        Frequencies in the band.
    use_rate : bool
        False: the phi_j' taps are zero and only phi_j positions are used (a
        lagging rate estimate of phi_j' cannot bend the extrapolation; the
        knee's own phi_a' still enters the FSF). Exactness then needs
        window > exact_order.

    Returns
    -------
    ndarray (4, 2 window)
        A copy of a cached fit (a parameter change validates and then builds
        the same predictor, so the fit runs once per setting; about 2 ms).
    """
    return _fit_taps(p, design, float(h), int(window), float(band_hz), int(exact_order), float(noise_weight),
                     float(sigma_phi), float(sigma_phi_dot), int(n_grid), bool(use_rate)).copy()


@functools.lru_cache(maxsize=16)
def _fit_taps(p: OSLParams, design: Any, h: float, window: int, band_hz: float, exact_order: int,
              noise_weight: float, sigma_phi: float, sigma_phi_dot: float, n_grid: int, use_rate: bool) -> np.ndarray:
    """The uncached fit of :func:`bandlimited_env_taps` (arguments normalised, hashable)."""
    m, T, hT = int(window), p.T_s, h * p.T_s
    if m < 2 or (2 if use_rate else 1) * m < exact_order + 1:
        raise ValueError(f"bandlimited_env_taps: window = {window}: expected >= 2 and {'2 ' if use_rate else ''}window > exact_order")
    if not 0.0 < band_hz <= 0.5 / T:
        raise ValueError(f"bandlimited_env_taps: band_hz = {band_hz}: expected 0 < band_hz <= {0.5 / T:g} (Nyquist)")
    w = 2.0 * math.pi * np.linspace(0.0, band_hz, n_grid)
    n = np.arange(m)
    Z = np.zeros((n_grid, 2 * m), complex)
    Z[:, 0::2] = np.exp(-1j * np.outer(w, n * T))                     # phi_j taps
    Z[:, 1::2] = 1j * w[:, None] * Z[:, 0::2]                          # phi_j' taps
    Ac, _, Ec = knee_ss(p)
    Ec = Ec[:, 0]
    eA = expm(Ac * hT)
    Tq = np.zeros((n_grid, 4), complex)
    ejw = np.exp(1j * w * hT)
    lhs = 1j * w[:, None, None] * np.eye(2) - Ac                      # (j w I - A_c), batched over w
    rhs = ejw[:, None] * Ec - (eA @ Ec)[None, :]
    Tq[:, :2] = np.linalg.solve(lhs, rhs[:, :, None])[:, :, 0]
    Tq[:, 2], Tq[:, 3] = ejw, 1j * w * ejw
    W = compliance_sensitivity(p, design, w) / math.sqrt(n_grid)
    A = np.vstack([(Z * W[:, None]).real, (Z * W[:, None]).imag])
    R = math.sqrt(noise_weight) * float(W.max()) * math.sqrt(n_grid) * np.diag(np.tile([sigma_phi, sigma_phi_dot], m))
    A2 = np.vstack([A, R])
    H = A2.T @ A2
    K = exact_order + 1
    C = np.zeros((K, 2 * m))                                            # exactness on tau^k at the past samples
    tau = -n * T
    for k in range(K):
        C[k, 0::2] = tau**k
        C[k, 1::2] = k * tau ** (k - 1) if k > 0 else 0.0
    E = polynomial_response(p, h, exact_order)
    cols = np.arange(2 * m) if use_rate else np.arange(0, 2 * m, 2)     # the taps that are fitted
    H, C, A = H[np.ix_(cols, cols)], C[:, cols], A[:, cols]
    KKT = np.block([[H, C.T], [C, np.zeros((K, K))]])
    out = np.zeros((4, 2 * m))
    for q in range(4):
        b = np.concatenate([(Tq[:, q] * W).real, (Tq[:, q] * W).imag])
        rhs = np.concatenate([A.T @ b, E[q]])
        out[q, cols] = np.linalg.lstsq(KKT, rhs, rcond=None)[0][:len(cols)]
    return out
