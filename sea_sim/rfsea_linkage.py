"""True (imperfect) RFSEA + linkage-arm plant, paper 000, eqs. (1)-(2), (14)-(18).

Generalised coordinates q = [x_s, theta] (spring deflection [m], arm angle
[rad], positive downwards). The motor angle follows from the screw, (2) with
the linkage: theta_m = N_m (L(theta) - L_0 - x_s). With the screw's relative
velocity u = f(phi) theta' - x_s' (so theta_m' = N_m u, Jacobian j = [-1, f])
the kinetic energy is T = 1/2 M_s x_s'^2 + 1/2 M_r u^2 + 1/2 J theta'^2
(M_r = N_m^2 J_m, J = J_a + m r_c^2 + m rho^2 / 2) and Lagrange gives

    (diag(M_s, J) + M_r j j^T) q'' = Q - M_r j f'(phi) theta'^2
    Q = N_m (tau_m - B_m theta_m' - tau_f) j + [-K_s x_s - B_s x_s', m g r_c cos(theta + beta) - B_l f^2 theta']

``tau_f`` is the Coulomb friction of motor and ball screw, solved implicitly
each substep (it sticks exactly instead of chattering). The spring measures
F_s = -K_s x_s; the force on the arm's rod end is F_l = -F_trans with
F_trans = M_s x_s'' + B_s x_s' + K_s x_s (1a), so the spring misses the
spring side's inertia and damping.

Effects the estimators' model (18) lacks, each switchable in ``plant_sim``:
the spring-side mass M_s (``effects.spring_side_mass``), motor and screw
friction (``effects.motor_friction``, ``effects.screw_friction``, the latter
load dependent), the load's centre-of-mass offset (``effects.com_offset``:
radius r + dr, angle offset beta, disc inertia), plus parameter mismatch
(``mismatch.*``), encoder quantisation and noise, the 897.2 N force limit and
the motor torque limit, a command latency of ``latency_samples``, a spring
hard stop and actuator end stops at the stroke limits L_min, L_max.
Sample timing per docs/ARCHITECTURE.md: ``measure()`` then ``step(u_k)``; u_k
takes effect over [t_{k+d}, t_{k+d+1}).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Deque, Dict, Mapping, Optional

import numpy as np

from sea_control.core.linkage import G_ACC, LinkageGeometry, geometry_from, linkage_specs
from sea_control.core.rfsea_model import RFSEAParams, params_from, rfsea_nominal_specs
from sea_control.params import ParamError, ParamSpec, ParamTable

F_MAX_PAPER = 897.2  #: maximum force output [N] (Section II)
_MIS = ("K_s", "J_m", "B_m", "M_s", "B_s", "B_l", "k_tau", "J_a", "r", "l2")
_MIS_DEFAULT = {"K_s": 0.02, "J_m": 0.04, "B_m": -0.05, "M_s": 0.05, "B_s": 0.10, "B_l": 0.10,
                "k_tau": -0.03, "J_a": 0.05, "r": 0.01, "l2": 0.005}


def _check_load(v: Mapping[str, Any]) -> Optional[str]:
    t, m = v["load.times"], v["load.masses"]
    if len(t) != len(m) or not t:
        return f"load.times has {len(t)} entries and load.masses {len(m)}: expected the same non-zero number"
    if any(b < a for a, b in zip(t, t[1:])):
        return f"load.times = {t} must be non-decreasing"
    return None


def _check_geometry(v: Mapping[str, Any]) -> Optional[str]:
    r = geometry_from(v).validate()
    if r:
        return "nominal " + r
    g = _true_geometry(v)
    r = g.validate()
    if r:
        return "true (nominal x (1 + mismatch)) " + r
    lo, hi = g.theta_range()
    if not lo < v["theta_0"] < hi:
        return f"theta_0 = {v['theta_0']} rad is outside the arm range ({lo:.3f}, {hi:.3f}) rad"
    return None


def plant_table() -> ParamTable:
    """Parameters of the true plant, section ``plant_sim``.

    Examples
    --------
    >>> t = plant_table()
    >>> t.validate_one("load.masses", [2.5, -1.0])
    'plant_sim.load.masses = -1.0 is out of range: expected 0 <= load.masses <= 200 kg'
    """
    S = ParamSpec
    specs = list(rfsea_nominal_specs()) + list(linkage_specs())
    specs += [S(f"mismatch.{k}", _MIS_DEFAULT[k], f"true {k} = nominal x (1 + mismatch.{k})", "", -0.5, 0.5)
              for k in _MIS]
    specs += [
        S("load.times", [0.0], "times of the load-mass events (the mass holds until the next)", "s", 0.0, 1e6),
        S("load.masses", [0.0], "load masses M_l at those times (Table 1: 0/2.5/5/7.5)", "kg", 0.0, 200.0),
        S("load.disc_radius", 0.05, "radius rho of the disc-type load (inertia m rho^2/2)", "m", 0.0, 1.0),
        S("com.dr", 0.01, "radial offset of the load's centre of mass from r", "m", -0.5, 0.5),
        S("com.beta", 0.03, "angular offset beta of the load's centre of mass", "rad", -1.0, 1.0),
        S("effects.spring_side_mass", True, "include the spring-side mass M_s (not in (18))"),
        S("effects.screw_friction", True, "include ball-screw Coulomb + load-dependent friction"),
        S("effects.com_offset", True, "include the load centre-of-mass offset and disc inertia"),
        S("effects.motor_friction", True, "include motor Coulomb friction"),
        S("effects.quantisation", True, "quantise both encoders"),
        S("effects.noise", True, "add seeded encoder noise"),
        S("friction.tau_c_motor", 1.0e-4, "motor Coulomb friction torque", "N m", 0.0, 0.1),
        S("friction.F_c_screw", 1.05, "ball-screw Coulomb friction at the nut", "N", 0.0, 100.0),
        S("friction.mu_screw", 0.03, "ball-screw friction per unit axial force (efficiency loss)", "", 0.0, 0.5),
        S("friction.static_ratio", 1.2, "static / Coulomb friction ratio", "", 1.0, 3.0),
        S("spring_encoder.counts_per_rev", 20000, "spring encoder counts per rev after interpolation", "", 1, 10**7),
        S("spring_encoder.m_per_rev", F_MAX_PAPER / 166712.0, "spring deflection per encoder rev (full 897.2 N range)", "m", 1e-6, 1.0),
        S("spring_encoder.noise_counts", 0.3, "spring encoder noise (interpolation error), std", "counts", 0.0, 100.0),
        S("motor_encoder.counts_per_rev", 4096, "motor encoder counts per rev (1024 lines x 4)", "", 1, 10**7),
        S("motor_encoder.noise_counts", 0.0, "motor encoder noise, std", "counts", 0.0, 100.0),
        S("F_max", F_MAX_PAPER, "limit of the commanded actuator force N_m tau_m (Section II)", "N", 1.0, 1e5),
        S("tau_m_max", 0.12, "motor (drive) torque limit", "N m", 1e-4, 10.0),
        S("stop_ratio", 1.1, "spring hard stop at stop_ratio x F_max / K_s deflection", "", 1.0, 10.0),
        S("latency_samples", 1, "command latency d (u_k applies over [t_{k+d}, t_{k+d+1}))", "samples", 1, 100, read_only=True),
        S("substeps", 10, "internal integration steps per T_s", "", 1, 1000, read_only=True),
        S("arm_locked", False, "clamp the arm (load locked: our set-up for Fig. 4's force step)", read_only=True),
        S("theta_0", 0.0, "initial arm angle (positive down)", "rad", -math.pi, math.pi),
        S("init_hold", True, "the drive held the arm before t = 0 (latency FIFO starts at the holding torque)"),
    ]
    return ParamTable("plant_sim", specs, checks=(_check_load, _check_geometry))


def _true_geometry(v: Mapping[str, Any]) -> LinkageGeometry:
    g = geometry_from(v)
    d = g.as_dict()
    d["l2"] = g.l2 * (1.0 + v["mismatch.l2"])
    d["r"] = g.r * (1.0 + v["mismatch.r"])
    d["J_a"] = g.J_a * (1.0 + v["mismatch.J_a"])
    return LinkageGeometry(**d)


@dataclass(frozen=True)
class RFSEAMeasurement:
    """What the RFSEA driver publishes at t_k.

    Attributes
    ----------
    t : float
        Sample time [s].
    theta_m : float
        Motor encoder angle, homed at theta = 0 [rad].
    x_s : float
        Spring deflection from the spring encoder [m].
    F_s : float
        Spring force on the load, -K_s(nominal) x_s [N] (driver calibration).
    tau_m : float
        Motor torque command in effect over [t_k, t_{k+1}) after the limits [N m].
    saturated : bool
        True if that command hit F_max or tau_m_max.
    """

    t: float
    theta_m: float
    x_s: float
    F_s: float
    tau_m: float
    saturated: bool


class RFSEAPlant:
    """RFSEA with linkage arm: true parameters, unmodelled effects, sensors.

    Parameters
    ----------
    params : dict
        Resolved ``plant_sim`` values (``plant_table().resolve(...)``); missing keys take defaults.
    seed : int
        Seed of the encoder noise.

    Examples
    --------
    >>> p = RFSEAPlant({"theta_0": 0.2, "load.masses": [2.5]}, seed=1)
    >>> m = p.measure()
    >>> round(m.t, 3), abs(m.x_s - p.truth()["x_s"]) < 1e-6
    (0.0, True)
    >>> for _ in range(100):
    ...     p.step(p.measure().tau_m)        # hold the initial torque for 0.1 s
    >>> round(p.truth()["t"], 3)
    0.1
    >>> round(p.true.K_s / p.nominal.K_s, 3)          # default mismatch +2 %
    1.02
    """

    def __init__(self, params: Optional[Mapping[str, Any]] = None, seed: int = 0) -> None:
        self.table = plant_table()
        self.params: Dict[str, Any] = self.table.resolve(dict(params or {}))
        self.seed = int(seed)
        self._configure()
        self.reset()

    # --- configuration ----------------------------------------------------------
    def _configure(self) -> None:
        v = self.params
        self.nominal: RFSEAParams = params_from(v)
        self.geometry_nominal: LinkageGeometry = geometry_from(v)
        n, mis, eff = self.nominal, (lambda k: 1.0 + v[f"mismatch.{k}"]), v
        self.T_s = n.T_s
        self.g = _true_geometry(v)
        self.K_s, self.J_m, self.B_m = n.K_s * mis("K_s"), n.J_m * mis("J_m"), n.B_m * mis("B_m")
        self.M_s = n.M_s * mis("M_s") if eff["effects.spring_side_mass"] else 0.0
        self.B_s, self.B_l, self.N_m = n.B_s * mis("B_s"), n.B_l * mis("B_l"), n.N_m
        self.k_tau = mis("k_tau")
        self.M_r = self.N_m**2 * self.J_m
        self.tau_c = v["friction.tau_c_motor"] if eff["effects.motor_friction"] else 0.0
        self.F_c_screw = v["friction.F_c_screw"] if eff["effects.screw_friction"] else 0.0
        self.mu_screw = v["friction.mu_screw"] if eff["effects.screw_friction"] else 0.0
        com = eff["effects.com_offset"]
        self.r_c = self.g.r + (v["com.dr"] if com else 0.0)
        self.beta = v["com.beta"] if com else 0.0
        self.rho = v["load.disc_radius"] if com else 0.0
        self.h = self.T_s / v["substeps"]
        self.dx_s = v["spring_encoder.m_per_rev"] / v["spring_encoder.counts_per_rev"]
        self.dth_m = 2.0 * math.pi / v["motor_encoder.counts_per_rev"]
        self.x_stop = v["stop_ratio"] * v["F_max"] / self.K_s
        self.tau_lim = min(v["tau_m_max"], v["F_max"] / self.N_m)
        self.locked = bool(v["arm_locked"])
        #: the true model parameters (nominal x (1 + mismatch), effects applied); geometry in ``self.g``
        self.true = RFSEAParams(J_m=self.J_m, B_m=self.B_m, M_s=self.M_s, B_s=self.B_s, K_s=self.K_s,
                                N_m=self.N_m, B_l=self.B_l, T_s=self.T_s)
        self.true_geometry = self.g

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate ``changes`` (ParamError with the reason, nothing changed), then apply."""
        for k in changes:
            if k in self.table and self.table[k].read_only:
                raise ParamError(f"plant_sim.{k} is read-only: it cannot change while running")
        new = self.table.resolve(dict(changes), base=self.params)
        self.params = new
        self._configure()

    def set_load(self, m: float) -> None:
        """Set the load mass now [kg] (overrides the schedule until its next event)."""
        if not (isinstance(m, (int, float)) and math.isfinite(m) and m >= 0.0):
            raise ParamError(f"plant_sim.set_load: m = {m!r} kg: expected a finite mass >= 0")
        self.m = float(m)

    def _scheduled_mass(self, t: float) -> float:
        times, masses = self.params["load.times"], self.params["load.masses"]
        m = masses[0]
        for ti, mi in zip(times, masses):
            if t + 1e-12 >= ti:
                m = mi
        return float(m)

    def reset(self) -> None:
        """Initial state: arm at theta_0 at rest, spring holding the load statically."""
        self.rng = np.random.default_rng(self.seed)
        self.k = 0
        self.m = self._scheduled_mass(0.0)
        self._next_event = 1
        self.th, self.vth = float(self.params["theta_0"]), 0.0
        phi = self.th - self.g.alpha_0
        f = self._f(phi)
        F_l0 = -self.m * G_ACC * self.r_c * math.cos(self.th + self.beta) / f   # holds the arm, (31)
        self.xs, self.vs = -F_l0 / self.K_s, 0.0            # F_trans = -F_l = K_s x_s at rest
        self.L_fixed = self._L(phi)
        tau0 = -(self.K_s * self.xs) / self.N_m / self.k_tau if self.params["init_hold"] else 0.0
        d = self.params["latency_samples"]
        self.fifo: Deque[float] = deque([tau0] * d, maxlen=d)
        self.acc = (0.0, 0.0)
        self.F_trans = self.K_s * self.xs
        self.tau_applied = self._limit(tau0)[0]

    # --- kinematics -------------------------------------------------------------
    def _L(self, phi: float) -> float:
        g = self.g
        return math.sqrt(g.l1 * g.l1 + g.l2 * g.l2 - 2.0 * g.l1 * g.l2 * math.cos(phi))

    def _f(self, phi: float) -> float:
        return self.g.l1 * self.g.l2 * math.sin(phi) / self._L(phi)

    def _limit(self, tau: float) -> tuple:
        if not math.isfinite(tau):
            raise ParamError(f"plant_sim.step: tau_m_cmd = {tau!r} is not finite")
        if abs(tau) > self.tau_lim:
            return math.copysign(self.tau_lim, tau), True
        return tau, False

    # --- per-sample interface ---------------------------------------------------
    def theta_m_true(self) -> float:
        return self.N_m * (self._L(self.th - self.g.alpha_0) - self.g.L_0 - self.xs)

    def measure(self) -> RFSEAMeasurement:
        """Sampled, quantised, noisy encoders at t_k."""
        v = self.params
        th_m, xs = self.theta_m_true(), self.xs
        if v["effects.noise"]:
            th_m += self.rng.normal() * v["motor_encoder.noise_counts"] * self.dth_m
            xs += self.rng.normal() * v["spring_encoder.noise_counts"] * self.dx_s
        if v["effects.quantisation"]:
            th_m = round(th_m / self.dth_m) * self.dth_m
            xs = round(xs / self.dx_s) * self.dx_s
        tau, sat = self._limit(self.fifo[0])
        return RFSEAMeasurement(self.k * self.T_s, th_m, xs, -self.nominal.K_s * xs, tau, sat)

    def step(self, tau_m_cmd: float, tau_ext: float = 0.0) -> None:
        """Integrate [t_k, t_{k+1}) with the command from ``latency_samples`` ago; queue ``tau_m_cmd``."""
        self._limit(float(tau_m_cmd))        # reject a non-finite command before anything changes
        tau, _ = self._limit(float(self.fifo[0]))
        self.fifo.append(float(tau_m_cmd))  # maxlen d: drops the applied one
        self.tau_applied = tau
        tau_eff = tau * self.k_tau
        for _ in range(self.params["substeps"]):
            self._substep(tau_eff, tau_ext)
        if not (math.isfinite(self.xs) and math.isfinite(self.th) and abs(self.xs) < 100.0 * self.x_stop):
            # the explicit substep is unstable for these parameters (e.g. a reflected damping N_m^2 B_m
            # that empties the motor mode within one substep h): a reason, not NaN further on
            raise ParamError(
                f"plant_sim: the simulation diverged at t = {self.k * self.T_s:.4g} s (x_s = {self.xs:.3g} m): the "
                f"substep h = T_s/substeps = {self.h:.3g} s is too coarse for these parameters (reflected damping "
                f"N_m^2 B_m = {self.N_m ** 2 * self.B_m:.3g} N s/m on N_m^2 J_m = {self.M_r:.3g} kg, K_s = {self.K_s:.3g} N/m): "
                f"expected h N_m^2 B_m / (N_m^2 J_m) well below 2; raise plant_sim.substeps or check nominal.* and mismatch.*")
        self.k += 1
        t = self.k * self.T_s
        times = self.params["load.times"]
        while self._next_event < len(times) and t + 1e-12 >= times[self._next_event]:
            self.m = float(self.params["load.masses"][self._next_event])
            self._next_event += 1

    def _substep(self, tau: float, tau_ext: float) -> None:
        h, N, Mr = self.h, self.N_m, self.M_r
        xs, vs = self.xs, self.vs
        Qs = -self.K_s * xs - self.B_s * vs
        if abs(xs) > self.x_stop:                       # spring hard stop (10 x K_s)
            Qs -= 10.0 * self.K_s * (xs - math.copysign(self.x_stop, xs))
        tau_f_max = self.tau_c + (self.F_c_screw + self.mu_screw * abs(self.F_trans)) / N
        if self.locked:
            u = -vs
            Mss = self.M_s + Mr
            a_free = (Qs - N * (tau - self.B_m * N * u)) / Mss     # j = [-1]
            G = N * N / Mss
            om_free = N * u - h * N * a_free
            lim = tau_f_max * (self.params["friction.static_ratio"] if abs(N * u) < 1e-9 else 1.0)
            tau_f = max(-lim, min(lim, om_free / (h * G))) if lim > 0.0 else 0.0
            a_s = a_free + N * tau_f / Mss
            self.vs = vs + h * a_s
            self.xs = xs + h * self.vs
            self.acc = (a_s, 0.0)
            self.F_trans = self.M_s * a_s + self.B_s * self.vs + self.K_s * self.xs
            return
        th, vth, g = self.th, self.vth, self.g
        phi = th - g.alpha_0
        cph, sph = math.cos(phi), math.sin(phi)
        L = math.sqrt(g.l1 * g.l1 + g.l2 * g.l2 - 2.0 * g.l1 * g.l2 * cph)
        f = g.l1 * g.l2 * sph / L
        fp = (g.l1 * g.l2 * cph - f * f) / L
        u = f * vth - vs
        m = self.m
        J = g.J_a + m * (self.r_c * self.r_c + 0.5 * self.rho * self.rho)
        Qth = m * G_ACC * self.r_c * math.cos(th + self.beta) - self.B_l * f * f * vth + tau_ext
        if L > g.L_max or L < g.L_min:                   # actuator end stops (stroke limits)
            dL = L - (g.L_max if L > g.L_max else g.L_min)
            Qth -= f * (1.0e6 * dL + 2.0e3 * f * vth)
        gm = N * (tau - self.B_m * N * u) - Mr * fp * vth * vth   # scalar multiplying j
        # M = [[M_s + Mr, -Mr f], [-Mr f, J + Mr f^2]]
        m11, m12, m22 = self.M_s + Mr, -Mr * f, J + Mr * f * f
        det = m11 * m22 - m12 * m12
        r1, r2 = Qs - gm, Qth + gm * f                     # Q + gm * j, j = [-1, f]
        a1 = (m22 * r1 - m12 * r2) / det
        a2 = (m11 * r2 - m12 * r1) / det
        # friction tau_f on theta_m: generalised force -N tau_f j; Minv j:
        w1 = (m22 * -1.0 - m12 * f) / det
        w2 = (m11 * f - m12 * -1.0) / det
        G = N * N * (-w1 + f * w2)                         # N^2 j^T M^-1 j
        om_free = N * (f * (vth + h * a2) - (vs + h * a1))
        lim = tau_f_max * (self.params["friction.static_ratio"] if abs(N * u) < 1e-9 else 1.0)
        tau_f = max(-lim, min(lim, om_free / (h * G))) if lim > 0.0 else 0.0
        a1 -= N * tau_f * w1
        a2 -= N * tau_f * w2
        self.vs, self.vth = vs + h * a1, vth + h * a2
        self.xs, self.th = xs + h * self.vs, th + h * self.vth
        self.acc = (a1, a2)
        self.F_trans = self.M_s * a1 + self.B_s * self.vs + self.K_s * self.xs

    def truth(self) -> Dict[str, float]:
        """The simulation's true state at t_k (SI units)."""
        phi = self.th - self.g.alpha_0
        f = self._f(phi)
        a_s, a_th = self.acc
        fp = (self.g.l1 * self.g.l2 * math.cos(phi) - f * f) / self._L(phi)
        u, u_dot = f * self.vth - self.vs, f * a_th + fp * self.vth**2 - a_s
        tau_g = self.m * G_ACC * self.r_c * math.cos(self.th + self.beta)
        return {
            "t": self.k * self.T_s, "theta": self.th, "theta_dot": self.vth, "theta_ddot": a_th,
            "x_s": self.xs, "x_s_dot": self.vs, "x_s_ddot": a_s,
            "theta_m": self.theta_m_true(), "theta_m_dot": self.N_m * u, "theta_m_ddot": self.N_m * u_dot,
            "x_l": self._L(phi) - self.g.L_0, "x_l_dot": f * self.vth, "x_l_ddot": f * a_th + fp * self.vth**2,
            "m_true": self.m, "F_trans": self.F_trans, "F_l": -self.F_trans, "F_s": -self.K_s * self.xs,
            "tau_L": -f * self.F_trans, "tau_g": tau_g, "f": f, "tau_m": self.tau_applied,
        }
