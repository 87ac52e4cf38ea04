"""Latency-compensating state predictor for the FSF (a discrete Smith-predictor form).

Paper 001's FSF (22) is designed in continuous time and, in the paper, fed
back as "delayed feedback" (Sec. II-C.2; it states no latency, we read it as
one sample). With a loop latency
of ``d`` samples (docs/ARCHITECTURE.md: V_k is applied over
[t_{k+d}, t_{k+d+1})) the measured state is d samples old when its command
lands, and the held command adds half a sample more. The sampled closed loop
then departs from (24)/(26) by -20 % at 20 Hz already with d = 1, and the
loop goes unstable at d = 6 (see :func:`sea_control.core.fsf.discrete_loop_poles`).

This predictor rolls the nominal ZOH model (7), (11)-(12) of the knee motor
forward to the *middle* of the interval over which the command will be held,

    h = d + offset_samples            (offset 0.5: the centre of [t_{k+d}, t_{k+d+1}))
    x^(t_k + h T_s) = e^{A h T_s} x_k + sum_i Phi_i V_{k-d+i} + w V_k + Env(phi_j history),

with x = [phi_a, phi_a', phi_j, phi_j'] (motor frame). The commands in flight
are the buffered ones; the part of the horizon past t_{k+d} is covered by the
command being computed, V_k, which enters affinely (``x^ = x0 + w V_k``; the FSF
solves for V_k). The environment side is position-controlled and its future
unknown to the knee controller, so phi_j is extrapolated by a polynomial in
time: order 1 (constant velocity), 2 (acceleration from the last two rates) or
3 (the cubic Hermite through the last two samples of phi_j and phi_j'). Its
effect on phi_a through the spring is integrated exactly. Or, with
``env_model = "bandlimited"``, by the linear predictor of
:mod:`sea_control.core.env_fit`: exact for polynomials up to ``env_order``
and fitted, with its other taps, over [0, env_band_hz] in the compliance's own
error metric (d = 4: within 0.74 % of (26) up to 20 Hz; the Hermite +15.7 %).

With d = 1, offset 0.5 and order 3 the sampled loop matches (26) within 0.2 %
up to 20 Hz (see docs/readme/osl_plant_fsf_gait.md).

Examples
--------
>>> from sea_control.core.osl_model import OSLParams
>>> pr = StatePredictor(OSLParams(), latency_samples=3)
>>> x0 = pr.predict([0.0, 10.0, 0.0, 0.0])     # no commands in flight: free motion
>>> bool(0.0 < x0[0] < 3.5 * OSLParams().T_s * 10.0), bool(pr.w[1] > 0)
(True, True)
>>> pr.push(1.0); len(pr.buffer)
3
"""
from __future__ import annotations

import math
from collections import deque
from typing import Any, Sequence

import numpy as np
from scipy.linalg import expm

from sea_control.core.env_fit import bandlimited_env_taps, polynomial_response
from sea_control.core.osl_model import OSLParams, knee_ss, zoh


class StatePredictor:
    """Predicts the FSF state at the centre of the hold interval of the command being computed.

    Parameters
    ----------
    p : OSLParams
        Nominal model (never the true plant).
    latency_samples : int
        Loop latency d >= 1 the controller is designed for.
    offset_samples : float
        Horizon beyond d, 0 <= offset < 1 [samples]; 0.5 = centre of the hold interval.
    env_order : {1, 2, 3}
        Polynomial order of the phi_j extrapolation.
    env_window : int
        Number of samples (this one and window - 1 past ones) the order-2/3
        extrapolation is fitted to, >= 2. Longer windows amplify noise less and
        follow fast motion less well.
    env_filter_hz : float
        Cutoff of a first-order low-pass on the acceleration/jerk coefficients
        of the extrapolation [Hz]; 0 = unfiltered. Trades high-frequency
        accuracy for less noise amplification at long horizons. Polynomial model only.
    env_model : {"polynomial", "bandlimited"}
        phi_j extrapolation: the polynomial above, or the band-limited
        least-squares predictor of :func:`~sea_control.core.env_fit.bandlimited_env_taps`
        (needs ``design``; ``env_order`` is then the polynomial order it is exact for).
    design : FSFDesign, optional
        The FSF design that weighs the band-limited fit.
    env_band_hz, env_noise_weight, env_sigma_phi, env_sigma_phi_dot : float
        Band [Hz], noise weight lambda, and assumed noise of phi_j [rad] and
        phi_j' [rad/s] of the band-limited fit.
    env_use_rate : bool
        Band-limited fit only: False uses phi_j positions alone (a lagging
        driver rate estimate of phi_j' then cannot bend the extrapolation).

    Attributes
    ----------
    h : float
        Horizon d + offset [samples].
    w : ndarray (4,)
        Sensitivity of the prediction to the command being computed, x^ = x0 + w V_k.
    """

    def __init__(self, p: OSLParams, latency_samples: int, offset_samples: float = 0.5, env_order: int = 3,
                 env_filter_hz: float = 0.0, env_window: int = 2, env_model: str = "polynomial",
                 design: Any = None, env_band_hz: float = 25.0, env_noise_weight: float = 0.1,
                 env_sigma_phi: float = 1.5e-4, env_sigma_phi_dot: float = 0.05, env_use_rate: bool = True) -> None:
        d = int(latency_samples)
        if d < 1 or d != latency_samples:
            raise ValueError(f"StatePredictor: latency_samples = {latency_samples}: expected an integer >= 1")
        if not 0.0 <= offset_samples < 1.0:
            raise ValueError(f"StatePredictor: offset_samples = {offset_samples}: expected 0 <= offset < 1")
        if env_order not in (1, 2, 3):
            raise ValueError(f"StatePredictor: env_order = {env_order}: expected 1, 2 or 3")
        if env_model not in ("polynomial", "bandlimited") or (env_model == "bandlimited" and design is None):
            raise ValueError(f"StatePredictor: env_model = {env_model!r}: expected 'polynomial', or 'bandlimited' with a design")
        if not (math.isfinite(env_filter_hz) and env_filter_hz >= 0.0):
            raise ValueError(f"StatePredictor: env_filter_hz = {env_filter_hz}: expected a number >= 0")
        self.d, self.order, self.T = d, int(env_order), p.T_s
        self._a_f = math.exp(-2.0 * math.pi * env_filter_hz * p.T_s) if env_filter_hz > 0 else 0.0
        if int(env_window) != env_window or env_window < 2:
            raise ValueError(f"StatePredictor: env_window = {env_window}: expected an integer >= 2")
        self.window = int(env_window)
        self._L = self._fit_matrix()
        self.h = d + float(offset_samples)
        T, hT = p.T_s, self.h * p.T_s
        Ac, Bc, _ = knee_ss(p)
        self._Ah = expm(Ac * hT)
        # inputs: V_{k-d+i} held over [t_{k+i}, t_{k+i+1}) for i = 0..d-1, then V_k over [t_{k+d}, t_k + h T)
        self._W = np.zeros((2, d))
        _, Bi = zoh(Ac, Bc, T)
        for i in range(d):
            self._W[:, i] = (expm(Ac * (hT - (i + 1) * T)) @ Bi)[:, 0]
        rest = hT - d * T
        self._w = zoh(Ac, Bc, rest)[1][:, 0] if rest > 0 else np.zeros(2)
        # phi_j(t_k + tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 -> [x_a env; phi_j^; phi_j'^] = P c
        self._P = polynomial_response(p, self.h, 3)
        self.w = np.array([self._w[0], self._w[1], 0.0, 0.0])
        self._M = (bandlimited_env_taps(p, design, self.h, self.window, env_band_hz, self.order, env_noise_weight,
                                        env_sigma_phi, env_sigma_phi_dot, use_rate=env_use_rate)
                   if env_model == "bandlimited" else None)
        self.reset()

    def reset(self) -> None:
        """Empty pipeline (d commands of 0 V, as the plant's FIFO starts) and no phi_j history."""
        self.buffer: deque = deque([0.0] * self.d, maxlen=self.d)
        self._hist: deque = deque(maxlen=self.window - 1)
        self._c23 = (0.0, 0.0)
        self._pairs: deque = deque(maxlen=self.window)                  # band-limited: (phi_j, phi_j'), newest first

    def env_history(self) -> list:
        """The (phi_j, phi_j') samples seen so far, newest first (to carry over to a rebuilt predictor)."""
        return list(self._pairs if self._M is not None else self._hist)

    def seed_env_history(self, pairs: Sequence) -> None:
        """Start from ``pairs`` (newest first, e.g. another predictor's :meth:`env_history`)."""
        hist = self._pairs if self._M is not None else self._hist
        hist.clear()
        hist.extend((float(a), float(b)) for a, b in list(pairs)[:hist.maxlen])

    def env_coefficients(self, phi_j: float, phi_j_dot: float) -> np.ndarray:
        """[c0..c3] of the phi_j extrapolation from this and past samples (updates the history).

        c0 = phi_j, c1 = phi_j' (this sample). Order 2: c2 from the least-squares
        slope of phi_j' over the window. Order 3: (c2, c3) by least squares on the
        window's positions and rates (the cubic Hermite through the last two
        samples when env_window = 2).
        """
        c = np.array([phi_j, phi_j_dot, 0.0, 0.0])
        hist = self._hist
        if self.order >= 2 and len(hist) == self.window - 1:
            r = np.empty(2 * len(hist))
            for i, (pj, pv) in enumerate(hist):         # i = 0 is t_{k-1}
                r[2 * i] = pj - phi_j + phi_j_dot * (i + 1) * self.T
                r[2 * i + 1] = pv - phi_j_dot
            c[2:] = self._L @ r
            if self._a_f > 0.0:                           # first-order low-pass on c2, c3
                a = self._a_f
                c[2] = a * self._c23[0] + (1.0 - a) * c[2]
                c[3] = a * self._c23[1] + (1.0 - a) * c[3]
            self._c23 = (float(c[2]), float(c[3]))
        hist.appendleft((float(phi_j), float(phi_j_dot)))
        return c

    def _fit_matrix(self) -> np.ndarray:
        """L with [c2, c3] = L r, r = residuals of the past window (rows: position, rate per past sample)."""
        T, m = self.T, self.window
        rows, w = [], []
        for i in range(1, m):
            tau = -i * T
            rows.append([tau**2, tau**3]); w.append(1.0 / T**2)          # position: c2 tau^2 + c3 tau^3
            rows.append([2 * tau, 3 * tau**2]); w.append(1.0 / T)         # rate: 2 c2 tau + 3 c3 tau^2
        A = np.array(rows) * np.array(w)[:, None]
        if self.order == 2:                                               # rates only, c3 = 0
            A2 = A[1::2, :1]
            L = np.zeros((2, A.shape[0]))
            L[0, 1::2] = (np.linalg.pinv(A2) * np.array(w[1::2]))[0]
            return L
        return np.linalg.pinv(A) * np.array(w)

    def predict(self, x: Sequence[float]) -> np.ndarray:
        """x0 with x^ = x0 + w V_k, from x_k = [phi_a, phi_a', phi_j, phi_j'] (call once per sample)."""
        env = (self._env_bandlimited(x[2], x[3]) if self._M is not None
               else self._P @ self.env_coefficients(x[2], x[3]))            # [x_a env; phi_j^; phi_j'^]
        xa = self._Ah @ np.array([x[0], x[1]], dtype=float) + self._W @ np.fromiter(self.buffer, float, self.d) + env[:2]
        return np.array([xa[0], xa[1], env[2], env[3]])

    def _env_bandlimited(self, phi_j: float, phi_j_dot: float) -> np.ndarray:
        """[x_a env; phi_j^; phi_j'^] from the band-limited taps (updates the history)."""
        pairs = self._pairs
        pairs.appendleft((float(phi_j), float(phi_j_dot)))
        z = [c for pv in pairs for c in pv]
        p_o, v_o = pairs[-1]
        for i in range(1, self.window - len(pairs) + 1):                 # start: extend back at constant rate
            z += [p_o - i * self.T * v_o, v_o]                           # (the taps are exact on ramps)
        return self._M @ np.array(z)

    def push(self, V_a: float) -> None:
        """Record the command V_k that drives the nominal model at this sample (after :meth:`predict`).

        With a DOB this is V_des = V_ff + V_c, not the issued V_des - V^_d
        (see :meth:`sea_control.core.fsf.FSFController.update`)."""
        if not math.isfinite(V_a):
            raise ValueError(f"StatePredictor.push: V_a = {V_a!r} is not finite")
        self.buffer.append(float(V_a))

    def replace_last(self, V_a: float) -> None:
        """Overwrite the last recorded command V_k.

        Not needed in the default loop (the FSF records V_des itself); used by
        ``OSLLoop.run(dob_in_prediction=True)`` and the node's
        ``dob_in_prediction`` option, which record V_des - V^_d instead (worse,
        kept for comparison)."""
        self.buffer[-1] = float(V_a)
