"""Linkage-arm kinematics and gravity, paper 000, eqs. (14)-(19) and (31), with errata.

The RFSEA pulls/pushes between a frame pivot and a point on the arm. The
frame pivot sits at distance ``l1`` from the arm pivot, the actuator's rod end
at ``l2`` along the arm, and the load's centre of mass at ``r``. ``phi`` is the
angle at the arm pivot between the two, so the actuator length is (law of
cosines)

    L(phi) = sqrt(l1^2 + l2^2 - 2 l1 l2 cos(phi))                          (errata of (19))

and the actuator displacement read by the encoders is x_l = L - L_0, with
L_0 = L at the arm angle theta = 0 (encoders homed with the arm horizontal and
the spring unloaded). The virtual-work transmission (14)-(15), with the
misprinted numerator of (15) corrected (errata),

    tau_L = f(phi) F_l,   f(phi) = dL/dphi = l1 l2 sin(phi) / L(phi)       (14), (15)

The printed (19) is inconsistent (its arccos term *is* phi); here the arm
angle is ``theta = phi + alpha_0``. With the frame pivot above the arm pivot
and alpha_0 = -pi/2, theta is the arm angle from horizontal, **positive
downwards**: that is the sign in which (16)-(18) hold as printed,

    J_a theta'' = tau_L + tau_g,  tau_g = r m g cos(theta)                 (16), (17)
    tau_L = J_a theta'' - r m g cos(theta)                                 (18)

and the actuator holds the load in tension (F_l < 0). At rest (18) gives
tau_L = -tau_g, so the force that holds the arm is F_l = -f(phi)^-1 tau_g;
the printed (31) drops this sign (it writes F_l = f^-1 tau_g).

The geometry is not printed in the paper: the defaults of
:class:`LinkageGeometry` are plausible values of our choice (README).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, List, Mapping, Optional, Tuple

G_ACC = 9.81  #: gravitational acceleration g [m/s^2]


@dataclass(frozen=True)
class LinkageGeometry:
    """Linkage-arm geometry (Fig. 5(b)); values are our choice, not the paper's.

    Attributes
    ----------
    l1 : float
        Arm pivot to actuator frame pivot [m]. Default 0.20.
    l2 : float
        Arm pivot to actuator rod end, along the arm [m]. Default 0.05.
    r : float
        Arm pivot to load centre of mass, eq. (17) [m]. Default 0.20.
    alpha_0 : float
        Offset theta = phi + alpha_0 [rad]. Default -pi/2 (frame pivot above the arm pivot).
    J_a : float
        Arm inertia about its pivot, without load [kg m^2], eq. (16). Default 0.02.
    L_min, L_max : float
        Actuator closed length and fully extended length [m]. Default 0.16, 0.245
        (85 mm stroke, arm range about -58 .. +61 deg).

    Examples
    --------
    >>> g = LinkageGeometry()
    >>> g.validate() is None
    True
    >>> round(g.L_0, 4), round(f_phi(phi_of_theta(0.0, g), g), 4)   # [m], [m/rad]
    (0.2062, 0.0485)
    """

    l1: float = 0.20
    l2: float = 0.05
    r: float = 0.20
    alpha_0: float = -math.pi / 2
    J_a: float = 0.02
    L_min: float = 0.16
    L_max: float = 0.245

    def as_dict(self) -> Dict[str, float]:
        return asdict(self)

    @property
    def L_0(self) -> float:
        """Actuator length at theta = 0, the encoders' home [m]."""
        return actuator_length(phi_of_theta(0.0, self), self)

    def theta_range(self) -> Tuple[float, float]:
        """Arm-angle range [rad] reached over the actuator stroke [L_min, L_max]."""
        return (phi_of_length(self.L_min, self) + self.alpha_0, phi_of_length(self.L_max, self) + self.alpha_0)

    def validate(self) -> Optional[str]:
        """Reason this geometry cannot close or cannot be driven, or None.

        Examples
        --------
        >>> "cannot close" in LinkageGeometry(l1=0.05, l2=0.05).validate()
        True
        """
        for name in ("l1", "l2", "r", "J_a", "L_min", "L_max"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                return f"{name} = {v!r} must be a positive finite number"
        if self.L_min >= self.L_max:
            return f"L_min = {self.L_min} m >= L_max = {self.L_max} m: expected a positive stroke"
        lo, hi = abs(self.l1 - self.l2), self.l1 + self.l2
        if not (lo < self.L_min and self.L_max < hi):
            return (f"the actuator stroke [{self.L_min:g}, {self.L_max:g}] m does not fit the triangle "
                    f"with l1 = {self.l1:g}, l2 = {self.l2:g} m: the linkage cannot close; expected "
                    f"{lo:g} < L_min < L_max < {hi:g} m")
        phi0 = phi_of_theta(0.0, self)
        if not (0.0 < phi0 < math.pi):
            return f"theta = 0 gives phi = {phi0:.3f} rad outside (0, pi): the arm cannot reach horizontal (check alpha_0)"
        L0 = actuator_length(phi0, self)
        if not (self.L_min <= L0 <= self.L_max):
            return f"theta = 0 needs actuator length {L0:.4f} m, outside the stroke [{self.L_min:g}, {self.L_max:g}] m"
        return None


# --- kinematics (scalar, math-only: called per sample) ------------------------
def actuator_length(phi: float, g: LinkageGeometry) -> float:
    """L(phi) = sqrt(l1^2 + l2^2 - 2 l1 l2 cos phi) [m] (errata of (19))."""
    return math.sqrt(g.l1 * g.l1 + g.l2 * g.l2 - 2.0 * g.l1 * g.l2 * math.cos(phi))


def phi_of_length(L: float, g: LinkageGeometry) -> float:
    """phi(L) = arccos((l1^2 + l2^2 - L^2) / (2 l1 l2)) [rad]; raises ValueError if it cannot close.

    >>> round(phi_of_length(actuator_length(1.0, LinkageGeometry()), LinkageGeometry()), 12)
    1.0
    """
    c = (g.l1 * g.l1 + g.l2 * g.l2 - L * L) / (2.0 * g.l1 * g.l2)
    if not -1.0 <= c <= 1.0:
        raise ValueError(f"actuator length L = {L:.6g} m cannot close the linkage: expected {abs(g.l1 - g.l2):g} <= L <= {g.l1 + g.l2:g} m")
    return math.acos(c)


def phi_of_theta(theta: float, g: LinkageGeometry) -> float:
    """phi = theta - alpha_0 [rad]."""
    return theta - g.alpha_0


def f_phi(phi: float, g: LinkageGeometry) -> float:
    """Transmission f(phi) = dL/dphi = l1 l2 sin(phi) / L(phi) [m/rad], eq. (15) corrected."""
    return g.l1 * g.l2 * math.sin(phi) / actuator_length(phi, g)


def df_dphi(phi: float, g: LinkageGeometry) -> float:
    """d f / d phi = (l1 l2 cos(phi) - f^2) / L [m/rad^2] (used for theta'' from x_l'').

    >>> g = LinkageGeometry(); h = 1e-6
    >>> abs(df_dphi(1.2, g) - (f_phi(1.2 + h, g) - f_phi(1.2 - h, g)) / (2 * h)) < 1e-8
    True
    """
    L = actuator_length(phi, g)
    f = g.l1 * g.l2 * math.sin(phi) / L
    return (g.l1 * g.l2 * math.cos(phi) - f * f) / L


def theta_of_xl(x_l: float, g: LinkageGeometry) -> float:
    """Arm angle theta(x_l) = phi(L_0 + x_l) + alpha_0 [rad] (errata of (19)).

    >>> g = LinkageGeometry()
    >>> round(theta_of_xl(0.0, g), 12)
    0.0
    """
    return phi_of_length(g.L_0 + x_l, g) + g.alpha_0


def xl_of_theta(theta: float, g: LinkageGeometry) -> float:
    """Actuator displacement x_l(theta) = L(theta - alpha_0) - L_0 [m]."""
    return actuator_length(phi_of_theta(theta, g), g) - g.L_0


def arm_from_actuator(x_l: float, x_l_dot: float, x_l_ddot: float, g: LinkageGeometry) -> Tuple[float, float, float]:
    """(theta, theta', theta'') from (x_l, x_l', x_l''): x_l' = f theta', x_l'' = f theta'' + f' theta'^2.

    Examples
    --------
    >>> g = LinkageGeometry()
    >>> th, thd, thdd = arm_from_actuator(0.0, 0.0485, 0.0, g)
    >>> round(th, 6), round(thd, 2)
    (0.0, 1.0)
    """
    phi = phi_of_length(g.L_0 + x_l, g)
    f = f_phi(phi, g)
    th_dot = x_l_dot / f
    th_ddot = (x_l_ddot - df_dphi(phi, g) * th_dot * th_dot) / f
    return phi + g.alpha_0, th_dot, th_ddot


def tau_g(m: float, theta: float, g: LinkageGeometry) -> float:
    """Gravity torque tau_g = g(m, theta) = r m g cos(theta) [N m], eq. (17).

    >>> round(tau_g(7.5, 0.0, LinkageGeometry()), 4)
    14.715
    """
    return g.r * m * G_ACC * math.cos(theta)


def gravity_ff_force(m_hat: float, theta: float, g: LinkageGeometry) -> float:
    """Actuator force that holds the arm, F_l = -f(phi)^-1 tau_g(m_hat, theta) [N], eq. (31).

    The minus sign follows from (18) at rest (tau_L = -tau_g); (31) as printed
    omits it. Negative = tension.

    >>> round(gravity_ff_force(7.5, 0.0, LinkageGeometry()), 1)
    -303.4
    """
    return -tau_g(m_hat, theta, g) / f_phi(phi_of_theta(theta, g), g)


# --- parameters ----------------------------------------------------------------
_GEOM_DOC = {
    "l1": ("l1: arm pivot to actuator frame pivot (Fig. 5b; our choice)", "m"),
    "l2": ("l2: arm pivot to actuator rod end (Fig. 5b; our choice)", "m"),
    "r": ("r: arm pivot to load centre of mass, eq. (17) (our choice)", "m"),
    "alpha_0": ("alpha_0: theta = phi + alpha_0, eq. (19) corrected (our choice)", "rad"),
    "J_a": ("J_a: arm inertia about the pivot, eq. (16) (our choice)", "kg m^2"),
    "L_min": ("actuator closed length (our choice)", "m"),
    "L_max": ("actuator fully extended length (our choice)", "m"),
}


def linkage_specs(prefix: str = "geometry.") -> List:
    """ParamSpec list ``geometry.*`` for :class:`LinkageGeometry`.

    >>> [s.name for s in linkage_specs()][:2]
    ['geometry.l1', 'geometry.l2']
    """
    from sea_control.params import ParamSpec

    d = LinkageGeometry()
    out = []
    for k, (desc, units) in _GEOM_DOC.items():
        lo, hi = (-math.pi, math.pi) if k == "alpha_0" else (0.0, 10.0)
        out.append(ParamSpec(prefix + k, float(getattr(d, k)), desc, units, lo, hi, read_only=True,
                             min_exclusive=(k != "alpha_0")))
    return out


def geometry_from(values: Mapping[str, Any], prefix: str = "geometry.") -> LinkageGeometry:
    """LinkageGeometry from a dict holding ``geometry.*`` keys (missing keys: defaults)."""
    d = LinkageGeometry().as_dict()
    for k in d:
        if prefix + k in values:
            d[k] = float(values[prefix + k])
    return LinkageGeometry(**d)


def linkage_closes(values: Mapping[str, Any]) -> Optional[str]:
    """Cross-parameter check for a ParamTable holding ``geometry.*``: reason or None.

    >>> linkage_closes({"geometry.l1": 0.05}) is not None
    True
    """
    return geometry_from(values).validate()
