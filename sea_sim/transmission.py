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

    K_s (theta_j - theta_a + delta) + T(e) = 0,        tau_true = -T(e)

with the twist split into the hysteretic element's own twist e and the backlash
gap g in series with it, ``delta = e + g``, ``|g| <= b/2``, and

    T = k_p e + sum_i k z_i,   |k z_i| <= F_i   (Maxwell slip)

``k_p = (1 - alpha) K_g`` is the purely elastic part and ``n`` slip elements
share ``alpha K_g`` equally (``k = alpha K_g / n``) with breakaway torques
``F_i`` proportional to ``i`` that sum to ``F_b``. n = 1 and alpha = 1 is the
elasto-plastic (stick-slip clutch) element; the residual stiffness k_p keeps the
stage transmitting after full slip. While the gap is open (``|g| < b/2``) no
torque passes: the element relaxes to its own rest twist, ``T(e) = 0`` from its
stored state, and the spring is unloaded; a flank in contact passes torque of
one sign only. (Until session 17 the dead zone acted on the element's twist
instead, so that after a slip an "open" gap still passed the elements' stored
torque, up to about alpha F_b, and a flank could pull.) Each equation is
monotone and piecewise linear in e, so it is solved *exactly* per substep by an
active-set iteration, which stops once the set of slipping elements repeats (no
time constant, no chatter: the element is rate independent and a held input
gives a held output).

Why this cannot explain a large DOB-off error (see docs/readme/osl_transmission.md):
the stage changes the knee motor's load torque only by X = tau_true - tau_s =
K_s delta, which the FSF attenuates by K_s / (K_s + K1 + K2) ~ 1/99 in the
encoder-based tau_s. For an elastic stage X is a fraction of the spring torque;
with hysteresis K_s delta can stay nonzero at tau_true = 0 (a residual twist
after a slip), but |K_s delta| <= K_s b / 2 + |T| bounds it by the gap and the
stage's own torque, a few N m against the 138 N m a 28 % error needs.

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

import math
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
        values = (self.K_s, self.stiffness_nm_rad, self.breakaway_nm, self.slip_fraction, self.backlash_rad)
        if not (all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)
                and self.K_s > 0 and self.stiffness_nm_rad > 0 and self.breakaway_nm >= 0
                and float(self.elements) == int(self.elements) and int(self.elements) >= 1
                and 0.0 <= self.slip_fraction <= 1.0 and self.backlash_rad >= 0):
            raise ValueError(f"TransmissionStage: invalid parameters {self!r}: expected finite K_s > 0, "
                             "stiffness_nm_rad > 0, breakaway_nm >= 0, an integer elements >= 1, "
                             "0 <= slip_fraction <= 1, backlash_rad >= 0")
        n = int(self.elements)
        self.elements = n
        a = self.slip_fraction if self.breakaway_nm > 0 else 0.0
        self._kp = (1.0 - a) * self.stiffness_nm_rad
        self._k = a * self.stiffness_nm_rad / n
        s = n * (n + 1) / 2.0
        self._F = [self.breakaway_nm * (i + 1) / s for i in range(n)]   # F_i ~ i, sum = F_b
        self._zmax = [f / self._k if self._k > 0 else 0.0 for f in self._F]
        self.reset()

    def take_state(self, old: "TransmissionStage") -> None:
        """Go on from ``old``'s state after a parameter change (same number of elements): each slip
        element keeps its *torque* k z_i (clipped to its new breakaway torque), not its stretch z_i in
        rad, so that a stiffer stage neither steps its torque nor gains stored energy; the element's
        twist e and the outputs carry over."""
        if old.elements != self.elements:
            raise ValueError(f"TransmissionStage.take_state: {old.elements} elements, this stage has {self.elements}")
        if self._k > 0 and old._k > 0:
            self.z = [max(-zm, min(zm, zi * old._k / self._k)) for zi, zm in zip(old.z, self._zmax)]
        self.e, self.delta, self.tau = old.e, old.delta, old.tau

    def reset(self) -> None:
        """Unloaded stage: zero twist, every slip element relaxed."""
        self.z = [0.0] * int(self.elements)
        self.e = 0.0
        self.delta = 0.0
        self.tau = 0.0

    # --- the stage's own constitutive law ---------------------------------------------
    def _trial(self, e: float) -> Tuple[float, float, float, List[float], Tuple[int, ...]]:
        """Stage torque at element twist e from the stored state: (T, slope, offset, z_i, slip pattern),
        the pattern being -1 / 0 / +1 per element (clipped low / sticking / clipped high)."""
        k, de = self._k, e - self.e
        T, slope, zs, pat = self._kp * e, self._kp, [], []
        for zi, zm in zip(self.z, self._zmax):
            zt = zi + de
            if zt > zm:
                zt, c = zm, 1
            elif zt < -zm:
                zt, c = -zm, -1
            else:
                slope += k
                c = 0
            zs.append(zt)
            pat.append(c)
            T += k * zt
        return T, slope, T - slope * e, zs, tuple(pat)

    def deflect(self, e: float) -> float:
        """Impose the engaged twist e [rad] (no spring, no backlash) and return T [N m].

        >>> st = TransmissionStage(191.0, 1000.0, breakaway_nm=1.0, elements=1)
        >>> st.deflect(0.0005), st.deflect(0.01), st.deflect(0.0)
        (0.5, 1.0, -1.0)
        """
        T, _, _, zs, _ = self._trial(e)
        self.z, self.e = zs, e
        return T

    def solve(self, u: float) -> Tuple[float, float]:
        """Series equilibrium for u = theta_j - theta_a [rad]; updates the state.

        Returns
        -------
        (float, float)
            delta = theta_a - theta_g [rad] and the true spring torque
            tau = K_s (u + delta) [N m] (0 while the backlash gap is open).

        Raises
        ------
        ValueError
            ``u`` is not finite (the stage's state is left as it was).
        """
        if not math.isfinite(u):
            raise ValueError(f"TransmissionStage.solve: u = theta_j - theta_a = {u!r} is not finite: expected a twist in rad")
        Ks, hb = self.K_s, 0.5 * self.backlash_rad
        if hb > 0.0:
            e0 = self._root(0.0, 0.0)     # the element's rest twist from its stored state: T(e0) = 0
            if abs(u + e0) <= hb:         # the gap is open: no torque through the stage or the spring
                self.deflect(e0)
                self.delta, self.tau = -u, 0.0
                return self.delta, self.tau
            s = -1.0 if u + e0 > 0.0 else 1.0     # the flank in contact: g = s b/2
        else:
            s = 0.0
        e = self._root(Ks, Ks * (u + s * hb))     # K_s (u + e + g) + T(e) = 0
        self.deflect(e)
        self.delta = e + s * hb
        self.tau = Ks * (u + self.delta)
        return self.delta, self.tau

    def _residual(self, A: float, B: float, e: float) -> float:
        return A * e + B + self._trial(e)[0]

    def _root(self, A: float, B: float) -> float:
        """e with A e + B + T(e) = 0 (A >= 0; T from the stored state, monotone, piecewise linear).

        Active set: solve on the linear piece of T at e; done once the piece at the solution is the
        same (then the solution is exact), or the step is a few ulps (a solution on a kink)."""
        e = self.e
        _, slope, off, _, pat = self._trial(e)
        for _ in range(4 * int(self.elements) + 4):
            if A + slope <= 0.0:      # a flat piece (every element slipping, no elastic part, no spring)
                break
            e_new = -(B + off) / (A + slope)
            _, slope_new, off_new, _, pat_new = self._trial(e_new)   # the piece at e_new: the next step's
            if pat_new == pat or abs(e_new - e) <= 4.0 * math.ulp(max(abs(e), abs(e_new))):
                return e_new
            e, slope, off, pat = e_new, slope_new, off_new, pat_new
        return self._bisect(A, B)

    def _bisect(self, A: float, B: float) -> float:
        """Fallback of :meth:`_root`: a bracket around the stored twist, widened until the residual
        changes sign, then bisected to the last float."""
        w = 1.0 + abs(self.e) + 2.0 * max(self._zmax, default=0.0)
        if A + self._kp > 0.0:
            w += (abs(B) + self.breakaway_nm) / (A + self._kp)
        lo, hi = self.e - w, self.e + w
        for _ in range(64):
            if self._residual(A, B, lo) <= 0.0 <= self._residual(A, B, hi):
                break
            lo, hi = lo - w, hi + w
            w *= 2.0
        else:
            raise ValueError(f"TransmissionStage: no equilibrium found for A = {A!r}, B = {B!r} "
                             f"(state z = {self.z!r}, e = {self.e!r})")
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if self._residual(A, B, mid) > 0.0:
                hi = mid
            else:
                lo = mid
        return 0.5 * (lo + hi)
