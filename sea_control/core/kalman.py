"""Kalman estimation of motor and spring rate and acceleration, paper 000, eqs. (20)-(22).

Two independent filters, one per encoder, each on the discretised dynamics of
one row of (1) with the paper's "known inputs" (21) (errata: the damping term
of Omega_2 is (B_s / M_s) x_s', not its inverse; **misprint** found in session 18:
Omega_1's damping term is printed B_m / J_m without theta_m', which is not an
acceleration; from row 1 of (1) it is (B_m / J_m) theta_m'):

    Omega_1 = -(B_m / J_m) theta_m' + (tau_m + N_m^-1 F_trans) / J_m        (21)
    Omega_2 = -(B_s / M_s) x_s' - (K_s / M_s) x_s + F_trans / M_s           (21), corrected

Each filter carries a third state, an unknown acceleration ``d`` (random
walk), so the acceleration estimate is Omega + d: (20) with a constant-
acceleration disturbance, which absorbs friction and parameter mismatch that
(21) leaves out. State x = [p, p', d], with the steps of (20) (plus the
1/2 a dt^2 term in the position row, which (20) omits; exact for a constant
acceleration):

    p_{n+1}  = p_n + p'_n dt + 1/2 (Omega_n + d_n) dt^2
    p'_{n+1} = p'_n + (Omega_n + d_n) dt                                     (20), (22)
    d_{n+1}  = d_n + w_n,   y_n = p_n + v_n

Omega is linear in the state, so A is constant; the steady-state Kalman gain
is computed once (discrete Riccati equation) and ``update`` is a predict and a
correct. The measurement variance is the encoder's quantisation q^2/12 plus its
noise. The motor filter takes F_trans = K_s x_s from the spring encoder. The
spring filter's model (21) needs F_trans too, which nothing measures
independently of x_s. The default (``spring.model = force_plant_hf``) uses the
physics of the high frequencies instead: there the load's inertia blocks the
nut, so the spring side moves as in the locked-load plant P_n of (8)-(9),
x_s'' = -N_m tau_m / M_n, and a first-order high-pass (corner ``spring.hp_hz``)
of that term is the known input; below it the filter is kinematic (d alone).
This makes the spring filter follow the same command-driven vibration of motor
and housing that the motor filter follows through tau_m, so it cancels in
x_l'' = x_s'' + theta_m'' / N_m as it does in the plant. The alternatives are
implemented and measured worse: ``kinematic`` (no input), ``eq21`` (Omega_2 of
(21) with the force the motor side transmits by (1c), N_m (J_m theta_m'' + B_m
theta_m' - tau_m), from the motor filter: its noise divided by the small M_s
swamps x_s''), and ``force_plant`` (P_n at all frequencies: wrong at low
frequency once the arm moves). Tuned
defaults (jerk PSDs) and the measured delay/noise against the simulation's truth are in
docs/readme/rfsea_plant_kalman_force.md.

The arm angle, rate and acceleration follow from x_l = x_s + theta_m / N_m
(2) through the nominal linkage (:mod:`sea_control.core.linkage`), and the
arm torque from the spring, tau_L = f(phi) F_s with F_s = -K_s x_s (14).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional

import numpy as np
from scipy.linalg import solve_discrete_are

from sea_control.core.linkage import LinkageGeometry, arm_from_actuator, f_phi, geometry_from, linkage_specs
from sea_control.core.rfsea_model import RFSEAParams, params_from, rfsea_nominal_specs
from sea_control.params import ParamError, ParamSpec, ParamTable


@dataclass(frozen=True)
class RFSEAEstimate:
    """Estimated actuator and arm state at t_k (SI units).

    ``theta``, ``theta_dot``, ``theta_ddot`` are the arm angle (positive down)
    [rad], rate [rad/s] and acceleration [rad/s^2]; ``tau_L`` is the arm torque
    from the spring, f(phi) F_s [N m] (14); ``F_s`` the spring force [N].
    """

    t: float
    theta_m: float
    theta_m_dot: float
    theta_m_ddot: float
    x_s: float
    x_s_dot: float
    x_s_ddot: float
    x_l: float
    x_l_dot: float
    x_l_ddot: float
    theta: float
    theta_dot: float
    theta_ddot: float
    F_s: float
    tau_L: float


def make_estimate(t: float, m: tuple, s: tuple, p: RFSEAParams, g: LinkageGeometry) -> RFSEAEstimate:
    """Combine motor (theta_m, rate, acc) and spring (x_s, rate, acc) estimates, eqs. (2), (14), (19)."""
    x_l = s[0] + m[0] / p.N_m
    x_l_dot = s[1] + m[1] / p.N_m
    x_l_ddot = s[2] + m[2] / p.N_m
    th, thd, thdd = arm_from_actuator(x_l, x_l_dot, x_l_ddot, g)
    F_s = -p.K_s * s[0]
    tau_L = f_phi(th - g.alpha_0, g) * F_s
    return RFSEAEstimate(t, m[0], m[1], m[2], s[0], s[1], s[2], x_l, x_l_dot, x_l_ddot, th, thd, thdd, F_s, tau_L)


class InputKalman:
    """Steady-state Kalman filter on x = [p, p', d] with Omega = -b p' - k p + u, eq. (20)-(22).

    Parameters
    ----------
    dt : float
        Sample time [s].
    b, k : float
        Damping / mass [1/s] and stiffness / mass [1/s^2] of the known dynamics.
    r : float
        Measurement variance [units^2].
    jerk_psd : float
        Spectral density of the unknown acceleration's random walk [units^2/s^5].
    label : str
        What the filter is, for the error message (e.g. ``state_estimator.spring``).

    Raises
    ------
    ParamError
        If the Riccati solution is not finite or the steady-state error dynamics
        (I - K C) A are not stable: a measurement variance far below jerk_psd dt^5
        leaves double precision (a 1e-11 m spring encoder with no noise gave
        |eig| 1497 and a negative position gain, silently).

    Examples
    --------
    >>> kf = InputKalman(1e-3, 0.0, 0.0, r=1e-12, jerk_psd=1e3)
    >>> for n in range(2000):
    ...     p, v, a = kf.update(0.5 * 2.0 * (n * 1e-3) ** 2, 0.0)   # p = t^2: a = 2
    >>> round(v, 3), round(a, 2)
    (3.998, 2.0)
    """

    def __init__(self, dt: float, b: float, k: float, r: float, jerk_psd: float, label: str = "Kalman filter") -> None:
        h2 = 0.5 * dt * dt
        self.A = np.array([[1.0 - k * h2, dt - b * h2, h2], [-k * dt, 1.0 - b * dt, dt], [0.0, 0.0, 1.0]])
        self.B = np.array([h2, dt, 0.0])
        self.b, self.k = b, k
        C = np.array([[1.0, 0.0, 0.0]])
        Q = np.diag([0.0, 0.0, jerk_psd * dt]) + 1e-30 * np.eye(3)
        P = solve_discrete_are(self.A.T, C.T, Q, np.array([[r]]))   # prior covariance
        self.K = (P @ C.T / (C @ P @ C.T + r)).ravel()
        rho = float(np.abs(np.linalg.eigvals((np.eye(3) - np.outer(self.K, C)) @ self.A)).max()) \
            if np.all(np.isfinite(P)) and np.all(np.isfinite(self.K)) else math.inf
        if not rho < 1.0:
            raise ParamError(f"{label}: the steady-state Kalman gain is not stable (error dynamics |eig| {rho:.4g} >= 1): "
                             f"the measurement variance {r:.3g} is too small against jerk_psd = {jerk_psd:.3g} for the "
                             "Riccati equation in double precision; expected a coarser resolution, some noise or a "
                             "smaller jerk_psd")
        self.x = np.zeros(3)
        self.primed = False

    def reset(self, p0: Optional[float] = None) -> None:
        self.x = np.zeros(3)
        self.primed = p0 is not None
        if p0 is not None:
            self.x[0] = p0

    def update(self, y: float, u: float) -> tuple:
        """One predict (with the known input u [units/s^2] over the last interval) and correct; (p, p', Omega + d)."""
        if not self.primed:
            self.x[0] = y
            self.primed = True
        x = self.A @ self.x + self.B * u            # predict, (20)
        x = x + self.K * (y - x[0])                 # correct, (22)
        self.x = x
        acc = -self.b * x[1] - self.k * x[0] + u + x[2]
        return float(x[0]), float(x[1]), float(acc)


def estimator_specs() -> List[ParamSpec]:
    """Parameters of the Kalman filters (section ``state_estimator``)."""
    S = ParamSpec
    return [
        S("motor.jerk_psd", 1.0e4, "motor filter: PSD of the unknown acceleration's random walk", "rad^2/s^5", 0.0, 1e20, min_exclusive=True),
        S("spring.jerk_psd", 1.0e-4, "spring filter: PSD of the unknown acceleration's random walk", "m^2/s^5", 0.0, 1e10, min_exclusive=True),
        S("spring.model", "force_plant_hf", "spring filter's known input: kinematic (none), eq21 (Omega_2 of (21), F_trans from (1c)) or force_plant (P_n: locked-load (1))",
          choices=("kinematic", "eq21", "force_plant", "force_plant_hf")),
        S("spring.hp_hz", 15.0, "force_plant_hf: corner of the high-pass on -N_m tau_m / M_n", "Hz", 0.01, 200.0),
        S("motor.resolution", 2.0 * np.pi / 4096, "motor encoder resolution", "rad", 0.0, 1.0, min_exclusive=True),
        S("motor.noise", 0.0, "motor encoder noise std", "rad", 0.0, 1.0),
        S("spring.resolution", 897.2 / 166712.0 / 20000, "spring encoder resolution", "m", 0.0, 1e-2, min_exclusive=True),
        S("spring.noise", 0.3 * 897.2 / 166712.0 / 20000, "spring encoder noise std", "m", 0.0, 1e-2),
    ]


def estimator_table(section: str = "state_estimator") -> ParamTable:
    """``state_estimator`` table: nominal.*, geometry.* and the filter parameters."""
    from sea_control.core.linkage import linkage_closes

    return ParamTable(section, list(rfsea_nominal_specs()) + list(linkage_specs()) + estimator_specs(),
                      checks=(linkage_closes,))


class KalmanEstimator:
    """Motor and spring Kalman filters (20)-(22) plus the arm kinematics (2), (14), (19).

    Parameters
    ----------
    params : dict
        Resolved ``state_estimator`` values (missing keys take defaults).

    Examples
    --------
    >>> from sea_sim.rfsea_linkage import RFSEAMeasurement
    >>> est = KalmanEstimator({})
    >>> e = est.update(RFSEAMeasurement(0.0, 0.0, 0.0, 0.0, 0.0, False), 0.0, 0.0)
    >>> round(e.theta, 9), abs(round(e.tau_L, 9))
    (0.0, 0.0)
    """

    def __init__(self, params: Optional[Mapping[str, Any]] = None) -> None:
        self.table = estimator_table()
        self.params: Dict[str, Any] = self.table.resolve(dict(params or {}))
        self._configure()

    def _configure(self) -> None:
        v = self.params
        self.nominal = params_from(v)
        self.geometry = geometry_from(v)
        p, dt = self.nominal, self.nominal.T_s
        r1 = v["motor.resolution"] ** 2 / 12.0 + v["motor.noise"] ** 2
        r2 = v["spring.resolution"] ** 2 / 12.0 + v["spring.noise"] ** 2
        self.kf_m = InputKalman(dt, p.B_m / p.J_m, 0.0, r1, v["motor.jerk_psd"], "state_estimator.motor.*")
        self.spring_model = v["spring.model"]
        if self.spring_model == "eq21" and p.M_s <= 0.0:
            raise ParamError("state_estimator.spring.model = eq21 needs nominal.M_s > 0 (Omega_2 divides by M_s)")
        if self.spring_model == "eq21":
            self.kf_s = InputKalman(dt, p.B_s / p.M_s, p.K_s / p.M_s, r2, v["spring.jerk_psd"], "state_estimator.spring.*")
        elif self.spring_model == "force_plant":
            self.kf_s = InputKalman(dt, p.B_n / p.M_n, p.K_n / p.M_n, r2, v["spring.jerk_psd"], "state_estimator.spring.*")
        else:   # kinematic, force_plant_hf
            self.kf_s = InputKalman(dt, 0.0, 0.0, r2, v["spring.jerk_psd"], "state_estimator.spring.*")
        self.hp_a = math.exp(-2.0 * math.pi * v["spring.hp_hz"] * dt)   # first-order high-pass pole
        self.hp_x: Optional[float] = None
        self.hp_y = 0.0

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate (ParamError, nothing changed), then rebuild the gains; the state restarts."""
        old, self.params = self.params, self.table.resolve(dict(changes), base=self.params)
        try:
            self._configure()
        except ParamError:                       # e.g. an unstable gain: back to the old filters
            self.params = old
            self._configure()
            raise

    def reset(self) -> None:
        self.kf_m.reset()
        self.kf_s.reset()
        self.hp_x, self.hp_y = None, 0.0

    def update(self, meas: Any, tau_m: float, F_trans: float) -> RFSEAEstimate:
        """Estimates at t_k from the encoders and the known inputs of the last interval.

        Parameters
        ----------
        meas : RFSEAMeasurement
            ``t``, ``theta_m`` [rad], ``x_s`` [m].
        tau_m : float
            Motor torque that acted over [t_{k-1}, t_k) [N m].
        F_trans : float
            Transmitted force on the spring side over that interval, sign of (1) [N]
            (e.g. K_s x_s from the spring).

        Raises
        ------
        ValueError
            If the filtered actuator length cannot close the linkage (a measurement far outside the
            stroke); the filters are then left as they were, so the sample is simply refused.
        """
        saved = (self.kf_m.x.copy(), self.kf_m.primed, self.kf_s.x.copy(), self.kf_s.primed, self.hp_x, self.hp_y)
        try:
            return self._update(meas, tau_m, F_trans)
        except ValueError:
            self.kf_m.x, self.kf_m.primed, self.kf_s.x, self.kf_s.primed, self.hp_x, self.hp_y = saved
            raise

    def _update(self, meas: Any, tau_m: float, F_trans: float) -> RFSEAEstimate:
        p = self.nominal
        m = self.kf_m.update(meas.theta_m, (tau_m + F_trans / p.N_m) / p.J_m)
        if self.spring_model == "force_plant":   # (M_n s^2 + B_n s + K_n) x_s = -N_m tau_m (+ load motion in d)
            s = self.kf_s.update(meas.x_s, -p.N_m * tau_m / p.M_n)
        elif self.spring_model == "force_plant_hf":   # high frequencies: the load's inertia blocks x_l, x_s'' = -N_m tau_m / M_n
            u = -p.N_m * tau_m / p.M_n
            if self.hp_x is None:
                self.hp_x, self.hp_y = u, 0.0
            self.hp_y = self.hp_a * (self.hp_y + u - self.hp_x)
            self.hp_x = u
            s = self.kf_s.update(meas.x_s, self.hp_y)
        elif self.spring_model == "eq21":   # F_trans as the motor side transmits it, (1c)
            F_motor = p.N_m * (p.J_m * m[2] + p.B_m * m[1] - tau_m)
            s = self.kf_s.update(meas.x_s, F_motor / p.M_s)
        else:
            s = self.kf_s.update(meas.x_s, 0.0)
        return make_estimate(meas.t, m, s, p, self.geometry)
