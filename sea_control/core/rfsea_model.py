"""Nominal model of the reaction-force-sensing SEA (RFSEA), paper 000, eqs. (1)-(9).

Kim and Lee, "Implementation of Mass-Independent Impedance Control for RFSEA
Using a Linkage Arm", IEEE Access 7 (2019), Section III-A and Table 1.

Derivation (the printed state matrix (6) is garbled, see
``docs/readme/paper_errata.md``; this is the model derived from (1)-(2))
-----------------------------------------------------------------------
The motor and ball screw ride on the spring (the *spring side*, mass M_s,
deflection x_s); the nut drives the load (position x_l). The screw closes

    x_l = x_s + theta_m / N_m                                             (2)

Let F_trans be the axial force the nut exerts on the spring side (the sign
that rows 1 and 3 of (1) use). Newton's third law puts -F_trans on the load:

    M_s x_s'' + B_s x_s' + K_s x_s = F_trans                        (1a)
    M_l x_l'' + B_l x_l'          = -F_trans + F_ext                (1b)
    J_m theta_m'' + B_m theta_m'  = tau_m + N_m^-1 F_trans          (1c)

The printed (1b) has ``+F_trans``: with one symbol for one internal force
that violates action = reaction (the screw would create energy); the sign
above is the only one for which the power the screw takes from the motor,
-N_m^-1 F_trans theta_m', equals the power it delivers, -F_trans (x_l' - x_s').

Eliminating theta_m = N_m (x_l - x_s) and F_trans (from (1c)) gives, with the
reflected motor inertia M_r = N_m^2 J_m (Table 1: 551 kg) and damping
B_r = N_m^2 B_m (19 010 N s/m),

    [M_s + M_r   -M_r    ] [x_s'']   [B_s + B_r  -B_r     ] [x_s']   [K_s 0] [x_s]   [-N_m 0] [tau_m]
    [-M_r        M_l+M_r ] [x_l''] + [-B_r       B_l + B_r] [x_l'] + [0   0] [x_l] = [ N_m 1] [F_ext]

which is (4)-(5) with x = [x_s, x_s', x_l, x_l'] (:func:`rfsea_ss`). The
printed C of (6) selects x_s'; for y = [x_s, x_l] of (5) it must select x_s
and x_l.

The force the spring reports is the force on the load, ``F_s = -K_s x_s``
(static (1a): K_s x_s = F_trans). With the load locked (x_l' = 0: our bench
set-up for Fig. 4's force step; the paper does not describe it), (1a)+(1c) collapse to

    (M_r + M_s) x_s'' + (B_r + B_s) x_s' + K_s x_s = -N_m tau_m

so the force plant from the commanded actuator force F_m = N_m tau_m to F_s is

    P_n(s) = F_s / F_m = K_n / (M_n s^2 + B_n s + K_n),                    (8)
    M_n = N_m^2 J_m + M_s,  B_n = N_m^2 B_m + B_s,  K_n = K_s.             (9)

This is (8)-(9) with the undefined factor ``N_m k_tau rho + eta^-1`` equal to
1: here the input is the commanded *force* F_m (torque constant and drive gain
already applied), so nothing else scales it (:func:`force_plant_tf`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Dict, List, Tuple

import numpy as np

Array = np.ndarray
G_ACC = 9.81  #: gravitational acceleration g [m/s^2]


@dataclass(frozen=True)
class RFSEAParams:
    """Nominal RFSEA parameters (Table 1) and the controller sample time.

    Attributes
    ----------
    J_m : float
        Motor + pulley + screw inertia, motor frame [kg m^2]. Table 1: 0.62e-5.
    B_m : float
        Motor viscous damping [N m s/rad]. Table 1: 2.14e-4.
    M_s : float
        Spring-side (motor housing) mass [kg]. Table 1: 1.6.
    B_s : float
        Spring-side damping [N s/m]. Table 1: 200.
    K_s : float
        Spring stiffness, two pre-compressed springs [N/m]. Table 1: 166712.
    N_m : float
        Ball-screw reduction theta_m / x of (2) [rad/m]. Table 1: 9425 ((3) gives it as
        F_l / tau_m = 2 pi N_pulley eta / l_lead, with the efficiency eta; taken as 1 here).
    B_l : float
        Load-part damping at the nut [N s/m]. Table 1: 170.
    T_s : float
        Controller sample time [s]. Not printed in the paper; 1 kHz chosen
        (see docs/readme/rfsea_plant_kalman_force.md).

    Examples
    --------
    >>> p = RFSEAParams()
    >>> round(p.M_r), round(p.B_r)        # reflected inertia [kg], damping [N s/m]
    (551, 19010)
    >>> round(p.omega_n / (2 * np.pi), 2)  # locked-load force-plant mode [Hz]
    2.77
    """

    J_m: float = 0.62e-5
    B_m: float = 2.14e-4
    M_s: float = 1.6
    B_s: float = 200.0
    K_s: float = 166712.0
    N_m: float = 9425.0
    B_l: float = 170.0
    T_s: float = 1.0e-3

    def as_dict(self) -> Dict[str, float]:
        return asdict(self)

    @property
    def M_r(self) -> float:
        """Reflected motor inertia N_m^2 J_m [kg]."""
        return self.N_m**2 * self.J_m

    @property
    def B_r(self) -> float:
        """Reflected motor damping N_m^2 B_m [N s/m]."""
        return self.N_m**2 * self.B_m

    @property
    def M_n(self) -> float:
        """M_n = N_m^2 J_m + M_s [kg], eq. (9) as derived."""
        return self.M_r + self.M_s

    @property
    def B_n(self) -> float:
        """B_n = N_m^2 B_m + B_s [N s/m], eq. (9) as derived."""
        return self.B_r + self.B_s

    @property
    def K_n(self) -> float:
        """K_n = K_s [N/m], eq. (9)."""
        return self.K_s

    @property
    def omega_n(self) -> float:
        """Natural frequency of P_n, sqrt(K_n / M_n) [rad/s]."""
        return float(np.sqrt(self.K_n / self.M_n))


def force_plant_tf(p: RFSEAParams) -> Tuple[Array, Array]:
    """P_n(s) = F_s / F_m, eqs. (8)-(9) as derived, as (num, den) in descending powers of s.

    Examples
    --------
    >>> num, den = force_plant_tf(RFSEAParams())
    >>> float(num[-1] / den[-1])     # unit DC gain
    1.0
    """
    return np.array([p.K_n]), np.array([p.M_n, p.B_n, p.K_n])


def rfsea_ss(p: RFSEAParams, M_l: float) -> Tuple[Array, Array, Array, Array]:
    """Continuous state space (4)-(5), derived from (1)-(2) (replaces the garbled (6)).

    x = [x_s, x_s', x_l, x_l'] (m, m/s), u = [tau_m, F_ext] (N m, N),
    y = [x_s, x_l] (m). ``M_l`` is the load mass at the nut [kg] (Table 1 lists
    0/2.5/5/7.5 kg); M_l = 0 is allowed (the mass matrix stays regular).

    Examples
    --------
    >>> A, B, C, D = rfsea_ss(RFSEAParams(), 0.0)
    >>> A.shape, B.shape, C.shape
    ((4, 4), (4, 2), (2, 4))
    >>> bool(np.all(np.linalg.eigvals(A).real <= 1e-9))
    True
    """
    if M_l < 0.0:
        raise ValueError(f"rfsea_ss: M_l = {M_l} kg is negative: expected M_l >= 0")
    Mr, Br = p.M_r, p.B_r
    M = np.array([[p.M_s + Mr, -Mr], [-Mr, M_l + Mr]])
    Cd = np.array([[p.B_s + Br, -Br], [-Br, p.B_l + Br]])
    K = np.array([[p.K_s, 0.0], [0.0, 0.0]])
    F = np.array([[-p.N_m, 0.0], [p.N_m, 1.0]])
    Minv = np.linalg.inv(M)
    A2 = np.zeros((4, 4))
    A2[0:2, 2:4] = np.eye(2)
    A2[2:4, 0:2] = -Minv @ K
    A2[2:4, 2:4] = -Minv @ Cd
    B2 = np.zeros((4, 2))
    B2[2:4, :] = Minv @ F
    # reorder [x_s, x_l, x_s', x_l'] -> [x_s, x_s', x_l, x_l']
    P = np.zeros((4, 4))
    P[0, 0] = P[1, 2] = P[2, 1] = P[3, 3] = 1.0
    A = P @ A2 @ P.T
    B = P @ B2
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return A, B, C, np.zeros((2, 2))


def rfsea_nominal_specs() -> List:
    """ParamSpec list for the nominal RFSEA model, ``nominal.<symbol>`` (Table 1).

    Examples
    --------
    >>> [s.name for s in rfsea_nominal_specs()][:3]
    ['nominal.J_m', 'nominal.B_m', 'nominal.M_s']
    """
    from sea_control.params import ParamSpec

    d = RFSEAParams()
    return [
        ParamSpec("nominal.J_m", d.J_m, "J_m: motor-part inertia (Table 1)", "kg m^2", 1e-9, 1e-2, read_only=True, min_exclusive=True),
        ParamSpec("nominal.B_m", d.B_m, "B_m: motor-part damping (Table 1)", "N m s/rad", 0.0, 1.0, read_only=True),
        ParamSpec("nominal.M_s", d.M_s, "M_s: spring-part mass (Table 1)", "kg", 0.0, 100.0, read_only=True),
        ParamSpec("nominal.B_s", d.B_s, "B_s: spring-part damping (Table 1)", "N s/m", 0.0, 1e5, read_only=True),
        ParamSpec("nominal.K_s", d.K_s, "K_s: spring stiffness, 2 x 83.4 N/mm (Table 1)", "N/m", 1e3, 1e8, read_only=True),
        ParamSpec("nominal.N_m", d.N_m, "N_m: ball-screw reduction theta_m / x, (2) (Table 1)", "rad/m", 1.0, 1e6, read_only=True),
        ParamSpec("nominal.B_l", d.B_l, "B_l: load-part damping (Table 1)", "N s/m", 0.0, 1e5, read_only=True),
        ParamSpec("nominal.T_s", d.T_s, "T_s: controller sample time (not printed; 1 kHz chosen)", "s", 1e-5, 0.05, read_only=True, min_exclusive=True),
    ]


def params_from(values: Dict[str, float]) -> RFSEAParams:
    """RFSEAParams from a resolved dict holding ``nominal.*`` keys.

    >>> params_from({"nominal.K_s": 160000.0}).K_s
    160000.0
    """
    from sea_control.params import dataclass_from

    return dataclass_from(RFSEAParams, values)
