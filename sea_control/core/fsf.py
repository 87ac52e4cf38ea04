"""Full-state-feedback compliance shaping (paper 001, Sec. II-C, eqs. (22)-(33)).

Control law (22)-(23), in volts, gains in the joint frame:

    V_c = R / (K_t N^2) * ((K2 + B2 s) dphi_s - (K1 + B1 s) dphi_a)       (22)
    dphi_s = dphi_j - dphi_a,   dphi = phi - phi_des                       (23)

**Errata (sign):** (23) prints ``dphi = phi_des - phi``; only ``phi - phi_des``
(measured minus desired) produces the closed loop (24). **Errata (27):**
``K2 = J^ K~2 - K1 - K_s`` (K1, not K~1). **Errata (30):** the text's 50 Hz
pole is ``p2 = 2 pi 50`` rad/s; ``pi f_u / 4`` is 56.25 Hz. Here p2 is a
parameter in Hz (default 50). See docs/readme/paper_errata.md.

Design (30)-(33): p1 = K_k/B_k, p2 = 2 pi p2_hz, D = 1/(K_s p2),
w_z = sqrt(1/(D B_k)), K~1 = p1 p2, B~1 = p1 + p2, K~2 = w_z^2, B~2 = 2 w_z,
then (27) with J^ = J N^2, b^ = b N^2 + K_t^2 N^2 / R (25).

Examples
--------
>>> from sea_control.core.osl_model import OSLParams
>>> d = design_fsf(50.0, 1.59, OSLParams())
>>> round(d.K1, 1), round(d.K2, 1), round(d.B1, 2), round(d.B2, 2)
(4939.6, 13738.7, -5.1, 21.46)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from sea_control.core.osl_model import OSLParams, knee_ss, nominal_specs, params_from, zoh
from sea_control.core.predictor import StatePredictor
from sea_control.params import ParamError, ParamSpec, ParamTable

SECTION = "fsf_controller"


class FSFDesignError(ParamError):
    """An FSF design was rejected; the message names the offending pole or zero."""


@dataclass(frozen=True)
class FSFDesign:
    """FSF gains (joint frame) and the compliance shape they realise.

    Attributes
    ----------
    K1, K2 : float
        Stiffness gains [N m/rad].
    B1, B2 : float
        Damping gains [N m s/rad].
    K1_t, B1_t, K2_t, B2_t : float
        Monic shape parameters of (26) [1/s^2, 1/s, 1/s^2, 1/s].
    p1, p2, omega_z : float
        Low and high pole and the double zero of (26) [rad/s].
    K_s : float
        Spring stiffness used [N m/rad].
    """

    K1: float
    K2: float
    B1: float
    B2: float
    K1_t: float
    B1_t: float
    K2_t: float
    B2_t: float
    p1: float
    p2: float
    omega_z: float
    K_s: float

    def compliance_tf(self) -> Tuple[np.ndarray, np.ndarray]:
        """theta_j / tau_s of (26) [rad/(N m)], (num, den) in descending powers of s.

        >>> from sea_control.core.osl_model import OSLParams
        >>> num, den = design_fsf(50.0, 1.59, OSLParams()).compliance_tf()
        >>> round(float(num[-1] / den[-1]), 6)   # 1 / K_k
        0.02
        """
        num = np.array([1.0, self.B2_t, self.K2_t])
        den = self.K_s * np.array([1.0, self.B1_t, self.K1_t])
        return num, den

    def joint_compliance_tf(self, J_j: float) -> Tuple[np.ndarray, np.ndarray]:
        """theta_j / tau_j of (28) with joint-side inertia ``J_j`` [kg m^2]; (num, den), descending s."""
        num = np.array([1.0, self.B2_t, self.K2_t])
        den = J_j * np.array([1.0, self.B2_t, self.K2_t, 0.0, 0.0]) + self.K_s * np.array([0.0, 0.0, 1.0, self.B1_t, self.K1_t])
        return num, den

    def state_gain(self, p: OSLParams) -> np.ndarray:
        """Row G with V_c = G @ (x - x_des), x = [phi_a, phi_a', phi_j, phi_j'] (motor frame) [V/rad, V s/rad]."""
        c = p.R / (p.K_t * p.N**2)
        return c * np.array([-(self.K1 + self.K2), -(self.B1 + self.B2), self.K2, self.B2])


def design_fsf(K_k: float, B_k: float, p: OSLParams, p2_hz: float = 50.0, limit_hz: float = 50.0) -> FSFDesign:
    """FSF gains by pole-zero placement, eqs. (27), (30)-(33) with the errata.

    Parameters
    ----------
    K_k, B_k : float
        Target knee stiffness [N m/rad] and damping [N m s/rad], (29).
    p : OSLParams
        Nominal model.
    p2_hz : float
        High-frequency pole [Hz] (paper: 50).
    limit_hz : float
        Largest allowed pole/zero frequency [Hz] (paper: 50).

    Raises
    ------
    FSFDesignError
        Non-positive targets, a pole or zero above ``limit_hz`` (named, with its
        frequency), or zeros not between the poles.

    Notes
    -----
    The continuous loop is stable by construction once p1, p2, w_z > 0: (24)'s denominator is
    J^ (s + p1)(s + p2) (the free joint's admittance poles) and, with theta_j imposed by the
    environment motor, the knee's own poles are the roots of (24)'s numerator, J^ (s + w_z)^2.
    What can be unstable is the sampled loop with its latency: :func:`discrete_loop_poles`, which
    ``FSFController`` checks. (Until session 16 a check of the denominator's roots stood here: it
    could not fail, and it named the wrong poles.)
    """
    for name, v in (("K_k", K_k), ("B_k", B_k), ("p2_hz", p2_hz), ("limit_hz", limit_hz)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise FSFDesignError(f"FSF design: {name} = {v!r}: expected a finite number > 0")
    p1 = K_k / B_k                                        # (30) low pole, rad/s
    p2 = 2.0 * math.pi * p2_hz                             # (30) high pole (errata: 2 pi 50)
    D = 1.0 / (p.K_s * p2)                                 # (31)
    w_z = math.sqrt(1.0 / (D * B_k))                       # (31) critically damped zeros
    for label, w in (("pole p1 = K_k/B_k", p1), ("pole p2", p2), ("double zero w_z", w_z)):
        if w / (2 * math.pi) > limit_hz * (1 + 1e-12):
            raise FSFDesignError(
                f"FSF design: {label} at {w / (2 * math.pi):.2f} Hz is above limit_hz = {limit_hz:g} Hz")
    if not p1 < w_z < p2:
        raise FSFDesignError(
            f"FSF design: double zero w_z at {w_z / (2 * math.pi):.2f} Hz is not between pole p1 at "
            f"{p1 / (2 * math.pi):.2f} Hz and pole p2 at {p2 / (2 * math.pi):.2f} Hz: expected K_k/B_k < w_z < p2")
    K1_t, B1_t = p1 * p2, p1 + p2                          # (32)
    K2_t, B2_t = w_z**2, 2.0 * w_z                         # (33)
    Jh, bh = p.J_hat, p.b_hat                              # (25)
    K1 = Jh * K1_t                                         # (27)
    K2 = Jh * K2_t - K1 - p.K_s                            # (27), errata: K1 not K~1
    B1 = Jh * B1_t - bh                                    # (27)
    B2 = Jh * B2_t - B1 - bh                               # (27)
    return FSFDesign(K1, K2, B1, B2, K1_t, B1_t, K2_t, B2_t, p1, p2, w_z, p.K_s)


def discrete_loop_poles(design: FSFDesign, p: OSLParams, latency_samples: int = 1,
                        predictor: Optional[StatePredictor] = None) -> np.ndarray:
    """Poles of the sampled FSF loop on the nominal plant with the environment held (theta_j = 0).

    Nominal ZOH knee model x = [phi_a, phi_a'], a FIFO of ``latency_samples``
    commands, and the FSF acting on the measurement or on ``predictor``'s
    prediction. Stable iff every magnitude is < 1.

    >>> d = design_fsf(50.0, 1.59, OSLParams())
    >>> round(float(max(abs(discrete_loop_poles(d, OSLParams(), 1)))), 4)
    0.7673
    """
    dl = int(latency_samples)
    Ac, Bc, _ = knee_ss(p)
    A, B = zoh(Ac, Bc, p.T_s)
    G = design.state_gain(p)[:2]
    n = 2 + dl                                             # z = [x_k, V_{k-d}, ..., V_{k-1}]
    M = np.zeros((n, n))
    M[:2, :2] = A
    M[:2, 2] = B[:, 0]
    for i in range(dl - 1):
        M[2 + i, 3 + i] = 1.0                              # shift the FIFO
    if predictor is None:
        M[n - 1, :2] = G                                   # V_k = G x_k
    else:
        if predictor.d != dl:
            raise ValueError(f"predictor latency {predictor.d} != latency_samples {dl}")
        gain = 1.0 / (1.0 - float(G @ predictor.w[:2]))   # V_k = G (Ah x + W buf + w V_k)
        M[n - 1, :2] = gain * (G @ predictor._Ah)
        M[n - 1, 2:] = gain * (G @ predictor._W)
    return np.linalg.eigvals(M)


def _design_ok(v: Mapping[str, Any]) -> Optional[str]:
    """The FSF design of these values must exist, and its sampled loop must be stable."""
    if _env_model_ok(v):
        return None                                         # reported by _env_model_ok; no predictor to build
    p = params_from(v)
    try:
        d = design_fsf(v["K_k"], v["B_k"], p, v["p2_hz"], v["limit_hz"])
    except FSFDesignError as e:
        return str(e)
    pred = _make_predictor(v, p, d)
    rho = float(np.max(np.abs(discrete_loop_poles(d, p, v["latency_samples"], pred))))
    if rho >= 1.0:
        return (f"sampled FSF loop unstable with latency_samples = {v['latency_samples']} "
                f"(predictor {'on' if pred else 'off'}): largest pole magnitude {rho:.4f} >= 1")
    return None


def _env_model_ok(v: Mapping[str, Any]) -> Optional[str]:
    """The band-limited phi_j predictor needs taps beyond its exactness constraints, and has no low-pass."""
    if v["predictor.env_model"] != "bandlimited":
        if not v["predictor.env_use_rate"]:
            return ("predictor.env_use_rate = false with predictor.env_model = polynomial: expected true "
                    "(the polynomial extrapolation always uses phi_j'; positions only needs env_model = bandlimited)")
        return None
    if v["predictor.env_window"] < 4:
        return (f"predictor.env_window = {v['predictor.env_window']} with predictor.env_model = bandlimited: "
                "expected >= 4, e.g. 16 (with 2 samples the exactness constraints fix every tap: that is the polynomial Hermite)")
    if v["predictor.env_filter_hz"] != 0.0:
        return (f"predictor.env_filter_hz = {v['predictor.env_filter_hz']} with predictor.env_model = bandlimited: "
                "expected 0 (the low-pass acts on the polynomial model only; use predictor.env_noise_weight)")
    if v["predictor.env_band_hz"] > 0.5 / v["nominal.T_s"]:
        return f"predictor.env_band_hz = {v['predictor.env_band_hz']}: expected <= the Nyquist frequency {0.5 / v['nominal.T_s']:g} Hz"
    return None


def _make_predictor(v: Mapping[str, Any], p: OSLParams, design: FSFDesign) -> Optional[StatePredictor]:
    if not v["predictor.enable"]:
        return None
    return StatePredictor(p, v["latency_samples"], v["predictor.offset_samples"], v["predictor.env_order"],
                          v["predictor.env_filter_hz"], v["predictor.env_window"], v["predictor.env_model"], design,
                          v["predictor.env_band_hz"], v["predictor.env_noise_weight"],
                          v["predictor.env_sigma_phi_rad"], v["predictor.env_sigma_phi_dot_rad_s"], v["predictor.env_use_rate"])


def fsf_table() -> ParamTable:
    """Parameter table of the FSF controller, section ``fsf_controller``.

    >>> fsf_table().resolve({"K_k": 50.0})["p2_hz"]
    50.0
    """
    S = ParamSpec
    specs = list(nominal_specs()) + [
        S("K_k", 50.0, "K_k: target knee stiffness (29)", "N m/rad", 0.0, 1e4, min_exclusive=True),
        S("B_k", 1.59, "B_k: target knee damping (29)", "N m s/rad", 0.0, 1e3, min_exclusive=True),
        S("p2_hz", 50.0, "p2: high-frequency pole of (26) (paper 50 Hz; errata to (30))", "Hz", 0.1, 1e3),
        S("limit_hz", 50.0, "largest allowed pole/zero frequency of the design", "Hz", 0.1, 1e3),
        S("latency_samples", 1, "loop latency d the controller is designed for", "samples", 1, 50),
        S("predictor.enable", False, "act on the predicted state at the centre of the command's hold interval (latency compensation)", ""),
        S("predictor.offset_samples", 0.5, "prediction horizon beyond latency_samples (0.5: centre of the hold interval)", "samples", 0.0, 1.0, max_exclusive=True),
        S("predictor.env_window", 2, "samples the phi_j extrapolation is fitted to (2: Hermite through the last two)", "samples", 2, 50),
        S("predictor.env_filter_hz", 0.0, "low-pass cutoff on the extrapolation's acceleration/jerk terms (0: off)", "Hz", 0.0, 1e4),
        S("predictor.env_order", 3, "polynomial order of the phi_j extrapolation (1 const. velocity, 2 const. acceleration, 3 cubic Hermite); bandlimited: the order it is exact for", "", 1, 3),
        S("predictor.env_model", "polynomial", "phi_j extrapolation: polynomial, or bandlimited (least squares over [0, env_band_hz], sea_control/core/env_fit.py)", "",
          choices=("polynomial", "bandlimited")),
        S("predictor.env_band_hz", 25.0, "band the bandlimited phi_j predictor is fitted over", "Hz", 0.0, 1e4, min_exclusive=True),
        S("predictor.env_noise_weight", 0.1, "bandlimited: weight lambda of the noise gain against the band error (0: none)", "", 0.0, 1e6),
        S("predictor.env_sigma_phi_rad", 1.5e-4, "bandlimited: assumed noise of measured phi_j (motor frame; encoder LSB/sqrt(12) and noise)", "rad", 0.0, 1.0, min_exclusive=True),
        S("predictor.env_sigma_phi_dot_rad_s", 0.05, "bandlimited: assumed noise of measured phi_j' (motor frame)", "rad/s", 0.0, 100.0, min_exclusive=True),
        S("predictor.env_use_rate", True, "bandlimited: use the measured phi_j' (false: phi_j positions only, robust to a lagging rate estimate)", ""),
    ]
    return ParamTable(SECTION, specs, checks=(_env_model_ok, _design_ok))


class FSFController:
    """Per-sample FSF law (22)-(23), optionally on the latency-compensated state.

    Parameters
    ----------
    params : dict
        Resolved :func:`fsf_table` values.

    Examples
    --------
    >>> from sea_sim.osl_testbed import OSLMeasurement
    >>> fsf = FSFController(fsf_table().resolve())
    >>> V = fsf.update(OSLMeasurement(0.0, 0.0, 1.0, 0.0, 0.0), 0.0, 0.0)
    >>> round(V, 3)   # R/(K_t N^2) * K2 * 1 rad of phi_s
    10.991
    """

    def __init__(self, params: Mapping[str, Any]) -> None:
        self._table = fsf_table()
        self._p: Dict[str, Any] = self._table.resolve(base=dict(params))
        self._configure()
        self.reset()

    def _configure(self) -> None:
        v = self._p
        self.nominal = params_from(v)
        self.design = design_fsf(v["K_k"], v["B_k"], self.nominal, v["p2_hz"], v["limit_hz"])
        self._G = [float(g) for g in self.design.state_gain(self.nominal)]
        self.predictor: Optional[StatePredictor] = _make_predictor(v, self.nominal, self.design)
        self._Gw = float(self.design.state_gain(self.nominal) @ self.predictor.w) if self.predictor else 0.0

    @property
    def params(self) -> Dict[str, Any]:
        return dict(self._p)

    @property
    def reference_lead_samples(self) -> float:
        """How far ahead the references passed to :meth:`update` must be [samples]:
        latency_samples + offset_samples with the predictor on, 0 without."""
        return self.predictor.h if self.predictor is not None else 0.0

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate (all or nothing, ParamError with the reason) and apply from the next update."""
        for name in changes:
            if name in self._table and self._table[name].read_only:
                raise ParamError(f"{SECTION}.{name} is read-only: set it before starting the controller")
        old_buf = list(self.predictor.buffer) if self.predictor else None
        old_env = self.predictor.env_history() if self.predictor else None
        self._p = self._table.resolve(dict(changes), base=self._p)
        self._configure()
        if self.predictor and old_buf is not None:
            for u in old_buf[-self.predictor.d:]:
                self.predictor.push(u)
            self.predictor.seed_env_history(old_env)              # keep the phi_j history: no transient

    def reset(self) -> None:
        if self.predictor:
            self.predictor.reset()

    def update(self, meas: Any, phi_a_des: float, phi_j_des: float, phi_a_dot_des: float = 0.0,
               phi_j_dot_des: float = 0.0, V_ff: float = 0.0) -> float:
        """V_c [V] from y_k (an :class:`~sea_sim.osl_testbed.OSLMeasurement`) and the references (motor frame).

        With the predictor on, the FSF acts on the predicted state at
        t_k + h T_s (h = latency_samples + offset_samples), so the references
        should be those at that time. ``V_ff`` is the model-inversion
        feedforward (16) issued with this sample. The predictor's command
        history records V_des = V_ff + V_c, the command of the *nominal* model,
        and nothing else: do NOT subtract the DOB estimate V^_d (21) from it.
        The DOB makes the true plant act like the nominal model driven by
        V_des, so predicting with V_cmd = V_des - V^_d predicts motion that
        friction cancels (calibrated testbed: 0.5 Hz magnitude RMSPE 1.8 % ->
        26 %). ``OSLLoop.run`` and the ``fsf_controller`` node both rely on
        this. Call once per sample.
        """
        x = (meas.phi_a, meas.phi_a_dot, meas.phi_j, meas.phi_j_dot)
        if self.predictor is not None:
            x = self.predictor.predict(x)                                 # x^ = x0 + w V_k
        g0, g1, g2, g3 = self._G
        V_c = (g0 * (x[0] - phi_a_des) + g1 * (x[1] - phi_a_dot_des)     # -(K1+K2) dphi_a - (B1+B2) dphi_a'
               + g2 * (x[2] - phi_j_des) + g3 * (x[3] - phi_j_dot_des))  # + K2 dphi_j + B2 dphi_j'
        if self.predictor is not None:
            V_c = (V_c + self._Gw * V_ff) / (1.0 - self._Gw)              # V_c = G(x0 + w (V_c + V_ff) - x_des)
            self.predictor.push(V_c + V_ff)                               # history: V_des = V_ff + V_c (not - V^_d)
        return float(V_c)
