"""Latency-compensating state predictor for the FSF (a discrete Smith-predictor form).

Paper 001's FSF (22) assumes the measured state is the state its voltage acts
on, with at most one sample of delay (Sec. II-C.2). A loop with latency
``d`` samples (docs/ARCHITECTURE.md: V_k is applied over [t_{k+d}, t_{k+d+1}))
feeds back a state that is ``d`` samples old by the time its command lands.
This predictor rolls the nominal ZOH model (7), (11)-(12) forward over the
commands already in flight,

    x^_{k+h} = A_k^h x_k + sum_{i=0}^{h-1} A_k^{h-1-i} B_k V_{k-d+i},   h <= d,

with x = [phi_a, phi_a', phi_j, phi_j'] (motor frame) and the environment side
extrapolated at constant velocity (phi_j'' = 0: it is position-controlled and
its future is unknown to the knee controller). The FSF then acts on x^_{k+h}.
``h = d`` puts the feedback at the instant the command lands; the stored
commands must be the *total* voltages issued (feedforward + FSF - DOB).

Examples
--------
>>> from sea_control.core.osl_model import OSLParams
>>> pr = StatePredictor(OSLParams(), latency_samples=3)
>>> x = pr.predict([0.0, 10.0, 0.0, 0.0])      # no commands in flight: free motion
>>> bool(0.0 < x[0] < 3 * OSLParams().T_s * 10.0)
True
>>> pr.push(1.0); len(pr.buffer)
3
"""
from __future__ import annotations

from collections import deque
from typing import Optional, Sequence

import numpy as np

from sea_control.core.osl_model import OSLParams, zoh


def knee_model_with_env_hold(p: OSLParams) -> tuple:
    """Continuous (A, B) of x = [phi_a, phi_a', phi_j, phi_j'] with V_a input and phi_j'' = 0.

    Rows 1-2 are eq. (7)-(8) for the knee motor; rows 3-4 a constant-velocity
    environment.
    """
    a = p.alpha
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-a, p.beta, a, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    B = np.array([[0.0], [p.K_t / (p.J * p.R)], [0.0], [0.0]])
    return A, B


class StatePredictor:
    """h-step state predictor over the d commands in flight (nominal model).

    Parameters
    ----------
    p : OSLParams
        Nominal model (never the true plant).
    latency_samples : int
        Loop latency d >= 1 the controller is designed for.
    horizon : int, optional
        Prediction horizon h, 0 <= h <= d (default d). h = 0 disables prediction.
    """

    def __init__(self, p: OSLParams, latency_samples: int, horizon: Optional[int] = None) -> None:
        d = int(latency_samples)
        h = d if horizon is None else int(horizon)
        if d < 1:
            raise ValueError(f"StatePredictor: latency_samples = {latency_samples}: expected an integer >= 1")
        if not 0 <= h <= d:
            raise ValueError(f"StatePredictor: horizon = {horizon}: expected 0 <= horizon <= latency_samples = {d}")
        self.d, self.h = d, h
        A, B = knee_model_with_env_hold(p)
        Ak, Bk = zoh(A, B, p.T_s)
        self._Ah = np.linalg.matrix_power(Ak, h)
        # column i multiplies V_{k-d+i}, i = 0..h-1
        self._W = np.zeros((4, d))
        for i in range(h):
            self._W[:, i] = (np.linalg.matrix_power(Ak, h - 1 - i) @ Bk)[:, 0]
        self.reset()

    def reset(self) -> None:
        """Empty pipeline: d commands of 0 V (as the plant's FIFO starts)."""
        self.buffer: deque = deque([0.0] * self.d, maxlen=self.d)

    def predict(self, x: Sequence[float]) -> np.ndarray:
        """x^_{k+h} from the measured x_k = [phi_a, phi_a', phi_j, phi_j'] and the buffered commands."""
        return self._Ah @ np.asarray(x, dtype=float) + self._W @ np.fromiter(self.buffer, float, self.d)

    def push(self, V_a: float) -> None:
        """Record the total command V_k issued at this sample (call once per sample, after :meth:`predict`)."""
        self.buffer.append(float(V_a))

    def replace_last(self, V_a: float) -> None:
        """Overwrite the last recorded command (when a DOB or saturation changed it after the FSF)."""
        self.buffer[-1] = float(V_a)
