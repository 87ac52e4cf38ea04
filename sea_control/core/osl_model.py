"""Nominal linear model of the OSL knee SEA testbed (paper 001, eqs. (1)-(12)).

Harris, Rouse, Gregg, Thomas, "A Control Framework for Accurate Mechanical
Impedance Rendering with Series-Elastic Joints in Prosthetic Actuation
Applications" (IEEE RA-L 2024), Section II-A and II-B.1.

Two DC motors (knee ``a`` and environment ``j``), each behind an ``N``:1
gearbox, coupled by a torsional spring ``K_s`` on the joint side:

    J phi_a'' = K_t I_a - b phi_a' + N^-1 tau_s                          (1)
    V_a = R I_a + K_t phi_a'                                              (2)
    tau_s = K_s (theta_j - theta_a)                                       (3)
    phi_a = N theta_a,  phi_j = N theta_j                                 (4)

This module holds the *nominal* model only (what controllers assume). The true,
imperfect plant lives in :mod:`sea_sim.osl_testbed`. Matrices are computed once
(:func:`zoh`); nothing here runs per sample.
"""
from __future__ import annotations

from dataclasses import dataclass, asdict
from typing import Dict, Tuple

import numpy as np
from scipy.linalg import expm

Array = np.ndarray


@dataclass(frozen=True)
class OSLParams:
    """Motor-frame parameters of one OSL actuator (Table II).

    Attributes
    ----------
    J : float
        Rotor + gearbox inertia, motor frame [kg m^2]. Table II: 2.0e-4.
    b : float
        Viscous damping, motor frame [N m s/rad]. Table II: 1.16e-3.
    K_t : float
        Torque constant [N m/A]. Table II: 0.14.
    R : float
        Winding resistance [ohm]. Table II: 0.28.
    N : float
        Transmission ratio [-]. Table II: 50.
    K_s : float
        Series spring stiffness, joint frame [N m/rad]. Table II: 191.
    T_s : float
        Controller sample time [s]. Paper: 1/450.
    L_a : float
        Armature inductance [H]. 0 in the paper's model, V_a = R I_a + K_t phi_a' (2), and
        in every nominal model; only a true plant sets it (``plant_sim.electrical.inductance_h``).
        Used by :func:`knee_motor_ss` (the testbed and the stability analysis); the
        design functions of this module ignore it.
    """

    J: float = 2.0e-4
    b: float = 1.16e-3
    K_t: float = 0.14
    R: float = 0.28
    N: float = 50.0
    K_s: float = 191.0
    T_s: float = 1.0 / 450.0
    L_a: float = 0.0

    def as_dict(self) -> Dict[str, float]:
        return asdict(self)

    def scaled(self, **fractions: float) -> "OSLParams":
        """Copy with each named parameter multiplied by ``1 + fraction``.

        >>> round(OSLParams().scaled(K_t=0.03).K_t, 6)
        0.1442
        """
        d = self.as_dict()
        for k, f in fractions.items():
            d[k] = d[k] * (1.0 + f)
        return OSLParams(**d)

    # --- derived quantities --------------------------------------------------
    @property
    def alpha(self) -> float:
        """alpha = K_s / (J N^2) [1/s^2], eq. (8)."""
        return self.K_s / (self.J * self.N**2)

    @property
    def beta(self) -> float:
        """beta = -(b + K_t^2/R) / J [1/s], eq. (8)."""
        return -(self.b + self.K_t**2 / self.R) / self.J

    @property
    def J_hat(self) -> float:
        """Joint-frame inertia J N^2 [kg m^2], eq. (25)."""
        return self.J * self.N**2

    @property
    def b_hat(self) -> float:
        """Joint-frame damping incl. back-EMF, b N^2 + K_t^2 N^2 / R [N m s/rad], eq. (25)."""
        return self.b * self.N**2 + self.K_t**2 * self.N**2 / self.R

    @property
    def Psi(self) -> float:
        """Spring coupling as a voltage, R K_s / (K_t N^2) [V/rad of phi_j], eq. (6)."""
        return self.R * self.K_s / (self.K_t * self.N**2)


def knee_motor_ss(p: OSLParams, b_extra: float = 0.0) -> Tuple[Array, Array]:
    """Continuous knee motor (1)-(4) with the spring's far end as an input.

    x = [phi_a, phi_a'] with (2), or x = [phi_a, phi_a', I_a] with an armature
    inductance (``p.L_a`` > 0: L_a I_a' = V_a - R I_a - K_t phi_a' replaces (2));
    u = [V_a, tau_f, theta_j] (V, N m at the motor, rad joint frame). ``b_extra``
    adds viscous damping [N m s/rad] (gearbox) to b. The one model behind
    :func:`sea_control.core.dob_stability.knee_zoh` and the testbed's substep.

    Examples
    --------
    >>> A, B = knee_motor_ss(OSLParams()); A.shape, B.shape
    ((2, 2), (2, 3))
    >>> A, B = knee_motor_ss(OSLParams(L_a=2.8e-4)); A.shape, B.shape
    ((3, 3), (3, 3))
    """
    k_phi, k_th = -p.K_s / (p.J * p.N**2), p.K_s / (p.J * p.N)
    if p.L_a > 0:
        A = np.array([[0.0, 1.0, 0.0], [k_phi, -(p.b + b_extra) / p.J, p.K_t / p.J],
                      [0.0, -p.K_t / p.L_a, -p.R / p.L_a]])
        B = np.array([[0.0, 0.0, 0.0], [0.0, 1.0 / p.J, k_th], [1.0 / p.L_a, 0.0, 0.0]])
    else:
        A = np.array([[0.0, 1.0], [k_phi, -(p.b + b_extra + p.K_t**2 / p.R) / p.J]])
        B = np.array([[0.0, 0.0, 0.0], [p.K_t / (p.J * p.R), 1.0 / p.J, k_th]])
    return A, B


def actuator_tf(p: OSLParams) -> Tuple[Array, Array]:
    """G(s) = phi_a / V_a with phi_j held, eq. (5), as (num, den) in descending powers of s.

    G(s) = (K_t/R) / (J s^2 + (b + K_t^2/R) s + K_s/N^2)   [rad/V]

    Examples
    --------
    >>> num, den = actuator_tf(OSLParams())
    >>> round(float(num[-1] / den[-1]), 3)   # DC gain K_t N^2 / (R K_s)  [rad/V]
    6.545
    """
    num = np.array([p.K_t / p.R])
    den = np.array([p.J, p.b + p.K_t**2 / p.R, p.K_s / p.N**2])
    return num, den


def testbed_ss(p: OSLParams, p_env: OSLParams | None = None) -> Tuple[Array, Array, Array]:
    """Continuous state space (7)-(8) of the coupled testbed.

    x = [phi_a, phi_a', phi_j, phi_j'] (motor frame, rad, rad/s),
    u = [V_a, V_j] (V), y = [tau_s, tau_s', theta_j, theta_j'] (N m, N m/s, rad, rad/s).

    ``p_env`` gives the environment motor's own constants (the paper's mirrored
    testbed uses the same, which is the default). The spring ``K_s`` and ``N``
    are taken from ``p``.

    Returns
    -------
    A : (4, 4) ndarray, B : (4, 2) ndarray, C : (4, 4) ndarray
    """
    q = p_env or p
    N, Ks = p.N, p.K_s
    a_a = Ks / (p.J * N**2)
    a_j = Ks / (q.J * N**2)
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-a_a, p.beta, a_a, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [a_j, 0.0, -a_j, q.beta],
        ]
    )
    B = np.array(
        [
            [0.0, 0.0],
            [p.K_t / (p.J * p.R), 0.0],
            [0.0, 0.0],
            [0.0, q.K_t / (q.J * q.R)],
        ]
    )
    C = (1.0 / N) * np.array(
        [
            [-Ks, 0.0, Ks, 0.0],
            [0.0, -Ks, 0.0, Ks],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    return A, B, C


testbed_ss.__test__ = False  # type: ignore[attr-defined]  # a model, not a test: pytest --doctest-modules collects test* names


def knee_ss(p: OSLParams) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The knee-motor rows of (7)-(8) with phi_j as an input: x_a' = A_c x_a + B_c V_a + E_c phi_j.

    x_a = [phi_a, phi_a'] (motor frame). Returns A_c (2, 2), B_c (2, 1), E_c (2, 1).

    >>> Ac, Bc, Ec = knee_ss(OSLParams())
    >>> bool(Ac[1, 0] == -Ec[1, 0] == -OSLParams().alpha)
    True
    """
    A, B, _ = testbed_ss(p)
    return A[:2, :2], B[:2, :1], A[:2, 2:3]


def zoh(A: Array, B: Array, T_s: float) -> Tuple[Array, Array]:
    """Zero-order-hold discretisation, eqs. (11)-(12).

    A_k = e^{A T_s},  B_k = int_0^{T_s} e^{A tau} B dtau,
    computed exactly with one block-matrix exponential (Van Loan).

    Examples
    --------
    >>> Ak, Bk = zoh(np.array([[0.0]]), np.array([[1.0]]), 0.5)
    >>> float(Ak[0, 0]), float(Bk[0, 0])
    (1.0, 0.5)
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * T_s)
    return E[:n, :n], E[:n, n:]


def nominal_specs() -> list:
    """ParamSpec list for the nominal OSL model, ``nominal.<symbol>`` (Table II).

    Declared by every node/section that needs the nominal model; set once under
    ``/**`` in a params file.

    >>> [s.name for s in nominal_specs()][:2]
    ['nominal.J', 'nominal.b']
    """
    from sea_control.params import ParamSpec

    d = OSLParams()
    return [
        ParamSpec("nominal.J", d.J, "J: rotor+gearbox inertia, motor frame (Table II)", "kg m^2", 1e-7, 1e-1, read_only=True, min_exclusive=True),
        ParamSpec("nominal.b", d.b, "b: viscous damping, motor frame (Table II)", "N m s/rad", 0.0, 1.0, read_only=True),
        ParamSpec("nominal.K_t", d.K_t, "K_t: motor torque constant (Table II)", "N m/A", 1e-4, 10.0, read_only=True),
        ParamSpec("nominal.R", d.R, "R: motor winding resistance (Table II)", "ohm", 1e-3, 100.0, read_only=True),
        ParamSpec("nominal.N", d.N, "N: transmission ratio (Table II)", "", 1.0, 1000.0, read_only=True),
        ParamSpec("nominal.K_s", d.K_s, "K_s: series spring stiffness, joint frame (Table II)", "N m/rad", 1.0, 1e5, read_only=True),
        ParamSpec("nominal.T_s", d.T_s, "T_s: controller sample time (paper: 1/450 s)", "s", 1e-5, 0.1, read_only=True),
    ]


def params_from(values: Dict[str, float]) -> OSLParams:
    """OSLParams from a resolved dict holding ``nominal.*`` keys.

    >>> params_from({"nominal.K_s": 200.0}).K_s
    200.0
    """
    from sea_control.params import dataclass_from

    return dataclass_from(OSLParams, values)
