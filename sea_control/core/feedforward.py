"""Two-step model-inversion feedforward (paper 001, Sec. II-B.1, eqs. (7)-(16)).

With x = [phi_a, phi_a', phi_j, phi_j'], u = [V_a, V_j] and
y = [tau_s, tau_s', theta_j, theta_j'] = C x (C square, invertible), the ZOH
model (9)-(12) gives

    x_{k+2} = A_k^2 x_k + B_k u_{k+1} + A_k B_k u_k                      (14)
    M_2 = [B_k, A_k B_k]  (4 x 4, full rank)                              (15)
    [u_{k+1}; u_k] = M_2^{-1} (C^{-1} y_{k+2} - A_k^2 C^{-1} y_k)         (16)

i.e. the exact pair of held voltages that brings the nominal testbed from y_k
to y_{k+2}. **Misprint:** (16) prints the lower block of u^ as ``u``; it is
u_k. :meth:`ModelInversionFF.trajectory` chains the pairs (k = 0, 2, 4, ...),
so a reference is met exactly at every second sample ("half the desired
resolution", Sec. II-B.1) and approximately in between.

Only V_a is used. The paper feeds both voltages (Sec. II-B.1: "the two motors,
u_k in R^2"; Fig. 2: V_a^des and V_j^des); our simulated environment motor is
position controlled instead (our choice, sea_sim/osl_env.py: Sec. III-A applies
"perturbations in joint angle ... via the environment actuator"), so V_j is
computed but not sent; it is what a voltage-driven environment motor would need.

Examples
--------
>>> from sea_control.core.osl_model import OSLParams
>>> ff = ModelInversionFF(OSLParams())
>>> u_k, u_k1 = ff.voltages([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0])
>>> [float(abs(v)) for v in (*u_k, *u_k1)]
[0.0, 0.0, 0.0, 0.0]
"""
from __future__ import annotations

from typing import Any, Dict, Mapping, Sequence, Tuple

import numpy as np

from sea_control.core.osl_model import OSLParams, testbed_ss, zoh


class ModelInversionFF:
    """Exact two-step inversion of the nominal ZOH testbed model, (13)-(16).

    Parameters
    ----------
    p : OSLParams
        Nominal model (both motors identical, as the paper's mirrored testbed).

    Attributes
    ----------
    A_k, B_k, C : ndarray
        Discrete model (11)-(12) and output matrix of (7).
    """

    def __init__(self, p: OSLParams) -> None:
        self.p = p
        A, B, C = testbed_ss(p)
        self.A_k, self.B_k = zoh(A, B, p.T_s)
        self.C = C
        M2 = np.hstack([self.B_k, self.A_k @ self.B_k])          # (15)
        if np.linalg.matrix_rank(M2) < 4:
            raise ValueError("ModelInversionFF: M_2 = [B_k, A_k B_k] is rank deficient: the model is not 2-step controllable")
        self._M2inv = np.linalg.inv(M2)
        self._Cinv = np.linalg.inv(C)
        self._Ak2Cinv = self.A_k @ self.A_k @ self._Cinv

    def state(self, y: Sequence[float]) -> np.ndarray:
        """x = C^{-1} y: motor-frame state of an output [tau_s, tau_s', theta_j, theta_j']."""
        return self._Cinv @ np.asarray(y, dtype=float)

    def voltages(self, y_k: Sequence[float], y_k2: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        """(u_k, u_{k+1}) [V] bringing the nominal model from y_k to y_{k+2}, eq. (16).

        Each u is [V_a, V_j]; y = [tau_s (N m), tau_s' (N m/s), theta_j (rad), theta_j' (rad/s)].
        """
        u = self._M2inv @ (self._Cinv @ np.asarray(y_k2, dtype=float) - self._Ak2Cinv @ np.asarray(y_k, dtype=float))
        return u[2:], u[:2]

    def trajectory(self, tau_s: Sequence[float], tau_s_dot: Sequence[float], theta_j: Sequence[float],
                   theta_j_dot: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        """Feedforward voltage sequences for a reference sampled at t_k = k T_s.

        Parameters
        ----------
        tau_s, tau_s_dot, theta_j, theta_j_dot : sequences of length n >= 3
            Reference spring torque [N m], its rate [N m/s], joint angle [rad]
            and rate [rad/s] at t_0 .. t_{n-1}.

        Returns
        -------
        V_a, V_j : ndarray (n,)
            V[k] is to be *held over [t_k, t_{k+1})*; with a loop latency of d
            samples issue V[k + d] at sample k. Chained pairs from (16), starting
            at y_0 (the plant must start in the state C^{-1} y_0); after the last
            whole pair the command is held: the last sample repeats the one before it
            when n is odd, the last two do when n is even (y_{n-1} is then not met
            exactly; pad the reference by a few samples).
        """
        Y = np.column_stack([np.asarray(a, dtype=float) for a in (tau_s, tau_s_dot, theta_j, theta_j_dot)])
        n = Y.shape[0]
        if n < 3 or not np.all(np.isfinite(Y)):
            raise ValueError(f"ModelInversionFF.trajectory: expected >= 3 finite samples per signal, got {n}")
        X = Y @ self._Cinv.T                                        # x_k = C^{-1} y_k
        k = np.arange(0, n - 2, 2)
        U = (X[k + 2] - X[k] @ (self.A_k @ self.A_k).T) @ self._M2inv.T   # rows [u_{k+1}; u_k]
        V = np.zeros((n, 2))
        V[k] = U[:, 2:]
        V[k + 1] = U[:, :2]
        last = int(k[-1]) + 2
        V[last:] = V[last - 1]
        return V[:, 0].copy(), V[:, 1].copy()

    def simulate(self, x0: Sequence[float], V_a: Sequence[float], V_j: Sequence[float]) -> np.ndarray:
        """Outputs y_k (n x 4) of the nominal ZOH model (9)-(10) driven by (V_a, V_j) from x0."""
        x = np.asarray(x0, dtype=float)
        out = np.zeros((len(V_a), 4))
        for i, u in enumerate(zip(V_a, V_j)):
            out[i] = self.C @ x
            x = self.A_k @ x + self.B_k @ np.asarray(u)
        return out

    def track(self, ref: Mapping[str, Sequence[float]]) -> Dict[str, Any]:
        """Feedforward alone on the nominal model: the voltages of :meth:`trajectory` for a gait
        reference, simulated from its first sample.

        Parameters
        ----------
        ref : mapping
            ``tau_k`` [N m], ``tau_k_dot`` [N m/s], ``theta_j`` [rad], ``theta_j_dot`` [rad/s] per
            sample (e.g. :meth:`sea_control.core.gait.GaitTrajectory.sample`).

        Returns
        -------
        dict
            ``V_a``, ``V_j`` [V], ``y0`` (the first output), ``Y`` (n x 4 outputs),
            ``tau_rmse_nm`` and ``angle_rmse_deg`` (tau_s and theta_j against ``ref``).
        """
        V_a, V_j = self.trajectory(ref["tau_k"], ref["tau_k_dot"], ref["theta_j"], ref["theta_j_dot"])
        y0 = [float(ref[k][0]) for k in ("tau_k", "tau_k_dot", "theta_j", "theta_j_dot")]
        Y = self.simulate(self.state(y0), V_a, V_j)
        return {"V_a": V_a, "V_j": V_j, "y0": y0, "Y": Y,
                "tau_rmse_nm": float(np.sqrt(np.mean((Y[:, 0] - np.asarray(ref["tau_k"])) ** 2))),
                "angle_rmse_deg": float(np.degrees(np.sqrt(np.mean((Y[:, 2] - np.asarray(ref["theta_j"])) ** 2))))}
