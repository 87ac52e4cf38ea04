"""Offline closed loop of the RFSEA + linkage arm (paper 000, Figs. 1, 3, 7, 8), no ROS.

A composition of the per-sample objects, in the order the ROS graph passes
values (docs/ARCHITECTURE.md), per sample k:

    plant.measure() -> y_k (encoders, spring force, torque in effect)
    estimator.update(y_k, tau_m over [t_{k-1}, t_k), F_trans = K_s x_s)      (20)-(22)
        -> arm angle theta, rate, acceleration, arm torque tau_L              (2), (14), (19)
    mass_estimator.update(theta, theta_ddot, tau_L, active) -> m_hat          (24)-(30)  [hook]
    impedance.compensate(tau_L, m_hat, theta, theta_ddot) -> tau               (32)-(33)  [hook]
    impedance.update(tau) -> delta_theta;  theta_d = theta_r + delta_theta     (11)-(13)  [hook]
    ArmPID(theta_d, theta) -> F_pid;  gravity FF F_l = -f^-1 tau_g(m_hat)     (31)
    ForceController(F_d = F_pid + F_ff, F_s) (P + FF + DOB) -> tau_m           (8)-(10)
    plant.step(tau_m)

The hooks default to :class:`FixedMass` (no estimation: m_hat fixed) and
:class:`NoImpedance` (delta_theta = 0, tau = tau_L). Every signal is logged
per sample in a :class:`LoopLog` of numpy arrays.

The default gains come from the computed closed-loop poles
(:mod:`sea_control.experiments.rfsea_cascade`). Keep arm trajectories slow:
Table 1's motor damping reflects to N_m^2 B_m = 19 010 N s/m at the nut, so an
arm rate of 0.5 rad/s already takes about 460 N of the 897.2 N available
(e.g. 0.3 (1 - cos(2 pi 0.25 t)) rad peaks at 0.47 rad/s).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Dict, Mapping, Optional, Protocol

import numpy as np

from sea_control.core.force_control import ArmPID, ForceController, arm_table, force_table
from sea_control.core.kalman import KalmanEstimator, estimator_specs
from sea_control.core.linkage import linkage_closes, linkage_specs
from sea_control.core.lowpass import LowPassEstimator, cutoffs_below_nyquist, lowpass_specs
from sea_control.core.rfsea_model import rfsea_nominal_specs
from sea_control.params import ParamError, ParamSpec, ParamTable
from sea_sim.rfsea_linkage import RFSEAPlant, plant_table


class MassEstimatorHook(Protocol):
    def update(self, theta: float, theta_ddot: float, tau_L: float, active: bool) -> float: ...


class ImpedanceHook(Protocol):
    def update(self, tau: float) -> float: ...

    def compensate(self, tau_meas: float, m_hat: float, theta: float, theta_ddot: float) -> float: ...


class FixedMass:
    """Default mass hook: no estimation, m_hat fixed [kg]."""

    def __init__(self, m_hat: float = 0.0) -> None:
        self.m_hat = float(m_hat)

    def update(self, theta: float, theta_ddot: float, tau_L: float, active: bool) -> float:
        return self.m_hat


class NoImpedance:
    """Default impedance hook: delta_theta = 0, tau = tau_meas."""

    def update(self, tau: float) -> float:
        return 0.0

    def compensate(self, tau_meas: float, m_hat: float, theta: float, theta_ddot: float) -> float:
        return tau_meas


def estimator_table_all(section: str = "state_estimator") -> ParamTable:
    """``state_estimator``: kind (kalman | lowpass) and both filters' parameters."""
    return ParamTable(section, list(rfsea_nominal_specs()) + list(linkage_specs()) + estimator_specs() + lowpass_specs()
                      + [ParamSpec("kind", "kalman", "estimator: Kalman (20)-(22) or low-pass baseline", choices=("kalman", "lowpass"))],
                      checks=(linkage_closes, cutoffs_below_nyquist))


def loop_tables() -> Dict[str, ParamTable]:
    """Parameter sections of the loop: plant_sim, state_estimator, dob, arm_controller."""
    return {"plant_sim": plant_table(), "state_estimator": estimator_table_all(), "dob": force_table(),
            "arm_controller": arm_table()}


def _sub(params: Mapping[str, Any], table: ParamTable) -> Dict[str, Any]:
    return {k: v for k, v in params.items() if k in table}


@dataclass
class LoopLog:
    """Per-sample signals of one run (length n each), SI units; ``*_hat`` = estimated, else true."""

    t: np.ndarray
    theta_r: np.ndarray
    theta_d: np.ndarray
    delta_theta: np.ndarray
    theta: np.ndarray
    theta_hat: np.ndarray
    theta_dot: np.ndarray
    theta_dot_hat: np.ndarray
    theta_ddot: np.ndarray
    theta_ddot_hat: np.ndarray
    theta_m_ddot: np.ndarray
    theta_m_ddot_hat: np.ndarray
    x_s_ddot: np.ndarray
    x_s_ddot_hat: np.ndarray
    tau_L: np.ndarray
    tau_L_hat: np.ndarray
    tau_imp: np.ndarray
    m_true: np.ndarray
    m_hat: np.ndarray
    active: np.ndarray
    F_pid: np.ndarray
    F_ff: np.ndarray
    F_d: np.ndarray
    F_s_meas: np.ndarray
    F_l: np.ndarray
    d_hat: np.ndarray
    tau_m_cmd: np.ndarray
    saturated: np.ndarray

    @classmethod
    def empty(cls, n: int) -> "LoopLog":
        return cls(**{f.name: np.zeros(n, dtype=bool if f.name in ("active", "saturated") else float) for f in fields(cls)})


class RFSEALoop:
    """Plant -> estimator -> [mass hook] -> [impedance hook] -> arm PID + FF -> force DOB -> plant.

    Parameters
    ----------
    params : dict
        Resolved sections ``plant_sim``, ``state_estimator``, ``dob``, ``arm_controller``
        (missing sections / keys take defaults).
    seed : int
        Plant noise seed.
    mass_estimator, impedance : objects, optional
        Hooks (see module docstring); defaults FixedMass(m_hat0), NoImpedance().
    m_hat0 : float
        Mass the default hook reports [kg].

    Examples
    --------
    >>> loop = RFSEALoop({"plant_sim": {"load.masses": [2.5]}}, seed=0, m_hat0=2.5)
    >>> log = loop.run(np.zeros(500))                        # hold 0 rad for 0.5 s
    >>> bool(abs(log.theta[-1]) < 0.01)
    True
    """

    def __init__(self, params: Optional[Mapping[str, Mapping[str, Any]]] = None, seed: int = 0,
                 mass_estimator: Optional[MassEstimatorHook] = None, impedance: Optional[ImpedanceHook] = None,
                 m_hat0: float = 0.0) -> None:
        params = dict(params or {})
        tabs = loop_tables()
        self.params = {s: tabs[s].resolve(dict(params.get(s, {}))) for s in tabs}
        self.plant = RFSEAPlant(self.params["plant_sim"], seed=seed)
        se = self.params["state_estimator"]
        if se["kind"] == "kalman":
            self.estimator: Any = KalmanEstimator({k: v for k, v in se.items() if k not in ("kind",) and not k.startswith("lowpass.")})
        else:
            self.estimator = LowPassEstimator({k: v for k, v in se.items() if k.startswith(("lowpass.", "nominal.", "geometry."))})
        self.force = ForceController(self.params["dob"])
        self.pid = ArmPID(self.params["arm_controller"])
        self.mass = mass_estimator if mass_estimator is not None else FixedMass(m_hat0)
        self.impedance = impedance if impedance is not None else NoImpedance()
        self.T_s = self.plant.T_s
        self.K_s_nom = self.plant.nominal.K_s
        self.tau_prev: Optional[float] = None

    def run(self, theta_r: np.ndarray, theta_r_dot: Optional[np.ndarray] = None,
            active: Optional[np.ndarray] = None) -> LoopLog:
        """Run len(theta_r) samples with the reference arm angle theta_r [rad] (and its rate [rad/s]);
        ``active`` gates the mass estimator per sample."""
        theta_r = np.asarray(theta_r, dtype=float)
        n = theta_r.size
        if theta_r_dot is None:
            theta_r_dot = np.gradient(theta_r, self.T_s) if n > 1 else np.zeros(n)
        if active is None:
            active = np.zeros(n, dtype=bool)
        log = LoopLog.empty(n)
        for k in range(n):
            self.step(float(theta_r[k]), float(theta_r_dot[k]), bool(active[k]), log, k)
        return log

    def step(self, theta_r: float, theta_r_dot: float = 0.0, active: bool = False,
             log: Optional[LoopLog] = None, k: int = 0) -> float:
        """One sample: measure, estimate, control, step the plant; returns the torque command [N m].
        Writes row ``k`` of ``log`` if given."""
        plant = self.plant
        y = plant.measure()
        if self.tau_prev is None:
            self.tau_prev = y.tau_m
        try:
            e = self.estimator.update(y, self.tau_prev, self.K_s_nom * y.x_s)
        except ValueError as err:   # the measured lengths left the linkage's range: the run cannot go on
            tr = plant.truth()
            raise ParamError(f"the simulated run stopped at t = {y.t:.3f} s: {err}; the arm is at "
                             f"{np.degrees(tr['theta']):.1f} deg with a {tr['m_true']:g} kg load: a load the actuator "
                             f"cannot hold (force limit plant_sim.F_max) drops the arm into its end stop") from None
        self.tau_prev = y.tau_m
        self.last_meas, self.last_estimate = y, e
        m_hat = self.mass.update(e.theta, e.theta_ddot, e.tau_L, active)
        tau_imp = self.impedance.compensate(e.tau_L, m_hat, e.theta, e.theta_ddot)
        dth = self.impedance.update(tau_imp)
        th_d = theta_r + dth
        F_pid, F_ff = self.pid.update(th_d, e.theta, theta_r_dot, e.theta_dot, m_hat)
        F_d = F_pid + F_ff
        tau_cmd = self.force.update(F_d, y.F_s)
        if log is not None:
            tr = plant.truth()
            (log.t[k], log.theta_r[k], log.theta_d[k], log.delta_theta[k], log.theta[k], log.theta_hat[k],
             log.theta_dot[k], log.theta_dot_hat[k], log.theta_ddot[k], log.theta_ddot_hat[k]) = (
                y.t, theta_r, th_d, dth, tr["theta"], e.theta, tr["theta_dot"], e.theta_dot, tr["theta_ddot"], e.theta_ddot)
            (log.theta_m_ddot[k], log.theta_m_ddot_hat[k], log.x_s_ddot[k], log.x_s_ddot_hat[k], log.tau_L[k],
             log.tau_L_hat[k], log.tau_imp[k], log.m_true[k], log.m_hat[k], log.active[k]) = (
                tr["theta_m_ddot"], e.theta_m_ddot, tr["x_s_ddot"], e.x_s_ddot, tr["tau_L"], e.tau_L, tau_imp,
                tr["m_true"], m_hat, active)
            (log.F_pid[k], log.F_ff[k], log.F_d[k], log.F_s_meas[k], log.F_l[k], log.d_hat[k], log.tau_m_cmd[k],
             log.saturated[k]) = (F_pid, F_ff, F_d, y.F_s, tr["F_l"], self.force.d_hat, tau_cmd, y.saturated)
        plant.step(tau_cmd)
        return tau_cmd
