"""Stability of the full discrete OSL loop (plant, latency, DOB, FSF), computed rather than found.

Paper 001 (Harris et al., RA-L 2024), Sec. IV: "By trial and error, the DOB
was found to be stable for f_q <= 10 Hz and zeta = 0.7 ... and f_q <= 5 Hz
and zeta = 1.5". Here the closed-loop poles of the sampled loop are computed:

- plant: the knee motor (1)-(2) with the *true* parameters (and their L_a), ZOH (11)-(12),
  environment held (phi_j = 0; it is position-controlled and exogenous);
- latency: a FIFO of d commands (docs/ARCHITECTURE.md);
- FSF (22) with its optional d-step state predictor
  (:mod:`sea_control.core.fsf`, :mod:`sea_control.core.predictor`);
- DOB (17)-(21), any variant of :mod:`sea_control.core.dob`.

The loop is linear (friction, quantisation, noise and saturation aside), so
one sample is a matrix M acting on the stacked state
``[phi_a, phi_a', (I_a,) FIFO (d), DOB state, predictor buffer]`` (I_a only with an
armature inductance, ``OSLParams.L_a`` > 0). M is obtained by
running *the per-sample components themselves* (FSFController.update,
DisturbanceObserver/DOBFilter.update, the predictor's buffer) on unit
states: the analysed loop is exactly the loop that runs. The loop is stable
iff the spectral radius of M is < 1.

Examples
--------
>>> from sea_control.core.osl_model import OSLParams
>>> from sea_control.core.fsf import FSFController, fsf_table
>>> fsf = FSFController(fsf_table().resolve())
>>> rho = spectral_radius(OSLParams(), 1, fsf, None)
>>> bool(rho < 1.0)
True
"""
from __future__ import annotations

import copy
import math
from typing import Any, Optional, Tuple

import numpy as np

from sea_control.core.dob import DOBFilter, DisturbanceObserver
from sea_control.core.osl_model import OSLParams, knee_motor_ss, zoh
from sea_control.params import ParamError

Array = np.ndarray


class _Meas:
    """Minimal stand-in for an OSLMeasurement (same attribute names)."""

    __slots__ = ("t", "phi_a", "phi_j", "phi_a_dot", "phi_j_dot")

    def __init__(self, phi_a: float, phi_a_dot: float) -> None:
        self.t, self.phi_a, self.phi_a_dot, self.phi_j, self.phi_j_dot = 0.0, phi_a, phi_a_dot, 0.0, 0.0


def knee_zoh(p_true: OSLParams, b_extra: float = 0.0) -> Tuple[Array, Array]:
    """ZOH (11)-(12) of the knee motor x = [phi_a, phi_a'] with V_a input, phi_j = 0.

    ``b_extra`` adds linear (viscous gearbox) damping [N m s/rad] to b. With an
    armature inductance (``p_true.L_a`` > 0) the state is x = [phi_a, phi_a', I_a]
    and L_a I_a' = V_a - R I_a - K_t phi_a' replaces (2).

    >>> A, B = knee_zoh(OSLParams()); A.shape, B.shape
    ((2, 2), (2, 1))
    >>> A, B = knee_zoh(OSLParams(L_a=2.8e-4)); A.shape, B.shape
    ((3, 3), (3, 1))
    """
    A, B = knee_motor_ss(p_true, b_extra)
    return zoh(A, B[:, :1], p_true.T_s)                   # V_a only: tau_f = 0, phi_j = 0


def _dob_filter(dob: Any) -> Optional[DOBFilter]:
    if dob is None:
        return None
    if isinstance(dob, DisturbanceObserver):
        return dob.filter if dob.params["enabled"] else None
    return dob


def loop_matrix(p_true: OSLParams, latency_samples: int, fsf: Any, dob: Any = None, b_extra: float = 0.0,
                dob_in_prediction: bool = False) -> Array:
    """One-sample transition matrix M of the closed loop (no exogenous inputs).

    Parameters
    ----------
    p_true : OSLParams
        True plant parameters (nominal x (1 + mismatch)).
    latency_samples : int
        Plant loop latency d >= 1 (FIFO length).
    fsf : FSFController
        The FSF component (its gains and predictor are used as they run).
    dob : DisturbanceObserver, DOBFilter or None
        None (or a disabled observer): DOB off.
    b_extra : float
        Extra linear damping of the true plant (gearbox viscous friction) [N m s/rad].
    dob_in_prediction : bool
        The FSF predictor records V_cmd (incl. the DOB correction) instead of
        V_des = V_c (as :meth:`sea_control.experiments.osl_loop.OSLLoop.run`).

    Notes
    -----
    The components are probed as deep copies (the predictor's history reset,
    the DOB's saturation removed), so a running loop can be analysed without
    disturbing it, and stale history (e.g. of phi_j) cannot add an affine term.
    """
    d = int(latency_samples)
    Ap, Bp = knee_zoh(p_true, b_extra)
    fsf = copy.deepcopy(fsf)
    filt = copy.deepcopy(_dob_filter(dob))
    nq = filt.order if filt is not None else 0
    if filt is not None:
        filt.v_limit = math.inf                            # the linear loop: no saturation
    pred = getattr(fsf, "predictor", None)
    if pred is not None:
        pred.reset()                                       # phi_j history 0: the loop with the environment held
    nb = pred.d if pred is not None else 0
    nx = Ap.shape[0]                                       # 2, or 3 with the armature current
    n = nx + d + nq + nb
    M = np.zeros((n, n))
    for i in range(n):
        s = np.zeros(n)
        s[i] = 1.0
        x = s[:nx]
        fifo = s[nx:nx + d]
        if filt is not None:
            filt.x = s[nx + d:nx + d + nq].copy()
        if pred is not None:
            pred.buffer.clear()
            pred.buffer.extend(float(v) for v in s[nx + d + nq:])
        V_c = fsf.update(_Meas(float(x[0]), float(x[1])), 0.0, 0.0)
        V_hat = filt.update(float(x[0]), 0.0, V_c) if filt is not None else 0.0
        V_cmd = V_c - V_hat
        if pred is not None and dob_in_prediction:
            pred.replace_last(V_cmd)
        out = np.zeros(n)
        out[:nx] = Ap @ x + Bp[:, 0] * fifo[0]             # applies V_{k-d}
        out[nx:nx + d] = np.r_[fifo[1:], V_cmd]
        if filt is not None:
            out[nx + d:nx + d + nq] = filt.x
        if pred is not None:
            out[nx + d + nq:] = np.fromiter(pred.buffer, float, nb)
        M[:, i] = out
    return M


def spectral_radius(p_true: OSLParams, latency_samples: int, fsf: Any, dob: Any = None, b_extra: float = 0.0) -> float:
    """Largest closed-loop pole magnitude; the loop is stable iff it is < 1."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_matrix(p_true, latency_samples, fsf, dob, b_extra)))))


def dob_spectral_radius(
    p_true: OSLParams, p_nom: OSLParams, latency_samples: int, fsf: Any,
    f_q_hz: float, zeta: float, variant: str, dob_latency: Optional[int] = None, b_extra: float = 0.0,
    q_dc: float = 1.0,
) -> float:
    """Spectral radius of the loop with a DOB (f_q_hz, zeta, variant, q_dc) designed on ``p_nom``."""
    filt = DOBFilter(p_nom, f_q_hz, zeta, variant, latency_samples if dob_latency is None else dob_latency, q_dc=q_dc)
    return spectral_radius(p_true, latency_samples, fsf, filt, b_extra)


def max_stable_cutoff(
    p_true: OSLParams, p_nom: OSLParams, latency_samples: int, fsf: Any, zeta: float, variant: str,
    f_lo: float = 0.5, f_hi: float = 200.0, n_grid: int = 48, tol_hz: float = 0.05,
    dob_latency: Optional[int] = None, b_extra: float = 0.0, q_dc: float = 1.0,
) -> float:
    """Largest f_q [Hz] such that every cutoff in [f_lo, f_q] gives a stable loop.

    Scans a log grid, then bisects the first stable -> unstable crossing to
    ``tol_hz``. Returns 0.0 if f_lo is already unstable, f_hi if nothing on the
    grid is unstable.
    """
    def rho(f: float) -> float:
        return dob_spectral_radius(p_true, p_nom, latency_samples, fsf, f, zeta, variant, dob_latency, b_extra, q_dc)

    grid = np.logspace(np.log10(f_lo), np.log10(f_hi), n_grid)
    if rho(grid[0]) >= 1.0:
        return 0.0
    for a, b in zip(grid[:-1], grid[1:]):
        if rho(b) >= 1.0:
            while b - a > tol_hz:
                m = 0.5 * (a + b)
                a, b = (m, b) if rho(m) < 1.0 else (a, m)
            return float(a)
    return float(f_hi)


def require_stable(p_true: OSLParams, latency_samples: int, fsf: Any, dob: Any, b_extra: float = 0.0, where: str = "dob",
                   latency_name: str = "the plant's latency_samples") -> float:
    """Raise ParamError if the loop is predicted unstable; return the spectral radius otherwise.

    The reason names the DOB setting, the latency it was computed with (``latency_name``: the
    plant's offline; the dob node's own ``latency_samples``, the latency it assumes) and the
    predicted largest pole magnitude.
    """
    rho = spectral_radius(p_true, latency_samples, fsf, dob, b_extra)
    if not rho < 1.0:
        filt = _dob_filter(dob)
        what = (f"f_q_hz = {filt.f_q_hz:g}, zeta = {filt.zeta:g}, variant = {filt.variant}" if filt is not None else "DOB off")
        raise ParamError(
            f"{where}: {what} is predicted unstable with {latency_name} = {latency_samples}: "
            f"largest closed-loop pole magnitude {rho:.4f} >= 1")
    return rho


def require_stable_nominal(fsf_values: Any, dob_values: Any, latency_name: str, where: str = "dob") -> float:
    """:func:`require_stable` on the nominal plant of ``dob_values`` with the latency the DOB assumes
    (``dob_values["latency_samples"]``), the FSF built from ``fsf_values``: the check of a controller
    node, which never knows the true plant (the dob node at every change, fsf_controller against a
    running dob)."""
    from sea_control.core.fsf import FSFController
    from sea_control.core.osl_model import params_from

    return require_stable(params_from(dob_values), int(dob_values["latency_samples"]), FSFController(fsf_values),
                          DisturbanceObserver(dob_values), 0.0, where=where, latency_name=latency_name)
