"""Hysteretic transmission output stage in series with the spring (OSL testbed, paper 001).

Harris et al. (RA-L 2024), Sec. IV: the DOB-off low-frequency asymptote is
"reduced in magnitude, yet maintains a nonzero phase lag -- similar to
hysteretic damping models or complex stiffness", and "this tracks with
observations made in manually back-driving the gear system". This module adds
the element the model (1)-(8) lacks *between* the knee motor encoder and the
series spring: the gearbox/belt output stage, massless, with torsional
compliance, friction across it (a Maxwell-slip / elasto-plastic hysteresis)
and optional backlash. The motor encoder measures phi_a before this stage, so
the controller (22) and the paper's tau_s = K_s (theta_j - phi_a / N) do not
see its twist.

Joint frame throughout (rad, N m). With the stage twist
``delta = theta_a - theta_g`` (theta_a = phi_a / N, theta_g the stage output
that drives the spring) the massless output node balances

    K_s (theta_j - theta_a + delta) + T(delta) = 0,        tau_true = -T(delta)

where the stage torque T is

    T = k_p e + sum_i k z_i,   e = dz_b(delta),   |k z_i| <= F_i   (Maxwell slip)

``dz_b`` is the backlash dead zone of total width b, ``k_p = (1 - alpha) K_g``
the purely elastic part and ``n`` slip elements share ``alpha K_g`` equally
(``k = alpha K_g / n``) with breakaway torques ``F_i`` proportional to ``i``
that sum to ``F_b``. n = 1 and alpha = 1 is the elasto-plastic (stick-slip
clutch) element; the residual stiffness k_p keeps the stage transmitting after
full slip. The equation is monotone (slope >= K_s) and piecewise linear, so it
is solved *exactly* per substep by an active-set iteration (no time constant,
no chatter: the element is rate independent and a held input gives a held
output).

Why this cannot explain a large DOB-off error (see docs/readme/osl_transmission.md):
the stage changes the knee motor's load torque only by X = tau_true - tau_s,
which the FSF attenuates by K_s / (K_s + K1 + K2) ~ 1/99 in the encoder-based
tau_s; X is bounded by the spring torque itself.

Examples
--------
>>> st = TransmissionStage(K_s=191.0, stiffness_nm_rad=5000.0, breakaway_nm=3.0)
>>> d, tau = st.solve(0.001)              # u = theta_j - theta_a = 1 mrad: all elements stick
>>> round(tau, 5), abs(tau - 191.0 * 0.001 * 5000.0 / 5191.0) < 1e-12
(0.18397, True)
>>> d, tau = st.solve(0.10)               # 19 N m > F_b: the stage slips
>>> 3.0 < tau < 19.1
True
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Tuple


@dataclass
class TransmissionStage:
    """Massless hysteretic output stage (joint frame) in series with the spring K_s.

    Parameters
    ----------
    K_s : float
        Series spring stiffness [N m/rad] (true plant value).
    stiffness_nm_rad : float
        Initial (all-sticking) stage stiffness K_g [N m/rad], > 0.
    breakaway_nm : float
        Total breakaway torque F_b of the slip elements [N m], >= 0 (0: no hysteresis).
    elements : int
        Number n of Maxwell-slip elements (1 = elasto-plastic), >= 1.
    slip_fraction : float
        alpha in [0, 1]: share of K_g carried by the slip elements; 1 - alpha is
        purely elastic (residual stiffness after full slip).
    backlash_rad : float
        Total backlash b [rad] (dead zone of the stage twist), >= 0.

    Attributes
    ----------
    delta : float
        Current stage twist theta_a - theta_g [rad].
    tau : float
        Current true spring torque K_s (theta_j - theta_g) [N m].
    """

    K_s: float
    stiffness_nm_rad: float
    breakaway_nm: float = 0.0
    elements: int = 3
    slip_fraction: float = 1.0
    backlash_rad: float = 0.0
    z: List[float] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if not (self.K_s > 0 and self.stiffness_nm_rad > 0 and self.breakaway_nm >= 0 and self.elements >= 1
                and 0.0 <= self.slip_fraction <= 1.0 and self.backlash_rad >= 0):
            raise ValueError(f"TransmissionStage: invalid parameters {self!r}: expected K_s > 0, "
                             "stiffness_nm_rad > 0, breakaway_nm >= 0, elements >= 1, 0 <= slip_fraction <= 1, "
                             "backlash_rad >= 0")
        n = int(self.elements)
        a = self.slip_fraction if self.breakaway_nm > 0 else 0.0
        self._kp = (1.0 - a) * self.stiffness_nm_rad
        self._k = a * self.stiffness_nm_rad / n
        s = n * (n + 1) / 2.0
        self._F = [self.breakaway_nm * (i + 1) / s for i in range(n)]   # F_i ~ i, sum = F_b
        self._zmax = [f / self._k if self._k > 0 else 0.0 for f in self._F]
        self.reset()

    def reset(self) -> None:
        """Unloaded stage: zero twist, every slip element relaxed."""
        self.z = [0.0] * int(self.elements)
        self.e = 0.0
        self.delta = 0.0
        self.tau = 0.0

    # --- the stage's own constitutive law ---------------------------------------------
    def _trial(self, e: float) -> Tuple[float, float, float, List[float]]:
        """Stage torque at engaged twist e from the stored state: (T, slope, offset, z_i)."""
        k, de = self._k, e - self.e
        T, slope, zs = self._kp * e, self._kp, []
        for zi, zm in zip(self.z, self._zmax):
            zt = zi + de
            if zt > zm:
                zt = zm
            elif zt < -zm:
                zt = -zm
            else:
                slope += k
            zs.append(zt)
            T += k * zt
        return T, slope, T - slope * e, zs

    def deflect(self, e: float) -> float:
        """Impose the engaged twist e [rad] (no spring, no backlash) and return T [N m].

        >>> st = TransmissionStage(191.0, 1000.0, breakaway_nm=1.0, elements=1)
        >>> st.deflect(0.0005), st.deflect(0.01), st.deflect(0.0)
        (0.5, 1.0, -1.0)
        """
        T, _, _, zs = self._trial(e)
        self.z, self.e = zs, e
        return T

    def solve(self, u: float) -> Tuple[float, float]:
        """Series equilibrium for u = theta_j - theta_a [rad]; updates the state.

        Returns
        -------
        (float, float)
            delta = theta_a - theta_g [rad] and the true spring torque
            tau = K_s (u + delta) [N m].
        """
        Ks, hb = self.K_s, 0.5 * self.backlash_rad
        if hb > 0.0:
            T0 = self._trial(0.0)[0]
            h0 = Ks * u + T0
            if abs(h0) <= Ks * hb:   # inside the gap: no engagement
                self.deflect(0.0)
                self.delta = -u - T0 / Ks
                self.tau = Ks * (u + self.delta)
                return self.delta, self.tau
            s = 1.0 if h0 + Ks * hb < 0.0 else -1.0       # engaged on this side
        else:
            s = 0.0
        e = self.e
        for _ in range(4 * int(self.elements) + 4):       # active set: slope/offset of T at e
            _, slope, off, _ = self._trial(e)
            e_new = -(Ks * (u + s * hb) + off) / (Ks + slope)
            if e_new == e:
                break
            T1, sl1, off1, _ = self._trial(e_new)
            if sl1 == slope and off1 == off:
                e = e_new
                break
            e = e_new
        else:                                             # fallback: bisection on the monotone residual
            e = self._bisect(u, s * hb)
        self.deflect(e)
        self.delta = e + s * hb
        self.tau = Ks * (u + self.delta)
        return self.delta, self.tau

    def _bisect(self, u: float, off_b: float) -> float:
        Ks = self.K_s
        lo, hi = -abs(u) - 1.0, abs(u) + 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if Ks * (u + off_b + mid) + self._trial(mid)[0] > 0.0:
                hi = mid
            else:
                lo = mid
        return 0.5 * (lo + hi)
