"""Discrete disturbance observer (DOB) of the OSL knee actuator, eqs. (17)-(21) (paper 001).

Harris et al. (RA-L 2024), Sec. II-B.2, Fig. 2. The DOB wraps the nominal
actuator model G(s) (5) with the spring coupling Psi (6) and estimates the
input-equivalent disturbance V_delta_a (friction, parameter error):

    V^_d = Q/G phi_a - Q (V_a^des + Psi phi_j - V^_d)                    (17)
    Q(s) = w^2 / (s^2 + 2 zeta w s + w^2),  w = 2 pi f_q                 (18)*
    V^_d = E/G phi_a - E (V_a^des + Psi phi_j),  E = 1 / (Q^-1 - 1)      (19)-(20)
    V^_d = E(z)/G(z) phi_a - E(z) (V_a^des + Psi phi_j)                  (21)

(* (18) as corrected in docs/readme/paper_errata.md: the middle term is 2 zeta w s.) **Misprint**
(found in session 18): (19) prints Theta_a and Theta_p, (21) phi_p; none of them is defined. Solving
(17) for V^_d gives phi_a and phi_j, as written above. The command sent to the driver is
``V_cmd = V_a^des - V^_d``.

Variants (``variant``), all one MISO filter (phi_a, phi_j, V_a^des) -> V^_d
realised once at construction, updated once per sample:

``paper``
    (21) as printed: E(z), G(z) by ZOH (controllable canonical form, (11)-(12),
    back to a transfer function). E(z) has a pole at z = 1 and 1/G(z) a
    lightly damped pole at G's sampling zero (z ~ -0.77); the loop latency is
    not modelled.
``exact_inverse``
    The standard discrete DOB around the nominal discrete model *including the
    loop latency*: V^_d = Q(z) [G(z)^-1 phi_a - Psi phi_j - z^-d V_cmd], with
    Q(z), G(z) by ZOH. Exact for the nominal plant (V^_d = 0 without
    disturbance), but 1/G(z) keeps the pole at the sampling zero.
``zpet``
    As ``exact_inverse`` with G's sampling zero (z - z0) replaced by its DC
    gain and a delay, (1 - z0) z, in the inverse (zero-phase-error-tracking
    style): V^_d = Q [G_m^-1 phi_a - (G/G_m)(Psi phi_j + z^-d V_cmd)],
    G_m = G (1 - z0) z / (z - z0). Still exact for the nominal plant, and
    its poles are those of Q(z) and z = 0 only.
``tustin``
    Q/G and Q discretised by Tustin, with a half-sample average
    (1 + z^-1)/2 aligning the held command: V^_d = (Q/G)_T phi_a
    - Q_T (Psi phi_j + z^-d (1 + z^-1)/2 V_cmd).
``proper_zoh``
    Q/G (biproper) and Q discretised as single proper filters by ZOH, same
    alignment as ``tustin``.

Examples
--------
>>> from sea_control.core.osl_model import OSLParams
>>> dob = DOBFilter(OSLParams(), f_q_hz=10.0, zeta=0.7, variant="zpet", latency_samples=3)
>>> dob.order, bool(max(abs(np.linalg.eigvals(dob.A))) < 1.0)   # poles: Q(z) and z = 0
(6, True)
>>> dob.update(0.0, 0.0, 0.0)
0.0
"""
from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from scipy import signal

from sea_control.core.osl_model import OSLParams, actuator_tf, nominal_specs, params_from
from sea_control.params import ParamError, ParamSpec, ParamTable

Array = np.ndarray
SECTION = "dob"
VARIANTS: Tuple[str, ...] = ("paper", "exact_inverse", "zpet", "tustin", "proper_zoh")
Poly = Array


# --- polynomial helpers (coefficients in descending powers of z) ------------
def _zpow(n: int) -> Poly:
    """z^n."""
    return np.r_[1.0, np.zeros(n)]


def _mul(*ps: Poly) -> Poly:
    out = np.array([1.0])
    for p in ps:
        out = np.polymul(out, p)
    return out


def _c2d(num: Sequence[float], den: Sequence[float], T_s: float, method: str) -> Tuple[Poly, Poly]:
    """(num, den) of the discretised SISO transfer function, same length (padded).

    method "zoh" follows the paper's three steps (controllable canonical form,
    (11)-(12), back to a transfer function); "bilinear" is Tustin.
    """
    nd, dd, _ = signal.cont2discrete((np.asarray(num, float), np.asarray(den, float)), T_s, method=method)
    nd = np.atleast_1d(np.squeeze(nd))
    dd = np.atleast_1d(np.squeeze(dd))
    nd = np.trim_zeros(nd, "f") if np.any(nd) else np.array([0.0])
    return nd, dd


def q_tf(f_q_hz: float, zeta: float) -> Tuple[Poly, Poly]:
    """Q(s) = w^2 / (s^2 + 2 zeta w s + w^2), eq. (18) (corrected), w = 2 pi f_q [rad/s].

    >>> n, d = q_tf(10.0, 0.7); round(float(n[0] / d[-1]), 6)
    1.0
    """
    w = 2.0 * np.pi * f_q_hz
    return np.array([w * w]), np.array([1.0, 2.0 * zeta * w, w * w])


def e_tf(f_q_hz: float, zeta: float) -> Tuple[Poly, Poly]:
    """E(s) = 1/(Q^-1 - 1) = w^2 / (s^2 + 2 zeta w s), eq. (20): a pole at s = 0.

    >>> e_tf(1.0, 1.0)[1].tolist()[-1]
    0.0
    """
    w = 2.0 * np.pi * f_q_hz
    return np.array([w * w]), np.array([1.0, 2.0 * zeta * w, 0.0])


def dob_polynomials(p: OSLParams, f_q_hz: float, zeta: float, variant: str, latency_samples: int,
                    q_dc: float = 1.0) -> Dict[str, Poly]:
    """MISO polynomials of a variant: ``den V^_d = n_a phi_a + n_j phi_j + n_v V``.

    ``V`` is V_a^des for ``paper`` (21); for the other variants it is the
    command actually issued, V_cmd = sat(V_a^des - V^_d) (n_v has lower degree
    than den, so V^_d,k does not depend on V_cmd,k). Feeding the *saturated*
    command back is the DOB's anti-windup. ``q_dc`` < 1 makes Q "leaky"
    (Q(1) = q_dc, latency-aware variants only): no pure integral action, so
    stiction cannot sustain a hunting limit cycle, at the price of a residual
    (1 - q_dc) of the low-frequency disturbance. Returns keys den, n_a, n_j, n_v.
    """
    if variant not in VARIANTS:
        raise ParamError(f"dob.variant = {variant!r}: expected one of {', '.join(VARIANTS)}")
    d = int(latency_samples)
    T = p.T_s
    Psi = p.Psi                                             # (6)
    gn_s, gd_s = actuator_tf(p)                             # (5)
    if variant == "paper":
        gn, gd = _c2d(gn_s, gd_s, T, "zoh")
        en, ed = _c2d(*e_tf(f_q_hz, zeta), T, "zoh")
        den = _mul(ed, gn)                                  # E(z)/G(z) and E(z) over a common denominator
        return {"den": den, "n_a": _mul(en, gd), "n_j": -Psi * _mul(en, gn), "n_v": -_mul(en, gn)}
    if variant in ("exact_inverse", "zpet"):
        gn, gd = _c2d(gn_s, gd_s, T, "zoh")
        qn, qd = _c2d(*q_tf(f_q_hz, zeta), T, "zoh")
        qn = q_dc * qn                                      # leaky Q: Q(1) = q_dc
        g_inv_num = gn if variant == "exact_inverse" else np.r_[np.polyval(gn, 1.0), 0.0]  # (z - z0) -> (1 - z0) z
        den = _mul(qd, g_inv_num, _zpow(d))
        n_a = _mul(qn, gd, _zpow(d))                        # Q G_m^-1 phi_a
        n_j = -Psi * _mul(qn, gn, _zpow(d))                 # Q (G/G_m) Psi phi_j
        n_v = -_mul(qn, gn)                                 # Q (G/G_m) z^-d V_cmd
    else:
        method = "bilinear" if variant == "tustin" else "zoh"
        qs_n, qs_d = q_tf(f_q_hz, zeta)
        qs_n = q_dc * qs_n
        han, had = _c2d(np.polymul(qs_n, gd_s) / gn_s[0], qs_d, T, method)   # (Q/G) as one proper filter
        qn, qd = _c2d(qs_n, qs_d, T, method)
        qn = np.r_[np.zeros(len(qd) - len(qn)), qn]
        han = np.r_[np.zeros(len(had) - len(han)), han]
        # had and qd are the same polynomial (both from s^2 + 2 zeta w s + w^2)
        den = _mul(had, _zpow(d + 1))
        n_a = _mul(han, _zpow(d + 1))
        n_j = -Psi * _mul(qn, _zpow(d + 1))
        n_v = -0.5 * _mul(qn, np.array([1.0, 1.0]))         # z^-d (1 + z^-1)/2
    return {"den": den, "n_a": n_a, "n_j": n_j, "n_v": n_v}


def miso_ss(den: Poly, nums: Sequence[Poly]) -> Tuple[Array, Array, Array, Array]:
    """Observable canonical realisation of y = sum_i (nums[i]/den) u_i.

    Returns (A, B, C, D) with A (n, n), B (n, m), C (1, n), D (1, m).

    >>> A, B, C, D = miso_ss(np.array([1.0, -0.5]), [np.array([1.0, 0.0])])
    >>> float(A[0, 0]), float(B[0, 0]), float(D[0, 0])
    (0.5, 0.5, 1.0)
    """
    den = np.trim_zeros(np.asarray(den, float), "f")
    a0 = den[0]
    den = den / a0
    n = len(den) - 1
    m = len(nums)
    A = np.zeros((n, n))
    A[:, 0] = -den[1:]
    A[: n - 1, 1:] = np.eye(n - 1)
    B = np.zeros((n, m))
    D = np.zeros((1, m))
    for i, num in enumerate(nums):
        num = np.asarray(num, float) / a0
        if len(np.trim_zeros(num, "f")) > n + 1:
            raise ValueError(f"miso_ss: numerator {i} of degree > {n}: not proper")
        num = np.r_[np.zeros(n + 1 - len(num)), num] if len(num) < n + 1 else num[len(num) - n - 1:]
        D[0, i] = num[0]
        B[:, i] = num[1:] - num[0] * den[1:]
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    return A, B, C, D


class DOBFilter:
    """A DOB variant realised as one state-space filter: (phi_a, phi_j, V_a^des) -> V^_d per sample.

    Parameters
    ----------
    p : OSLParams
        Nominal model (the controller's).
    f_q_hz : float, Hz
        Q-filter cutoff f_q = w / 2 pi.
    zeta : float
        Q-filter damping ratio.
    variant : str
        One of :data:`VARIANTS`.
    latency_samples : int
        Loop latency d the DOB is designed for (ignored by ``paper``).
    q_dc : float
        DC gain of Q (1: the paper's; < 1: leaky, see :func:`dob_polynomials`).
    v_limit : float, V
        Driver supply: the command is clipped at +-v_limit; the latency-aware
        variants feed the clipped command back (anti-windup). inf: linear.

    Attributes
    ----------
    A, B, C, D : ndarray
        Discrete state space; inputs [phi_a (rad, motor), phi_j (rad, motor), V (V)] with
        V = V_a^des (``paper``) or V_cmd (the others).
    """

    def __init__(self, p: OSLParams, f_q_hz: float, zeta: float, variant: str = "zpet", latency_samples: int = 1,
                 v_limit: float = math.inf, q_dc: float = 1.0) -> None:
        self.p, self.f_q_hz, self.zeta, self.variant, self.latency_samples = p, float(f_q_hz), float(zeta), variant, int(latency_samples)
        self.v_limit = float(v_limit)
        self.q_dc = float(q_dc)
        pol = dob_polynomials(p, f_q_hz, zeta, variant, latency_samples, q_dc)
        self.A, self.B, self.C, self.D = miso_ss(pol["den"], [pol["n_a"], pol["n_j"], pol["n_v"]])
        #: True: the V input is the issued command V_cmd = sat(V_des - V^_d) (latency-aware variants)
        self.feeds_command = variant != "paper"
        if self.feeds_command and self.D[0, 2] != 0.0:
            raise AssertionError("DOBFilter: V_cmd must not feed through")
        self._Cr = self.C[0].copy()
        self._Dr = self.D[0].copy()
        self.reset()

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def reset(self) -> None:
        """Zero state."""
        self.x = np.zeros(self.order)

    def update(self, phi_a: float, phi_j: float, V_des: float) -> float:
        """One sample: V^_d,k from phi_a,k, phi_j,k [rad, motor frame] and V_a^des,k [V].

        The caller sends ``V_des - V^_d`` to the driver; the latency-aware
        variants assume it is clipped at +-``v_limit`` (anti-windup).
        """
        u = np.array((phi_a, phi_j, V_des))
        y = float(self._Cr @ self.x + self._Dr @ u)
        if self.feeds_command:
            lim = self.v_limit
            u[2] = min(max(V_des - y, -lim), lim)               # V_cmd as the driver applies it
        self.x = self.A @ self.x + self.B @ u
        return y


# --- per-sample component ----------------------------------------------------
def dob_table() -> ParamTable:
    """Parameters of the ``dob`` section (node name).

    >>> dob_table().validate_one("variant", "foo").startswith("dob.variant = 'foo' is not allowed")
    True
    """
    S = ParamSpec
    specs = list(nominal_specs()) + [
        S("enabled", True, "DOB on (V_cmd = V_des - V^_d) or off (V^_d = 0)", ""),
        S("f_q_hz", 120.0, "Q-filter cutoff f_q (18) (default: our design, about half of Nyquist at 450 Hz)", "Hz", 0.1, 220.0),
        S("zeta", 0.7, "Q-filter damping ratio zeta (18)", "", 0.05, 10.0),
        S("q_dc", 0.95, "DC gain of Q (1 as in (18); < 1 leaky: no integral action, no stiction hunting; latency-aware variants only)", "", 0.0, 1.0, min_exclusive=True),
        S("variant", "zpet", "discretisation: paper (21) as printed, or a latency-aware inverse", "", choices=VARIANTS),
        S("latency_samples", 1, "loop latency d the DOB is designed for (set to the plant's)", "samples", 1, 50),
        S("v_supply", 48.0, "driver supply: V_cmd = V_des - V^_d is clipped at +-v_supply, and the latency-aware variants feed the clipped command back (anti-windup); set to the plant's", "V", 1.0, 1e4),
    ]
    return ParamTable(SECTION, specs, checks=(_q_dc_applies,))


def _q_dc_applies(v: Mapping[str, Any]) -> Optional[str]:
    """q_dc shapes only the latency-aware variants; with the paper's (21) a value != 1 would be ignored."""
    if v["variant"] == "paper" and v["q_dc"] != 1.0:
        return (f"q_dc = {v['q_dc']} with variant = paper: expected 1.0 (the paper's Q (18) has unit DC gain and its "
                "E(z) = Q/(1 - Q) has no leaky form here; set q_dc 1.0 together with variant paper)")
    return None


class DisturbanceObserver:
    """Per-sample DOB component (docs/ARCHITECTURE.md): ``update(phi_a, phi_j, V_des) -> V^_d``.

    Parameters
    ----------
    params : dict
        Resolved :func:`dob_table` values.
    stability_check : callable, optional
        ``check(values) -> None`` raising ParamError for an unstable design (see
        :func:`sea_control.core.dob_stability.require_stable`); run at
        construction and on every :meth:`set_params`.

    Examples
    --------
    >>> obs = DisturbanceObserver(dob_table().resolve({"f_q_hz": 10.0}))
    >>> obs.update(0.0, 0.0, 1.0)
    0.0
    """

    def __init__(self, params: Mapping[str, Any], stability_check: Optional[Any] = None) -> None:
        self._table = dob_table()
        self._check = stability_check
        self._p = self._table.resolve(base=dict(params))
        if self._check is not None:
            self._check(self._p)
        self._build()

    def _build(self) -> None:
        p = self._p
        self.filter = DOBFilter(params_from(p), p["f_q_hz"], p["zeta"], p["variant"], p["latency_samples"], p["v_supply"],
                                p["q_dc"])
        self._lim = 2.0 * float(p["v_supply"])               # |V^_d| bound: no correction beyond twice the supply
        self._on = bool(p["enabled"])

    @property
    def params(self) -> Dict[str, Any]:
        return dict(self._p)

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate (all or nothing, incl. the stability check) and rebuild; state restarts at 0."""
        new = self._table.resolve(dict(changes), base=self._p)
        if self._check is not None:
            self._check(new)
        self._p = new
        self._build()

    def reset(self) -> None:
        self.filter.reset()

    def update(self, phi_a: float, phi_j: float, V_des: float) -> float:
        """V^_d [V] to subtract from V_des; 0 when disabled. Bounded by +-2 v_supply."""
        if not self._on:
            return 0.0
        v = self.filter.update(phi_a, phi_j, V_des)
        return min(max(v, -self._lim), self._lim)
