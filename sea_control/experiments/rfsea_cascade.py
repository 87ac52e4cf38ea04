"""Poles of the RFSEA cascade (arm PID -> force DOB -> plant), computed, not found by trial.

The issue's warning: the spring behind the actuator gives a lightly damped base
mode (here 5-20 Hz, depending on the load), and a PID on the arm angle that
commands motor force can go unstable through it. This module linearises the
*actual* per-sample loop (:class:`RFSEALoop`: plant substeps, latency FIFO,
Kalman filters, PID, P + DOB force loop) by central differences of one sample
map x_{k+1} = F(x_k) around a static operating point, with the effects that
cannot be linearised switched off (Coulomb friction, quantisation, noise).
The eigenvalues of dF/dx are the closed loop's discrete poles; the loop is
stable iff all lie inside the unit circle.

Examples
--------
>>> r = cascade_poles(m=2.5)
>>> r["stable"], r["n_states"]
(True, 26)
"""
from __future__ import annotations

import copy
import math
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from sea_control.experiments.rfsea_loop import FixedMass, RFSEALoop

_LIN_PLANT = {"effects.motor_friction": False, "effects.screw_friction": False,
              "effects.quantisation": False, "effects.noise": False}


def _slots(loop: RFSEALoop) -> List[Tuple[Any, str, Optional[int]]]:
    """(object, attribute, index) of every state of the loop."""
    s: List[Tuple[Any, str, Optional[int]]] = []
    p = loop.plant
    s += [(p, a, None) for a in ("xs", "vs", "th", "vth")]
    s += [(p, "fifo", i) for i in range(len(p.fifo))]
    est = loop.estimator
    for kf in (est.kf_m, est.kf_s):
        s += [(kf, "x", i) for i in range(3)]
    if getattr(est, "spring_model", "") == "force_plant_hf":
        s += [(est, "hp_x", None), (est, "hp_y", None)]
    f = loop.force
    s.append((f, "F_m_prev", None))
    if f.dob is not None:
        for tf in (f.dob.Q, f.dob.QPinv):
            s += [(tf, a, None) for a in ("x1", "x2", "y1", "y2")]
        s += [(f.dob, "u_hist", i) for i in range(len(f.dob.u_hist))]
    s.append((loop.pid, "i_term", None))
    s.append((loop, "tau_prev", None))
    return s


def get_state(loop: RFSEALoop) -> np.ndarray:
    return np.array([getattr(o, a) if i is None else getattr(o, a)[i] for o, a, i in _slots(loop)], dtype=float)


def set_state(loop: RFSEALoop, x: np.ndarray) -> None:
    for (o, a, i), v in zip(_slots(loop), x):
        if i is None:
            setattr(o, a, float(v))
        else:
            getattr(o, a)[i] = float(v)


def linearize(loop: RFSEALoop, theta_r: float, rel: float = 1e-6) -> np.ndarray:
    """Jacobian dF/dx of one sample of ``loop`` at its current state (central differences)."""
    x0 = get_state(loop)
    scale = np.maximum(np.abs(x0), 1e-3)
    scale[:4] = [1e-5, 1e-4, 1e-4, 1e-3]                       # x_s [m], x_s' [m/s], theta [rad], theta' [rad/s]
    n = x0.size
    A = np.zeros((n, n))
    base = copy.deepcopy(loop)
    for j in range(n):
        cols = []
        for sgn in (1.0, -1.0):
            lp = copy.deepcopy(base)
            x = x0.copy()
            x[j] += sgn * rel * scale[j] * 1e3
            set_state(lp, x)
            lp.step(theta_r, 0.0, False)
            cols.append(get_state(lp))
        A[:, j] = (cols[0] - cols[1]) / (2.0 * rel * scale[j] * 1e3)
    return A


def cascade_poles(params: Optional[Mapping[str, Mapping[str, Any]]] = None, m: float = 0.0, theta0: float = 0.0,
                  m_hat: Optional[float] = None) -> Dict[str, Any]:
    """Closed-loop poles of the cascade at load ``m`` [kg], arm angle ``theta0`` [rad].

    Returns
    -------
    dict
        ``stable`` (all |z| < 1), ``max_abs_z``, ``n_states``, ``z`` (complex poles),
        ``modes``: list of (f_hz, zeta) of the continuous equivalents s = ln(z) / T_s,
        slowest-decaying first.
    """
    params = {k: dict(v) for k, v in (params or {}).items()}
    ps = params.setdefault("plant_sim", {})
    ps.update(_LIN_PLANT)
    ps["load.masses"], ps["load.times"], ps["theta_0"] = [float(m)], [0.0], float(theta0)
    loop = RFSEALoop(params, seed=0, mass_estimator=FixedMass(m if m_hat is None else m_hat))
    for _ in range(3):                                         # prime the filters
        loop.step(theta0, 0.0, False)
    A = linearize(loop, theta0)
    z = np.linalg.eigvals(A)
    T_s = loop.T_s
    modes = []
    for zi in z:
        if abs(zi) < 1e-9:
            continue
        s = np.log(zi) / T_s
        w = abs(s)
        modes.append((w / (2 * math.pi), -s.real / w if w > 0 else 1.0, abs(zi)))
    modes.sort(key=lambda t: -t[2])
    return {"stable": bool(np.max(np.abs(z)) < 1.0), "max_abs_z": float(np.max(np.abs(z))), "n_states": int(A.shape[0]),
            "z": z, "modes": [(round(f, 3), round(zeta, 4)) for f, zeta, _ in modes]}


def open_loop_base_mode(m: float, theta0: float = 0.0) -> Tuple[float, float]:
    """(f_hz, zeta) of the true plant's spring mode with the motor torque held, friction off.

    Linear 2-DOF model at theta0: M = [[M_s + M_r, -M_r f], [-M_r f, J + M_r f^2]],
    C = diag(B_s, B_l f^2) + N_m^2 B_m j j^T, K = diag(K_s, 0), j = [-1, f].
    """
    from sea_sim.rfsea_linkage import RFSEAPlant

    p = RFSEAPlant({"load.masses": [float(m)], "theta_0": float(theta0)})
    g = p.g
    f = p._f(theta0 - g.alpha_0)
    J = g.J_a + m * (p.r_c**2 + 0.5 * p.rho**2)
    j = np.array([-1.0, f])
    M = np.diag([p.M_s, J]) + p.M_r * np.outer(j, j)
    C = np.diag([p.B_s, p.B_l * f * f]) + p.N_m**2 * p.B_m * np.outer(j, j)
    K = np.diag([p.K_s, 0.0])
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])
    ev = [e for e in np.linalg.eigvals(A) if abs(e.imag) > 1e-6 or abs(e) > 1.0]
    e = max(ev, key=lambda x: abs(x))
    return float(abs(e) / (2 * math.pi)), float(-e.real / abs(e))


def format_poles(masses: Tuple[float, ...] = (0.0, 2.5, 5.0, 7.5), thetas: Tuple[float, ...] = (-0.4, 0.0, 0.6)) -> str:
    """Table: least-damped mode above 3 Hz (the base mode) and max |z| per operating point."""
    lines = [f"{'m [kg]':>7s} {'theta0 [rad]':>12s} {'open-loop base mode [Hz], zeta':>31s} {'stable':>7s} {'max|z|':>9s} "
             f"{'least-damped mode >3 Hz':>24s} {'zeta':>7s}"]
    for m in masses:
        for th in thetas:
            r = cascade_poles(m=m, theta0=th)
            base = [(z, f) for f, z in r["modes"] if 3.0 < f < 60.0]
            zb, fb = min(base) if base else (float("nan"), float("nan"))
            fo, zo = open_loop_base_mode(m, th)
            lines.append(f"{m:7.1f} {th:12.2f} {fo:24.2f}, {zo:5.3f} {str(r['stable']):>7s} {r['max_abs_z']:9.5f} "
                         f"{fb:24.2f} {zb:7.3f}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_poles())
