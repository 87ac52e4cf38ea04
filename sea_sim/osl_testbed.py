"""True OSL knee SEA testbed plant (paper 001, eqs. (1)-(8)) with its unmodelled effects.

Harris, Rouse, Gregg, Thomas, RA-L 2024, Sec. II-A and III. The knee motor is
voltage driven,

    J phi_a'' = K_t I_a - (b + b_g) phi_a' + N^-1 tau_s + tau_f          (1)
    V_a = R I_a + K_t phi_a'                                              (2)
    tau_s = K_s (theta_j - theta_a),  phi = N theta                       (3)-(4)

and the environment motor imposes theta_j (position controlled, see
:mod:`sea_sim.osl_env`). The *true* parameters are ``nominal * (1 + mismatch)``
(K_t, R, J, b, and K_s, default 0); the controllers only ever get :attr:`OSLTestbed.nominal`.

Unmodelled effects, each switchable (``enable.*``), all ON by default:

- gearbox Coulomb ``F_c``, stiction ``F_s`` (Stribeck) and viscous ``b_g``
  friction, at the motor shaft (:mod:`sea_sim.friction`);
- encoder quantisation of phi_a and phi_j (``encoder_resolution_deg``, motor
  frame, 0.022 deg = one count of a 14-bit encoder);
- loop latency of ``latency_samples = d >= 1``: a FIFO of d commands
  (initially 0 V); ``step(V_k)`` applies V_{k-d} over [t_k, t_{k+1})
  (docs/ARCHITECTURE.md);
- voltage saturation at +-``v_supply`` (48 V assumed; the paper does not
  state it, but the back-EMF K_t N theta_j' of its 80 kg, 1.2 s gait peaks at
  42 V, so it must have been above that);
- seeded Gaussian measurement noise on positions and velocities;
- optionally (``enable.current_limit``, OFF by default: the paper gives no
  figure and the calibration is done without it) a driver current limit
  |I_a| <= ``i_max_a``, applied per substep as
  V in [K_t phi_a' - R I_max, K_t phi_a' + R I_max] (with an inductance this
  bounds the current I_a tends to, not I_a itself);
- optionally (``driver.deadband_v`` > 0, 0 by default) a driver voltage dead
  band, V -> sign(V) max(abs(V) - V_db, 0) after the supply clip: no
  published figure; tried for issue 2's 7.4, where 8 V (a sixth of the
  supply) stands in for the calibrated 4.15 N m of friction, and is no more
  plausible (docs/readme/issue2_audit.md, "Session 7");
- optionally (``friction.load_coefficient`` mu_L > 0, 0 by default) a
  load-dependent gearbox friction, mu_L abs(tau_s) / N added to F_c and F_s
  (switched with ``enable.coulomb``), as a gear of forward efficiency about
  1 / (1 + mu_L) has; mu_L >= 1 holds the motor against the spring alone
  (self-locking). No published figure; tried for issue 2's 7.4 in session 9:
  it scales with the spring torque, which the FSF's stiffness dwarfs, so even
  mu_L = 10 leaves the DOB-off 0.5 Hz cell at 10 % with plausible friction
  (F_c 0.5 / F_s 0.6 N m; paper 28 %);
- optionally (``electrical.inductance_h`` L_a > 0, 0 by default) the armature
  inductance, L_a I_a' = V_a - R I_a - K_t phi_a' in place of (2): I_a lags
  by tau_e = L_a / R (the substep is then the exact ZOH of the third-order
  model). No published figure; tried for issue 2's 7.4 in session 10: tau_e
  up to 2 ms moves the DOB-off high band by at most 0.6 point. It is the true
  plant's ``OSLParams.L_a``, so the stability analysis includes it;
- K_t, R, J, b mismatch;
- optionally (``enable.transmission_hysteresis``, OFF by default) a massless
  hysteretic output stage between the motor encoder and the spring
  (:mod:`sea_sim.transmission`: stage stiffness, Maxwell-slip friction,
  backlash; joint frame). Its twist is not seen by the encoders; the knee
  motor carries the true spring torque, ``truth()['tau_s']`` is the true
  spring torque and ``truth()['stage_twist']`` the twist.

Between samples the voltage is held (ZOH, (11)-(12)); the knee motor is
integrated over ``substeps`` substeps with the exact ZOH of its linear part
(theta_j piecewise linear per substep) and an implicit stick/slip friction
resolution per substep, so stiction neither chatters nor drifts.

Examples
--------
>>> plant = OSLTestbed(plant_table().resolve())
>>> plant.step(1.0, 0.0); plant.step(1.0, 0.0)
>>> m = plant.measure()
>>> m.t == 2 * plant.T_s and m.phi_j == 0.0
True
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from sea_control.core.osl_model import OSLParams, params_from
from sea_control.params import ParamError
from sea_sim.friction import GearboxFriction
from sea_sim.osl_env import EnvMotor
from sea_sim.osl_substep import substep_zoh
from sea_sim.osl_testbed_params import EFFECTS, SECTION, plant_table  # noqa: F401 (re-exported)
from sea_sim.transmission import TransmissionStage

@dataclass
class OSLMeasurement:
    """y_k: what the ActPack encoders report at t_k (sampled, quantised, noisy).

    Attributes
    ----------
    t : float
        Sample time t_k = k T_s [s].
    phi_a, phi_j : float
        Knee / environment motor angle, motor frame [rad].
    phi_a_dot, phi_j_dot : float
        Their rates, motor frame [rad/s].
    """

    t: float
    phi_a: float
    phi_j: float
    phi_a_dot: float
    phi_j_dot: float


class OSLTestbed:
    """The true testbed: knee motor, spring, environment motor and unmodelled effects.

    Parameters
    ----------
    params : dict
        Resolved :func:`plant_table` values.
    seed : int
        Added to ``params["seed"]`` for the noise generator.

    Attributes
    ----------
    T_s : float
        Controller sample time [s].
    nominal : OSLParams
        The model the controllers get (Table II).
    true : OSLParams
        ``nominal * (1 + mismatch)`` (equal to nominal with ``enable.mismatch`` off).
    """

    def __init__(self, params: Mapping[str, Any], seed: int = 0) -> None:
        self._table = plant_table()
        self._p: Dict[str, Any] = self._table.resolve(base=dict(params))
        self._seed = int(self._p["seed"]) + int(seed)
        self._configure()
        self.reset()

    # --- configuration --------------------------------------------------------
    def _configure(self) -> None:
        p = self._p
        on = {e: bool(p[f"enable.{e}"]) for e in EFFECTS}
        self._on = on
        self.nominal: OSLParams = params_from(p)
        self.T_s: float = self.nominal.T_s
        mm = {k: p[f"mismatch.{k}"] for k in ("K_t", "R", "J", "b", "K_s")} if on["mismatch"] else {}
        self.true: OSLParams = replace(self.nominal.scaled(**mm), L_a=float(p["electrical.inductance_h"]))
        tp = self.true
        self._n = int(p["substeps"])
        h = self.T_s / self._n
        # z = [phi_a, phi_a', theta_j], or [phi_a, phi_a', I_a, theta_j] with the armature inductance
        # (true.L_a > 0); inputs [V_a, tau_f, theta_j'] (sea_sim/osl_substep.py)
        self._Ad, self._Bd = substep_zoh(tp, p["friction.viscous_nms"] if on["viscous"] else 0.0, h)
        self._inductive = tp.L_a > 0
        self._friction = GearboxFriction(
            coulomb_nm=p["friction.coulomb_nm"] if on["coulomb"] else 0.0,
            stiction_nm=(p["friction.stiction_nm"] if on["stiction"] else 0.0),
            stribeck_velocity_rad_s=p["friction.stribeck_velocity_rad_s"],
        )
        self._mu_L = float(p["friction.load_coefficient"]) if on["coulomb"] else 0.0
        self._q = math.radians(p["encoder_resolution_deg"])
        was_on = getattr(self, "_foh", None) is not None
        self._foh: Optional[Tuple[float, float, float]] = None  # rate filter off
        if p["velocity_filter_hz"] > 0:                    # exact one pole for a rate linear over the substep
            wh = 2.0 * math.pi * p["velocity_filter_hz"] * h
            a = math.exp(-wh)
            g = 1.0 - (1.0 - a) / wh
            self._foh = (a, 1.0 - a - g, g)                # y1 = a y0 + c0 x0 + c1 x1
        if self._foh is not None and not was_on and hasattr(self, "_env"):   # switched on while running: start at the true rates
            self._v_f = [self._phi_a_dot, self.true.N * self._env.theta_dot]
        self._vmax = p["v_supply"] if on["saturation"] else math.inf
        self._v_db = float(p["driver.deadband_v"])
        self._ilim = (tp.R * p["i_max_a"], tp.K_t) if p["enable.current_limit"] else None
        self._d = int(p["latency_samples"])
        self._stage = (TransmissionStage(tp.K_s, p["transmission.stiffness_nm_rad"], p["transmission.breakaway_nm"],
                                         int(p["transmission.elements"]), p["transmission.slip_fraction"],
                                         p["transmission.backlash_rad"])
                       if p["enable.transmission_hysteresis"] else None)
        old = getattr(self, "_stage_prev", None)
        if self._stage is not None and old is not None and old.elements == self._stage.elements:
            self._stage.take_state(old)      # keep the stage's state (its element torques) across set_params
        self._stage_prev = self._stage
        env = getattr(self, "_env", None)
        self._env = EnvMotor(self.T_s, self._n, p["env.mode"], p["env.max_speed_rad_s"], p["env.max_accel_rad_s2"],
                             p["env.bandwidth_hz"], p["env.damping_ratio"])
        if env is not None:  # keep the environment's state across set_params
            self._env.theta, self._env.theta_dot = env.theta, env.theta_dot
            self._env._ref, self._env._ref_dot = env._ref, env._ref_dot

    @property
    def params(self) -> Dict[str, Any]:
        """Copy of the effective parameter values."""
        return dict(self._p)

    def set_params(self, changes: Mapping[str, Any]) -> None:
        """Validate ``changes`` (all or nothing) and apply them from the next :meth:`step`.

        Raises
        ------
        ParamError
            Unknown name, bad value, failed cross-check, or a read-only parameter.
        """
        for name in changes:
            if name in self._table and self._table[name].read_only:
                raise ParamError(f"{SECTION}.{name} is read-only: set it before constructing the plant")
        new = self._table.resolve(dict(changes), base=self._p)
        self._p = new
        self._configure()

    # --- simulation -------------------------------------------------------------
    def reset(self) -> None:
        """Rest at the origin, empty (0 V) latency FIFO, noise generator re-seeded."""
        self._k = 0
        self._phi_a = 0.0
        self._phi_a_dot = 0.0
        self._env.reset(0.0)
        self._fifo: deque = deque([0.0] * self._d, maxlen=self._d)
        self._V_applied = 0.0
        self._i_a = 0.0                                  # armature current (electrical.inductance_h > 0 only)
        self._tau_f = 0.0
        self._tau_f_mean = 0.0
        self._v_f = [0.0, 0.0]                           # driver's filtered rates (velocity_filter_hz)
        if self._stage is not None:
            self._stage.reset()
        self._rng = np.random.default_rng(self._seed)
        self._draw_noise()

    def set_state(self, phi_a: float, phi_a_dot: float, theta_j: float, theta_j_dot: float = 0.0,
                  commands_in_flight: Optional[list] = None) -> None:
        """Place the plant on a trajectory at t_0 (after :meth:`reset`), e.g. a gait reference.

        ``commands_in_flight`` fills the latency FIFO (oldest first, d values, V),
        so that a feedforward sequence starts without the initial 0 V gap.
        """
        vals = [phi_a, phi_a_dot, theta_j, theta_j_dot] + list(commands_in_flight or [])
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"OSLTestbed.set_state: non-finite value in {vals}")
        if commands_in_flight is not None and len(commands_in_flight) != self._d:
            raise ValueError(f"OSLTestbed.set_state: commands_in_flight has {len(commands_in_flight)} values: "
                             f"expected latency_samples = {self._d}")
        self._phi_a, self._phi_a_dot = float(phi_a), float(phi_a_dot)
        self._env.theta = self._env._ref = float(theta_j)
        self._env.theta_dot = self._env._ref_dot = float(theta_j_dot)
        self._v_f = [float(phi_a_dot), self.true.N * float(theta_j_dot)]
        i0 = (self._driver((commands_in_flight or [0.0])[0]) - self.true.K_t * self._phi_a_dot) / self.true.R
        self._i_a = i0 if self._ilim is None else min(max(i0, -self._ilim[0] / self.true.R), self._ilim[0] / self.true.R)
        if commands_in_flight is not None:
            self._fifo = deque([float(v) for v in commands_in_flight], maxlen=self._d)
        if self._stage is not None:                      # loaded from rest onto the initial spring torque
            self._stage.reset()
            self._stage.solve(self._env.theta - self._phi_a / self.true.N)

    def _driver(self, V: float) -> float:
        """The voltage the driver applies for a command V [V]: supply clip, then dead band."""
        V = min(max(V, -self._vmax), self._vmax)
        return math.copysign(max(abs(V) - self._v_db, 0.0), V) if self._v_db else V

    def _draw_noise(self) -> None:
        if self._on["noise"]:
            sp, sv = self._p["noise.phi_std_rad"], self._p["noise.phi_dot_std_rad_s"]
            e = self._rng.standard_normal(4)
            self._noise = (sp * e[0], sp * e[1], sv * e[2], sv * e[3])
        else:
            self._noise = (0.0, 0.0, 0.0, 0.0)

    def _quantise(self, phi: float) -> float:
        return self._q * round(phi / self._q) if self._on["quantisation"] else phi

    def measure(self) -> OSLMeasurement:
        """y_k at t_k: quantised, noisy motor-frame angles and rates (same values if called twice)."""
        N = self.true.N
        na, nj, nad, njd = self._noise
        return OSLMeasurement(
            t=self._k * self.T_s,
            phi_a=self._quantise(self._phi_a + na),
            phi_j=self._quantise(N * self._env.theta + nj),
            phi_a_dot=(self._v_f[0] if self._foh is not None else self._phi_a_dot) + nad,
            phi_j_dot=(self._v_f[1] if self._foh is not None else N * self._env.theta_dot) + njd,
        )

    def step(self, V_a: float, theta_j_cmd: float, theta_j_dot_cmd: Optional[float] = None) -> None:
        """Advance [t_k, t_{k+1}).

        Parameters
        ----------
        V_a : float
            Knee motor voltage command u_k [V]; enters the latency FIFO, and
            V_{k-d} (saturated at +-v_supply) is held over this interval.
        theta_j_cmd : float
            Joint angle the environment motor must reach at t_{k+1} [rad, joint frame].
        theta_j_dot_cmd : float, optional
            Its rate at t_{k+1} [rad/s] for the Hermite interpolation; default: the secant.

        Raises
        ------
        ValueError
            If an input is not a finite number.
        """
        for name, v in (("V_a", V_a), ("theta_j_cmd", theta_j_cmd), ("theta_j_dot_cmd", theta_j_dot_cmd)):
            if v is not None and not math.isfinite(v):
                raise ValueError(f"OSLTestbed.step: {name} = {v!r} is not finite: expected a number")
        V = self._fifo[0]
        self._fifo.append(float(V_a))
        V = self._driver(V)
        fr, st = self._friction, self._stage                  # st: hysteretic output stage or None
        N, Ks_N = self.true.N, self.true.K_s / self.true.N
        h = self.T_s / self._n
        phi, v = self._phi_a, self._phi_a_dot
        th0 = self._env.theta
        tf_sum = 0.0
        tau_f = tau_x = 0.0
        V_hold, V_sum, ilim, mu_L = V, 0.0, self._ilim, self._mu_L
        inductive, i_a, i_free = self._inductive, self._i_a, 0.0
        if inductive:                                    # electrical.inductance_h: the 3-state substep matrices
            (a00, a01, a0i, a02), (a10, a11, a1i, a12), (ai0, ai1, aii, ai2) = self._Ad
            (b00, b01, b02), (b10, b11, b12), (bi0, bi1, bi2) = self._Bd
        else:
            (a00, a01, a02), (a10, a11, a12) = self._Ad
            (b00, b01, b02), (b10, b11, b12) = self._Bd
            a0i = a1i = ai0 = ai1 = aii = ai2 = bi0 = bi1 = bi2 = 0.0
        thd0 = self._env.theta_dot
        for th1, thd1 in self._env.advance(theta_j_cmd, theta_j_dot_cmd):
            if ilim is not None:                       # |V - K_t phi_a'| <= R I_max
                emf = ilim[1] * v
                V = min(max(V_hold, emf - ilim[0]), emf + ilim[0])
            V_sum += V
            r = (th1 - th0) / h
            phi_free = a00 * phi + a01 * v + a02 * th0 + b00 * V + b02 * r
            v_free = a10 * phi + a11 * v + a12 * th0 + b10 * V + b12 * r
            if inductive:
                phi_free += a0i * i_a
                v_free += a1i * i_a
                i_free = ai0 * phi + ai1 * v + aii * i_a + ai2 * th0 + bi0 * V + bi2 * r
            if st is not None:
                # enable.transmission_hysteresis: the stage twist delta of the previous substep
                # adds K_s delta / N to the knee motor's load torque (the linear part already
                # holds K_s (theta_j - theta_a) / N); the encoders do not see it
                tau_x = Ks_N * st.delta
                phi_free += b01 * tau_x
                v_free += b11 * tau_x
                i_free += bi1 * tau_x                            # bi1 = 0 without the inductance
            v0 = v
            # friction.load_coefficient: mu_L times the spring torque at the motor, K_s (theta_j - theta_a) / N
            # plus the stage's tau_x; theta_j at the substep's mid-point (linear over it), phi_a and the twist at its start
            load = mu_L * abs(Ks_N * (0.5 * (th0 + th1) - phi / N) + tau_x) if mu_L else 0.0
            tau_f, stuck = fr.resolve_stick(v_free, v, b11, load)
            phi = phi_free + b01 * tau_f
            v = 0.0 if stuck else v_free + b11 * tau_f          # sticking: exactly at rest
            if inductive:
                i_a = i_free + bi1 * tau_f
            if st is not None:
                st.solve(th1 - phi / N)                          # stage solved exactly for the new twist
            tf_sum += tau_f
            if self._foh is not None:                            # driver's rate estimate, one pole
                a, c0, c1 = self._foh
                self._v_f = [a * self._v_f[0] + c0 * v0 + c1 * v, a * self._v_f[1] + N * (c0 * thd0 + c1 * thd1)]
                thd0 = thd1
            th0 = th1
        if not inductive:                                # eq. (2): I_a follows V at once (kept for a runtime switch-on)
            i_a = (V - self.true.K_t * v) / self.true.R
        self._phi_a, self._phi_a_dot, self._i_a = phi, v, i_a
        self._V_applied = V_sum / self._n
        self._tau_f, self._tau_f_mean = tau_f, tf_sum / self._n
        self._k += 1
        self._draw_noise()

    def truth(self) -> Dict[str, float]:
        """True state at t_k (motor frame phi, joint frame theta/tau) and last-interval inputs.

        Keys: t, phi_a, phi_a_dot, phi_j, phi_j_dot [rad, rad/s motor frame], theta_a,
        theta_j, theta_j_dot [rad, rad/s joint frame], tau_s [N m], V_applied [V, after
        saturation and current limit, mean over the last interval], tau_friction [N m motor frame, last
        substep], tau_friction_mean [N m, mean over the last interval], latency_samples. With
        ``enable.transmission_hysteresis``: tau_s is the true spring torque K_s (theta_j - theta_g)
        and ``stage_twist`` = theta_a - theta_g [rad] is added.
        """
        N = self.true.N
        th_a = self._phi_a / N
        out = self._truth(N, th_a)
        if self._stage is not None:
            out["tau_s"] = self._stage.tau
            out["stage_twist"] = self._stage.delta
        return out

    def _truth(self, N: float, th_a: float) -> Dict[str, float]:
        return {
            "t": self._k * self.T_s,
            "phi_a": self._phi_a,
            "phi_a_dot": self._phi_a_dot,
            "phi_j": N * self._env.theta,
            "phi_j_dot": N * self._env.theta_dot,
            "theta_a": th_a,
            "theta_j": self._env.theta,
            "theta_j_dot": self._env.theta_dot,
            "tau_s": self.true.K_s * (self._env.theta - th_a),
            "V_applied": self._V_applied,
            "tau_friction": self._tau_f,
            "tau_friction_mean": self._tau_f_mean,
            "latency_samples": float(self._d),
        }
