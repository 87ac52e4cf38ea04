"""Force DOB (8)-(10), P + feedforward, arm PID + gravity FF (31), cascade stability (computed poles)."""
import math
from functools import lru_cache
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np
import pytest

from sea_control.core.force_control import ArmPID, ForceController, ForceDOB
from sea_control.core.rfsea_model import RFSEAParams
from sea_control.experiments.cli import resolve_params
from sea_control.experiments import rfsea_force_step as fs
from sea_control.experiments.rfsea_cascade import cascade_poles
from sea_control.experiments.rfsea_loop import RFSEALoop
from sea_control.params import ParamError, load_params_file
from sea_control.share import config_path


def _force_step_params(plant_changes: Optional[Mapping[str, Any]] = None) -> Dict[str, Dict[str, Any]]:
    """config/rfsea_force_step.yaml, shortened to 2.5 s (bias over the last 1 s), plus ``plant_sim`` changes."""
    return resolve_params(fs.tables(), load_params_file(config_path("rfsea_force_step")),
                          {"force_step": {"duration": 2.5, "settle_window": 1.0}, "plant_sim": dict(plant_changes or {})})


@lru_cache(maxsize=None)
def _force_step_metrics(plant_changes: Tuple[Tuple[str, Any], ...] = ()) -> Dict[str, Any]:
    """``rfsea_force_step`` metrics (seed 0) with these ``plant_sim`` changes: one run per case per module."""
    return fs.run(_force_step_params(dict(plant_changes)), seed=0)


@pytest.fixture(scope="module")
def force_step_metrics():
    return _force_step_metrics()


def test_p_only_is_biased_like_fig4(force_step_metrics):
    """Fig. 4: P + feedforward alone is "biased against a desired force of approximately 0.8 N" at 5 N
    (paper 000, Section III.A; the text gives the size only). The sign is below the set point
    (docs/readme/rfsea_plant_kalman_force.md), because the friction opposes the motion that brings the spring
    up to force (derived in ``_kinetic_friction_bias``: -0.801 N). Measured here -0.804 N (seed 0; seeds 0-5:
    -0.800 ... -0.809 N). Band +-0.15 N about the paper's 0.8 N, its one significant digit, leaving room for
    other seeds and library versions. Since the friction is calibrated to this 0.8 N (same doc), the band
    also pins that calibration: F_c_screw 1.6 N instead of 1.05 N gives -0.99 N."""
    m = force_step_metrics
    assert -0.95 < m["p_only_bias_n"] < -0.65, m


def _p_only_bias(plant_changes: Tuple[Tuple[str, Any], ...] = ()) -> float:
    """Measured P-only bias [N] (mean measured force - desired over the last 1 s) with these changes."""
    return _force_step_metrics(plant_changes)["p_only_bias_n"]


def _kinetic_friction_bias(params: Mapping[str, Mapping[str, Any]]) -> float:
    """P-only steady bias [N] derived from the plant's friction and mismatch (Fig. 4 set-up, arm locked).

    At rest the nut is still, so the drive force balances the true spring force plus the friction, which
    stopped at its kinetic value (it opposed the forward motion that brought the spring up to force):
    k F_m = k_s F_s + N_m tau_c + F_c + mu k_s F_s, with F_m = (ff + K_p) F_d - K_p F_s (reference filter
    settled, no DOB), F_s = K_s,nom x_s the measured force, k = 1 + mismatch.k_tau, k_s = 1 + mismatch.K_s:

        F_s - F_d = (k (ff + K_p) F_d - N_m tau_c - F_c) / (k_s (1 + mu) + k K_p) - F_d.

    Defaults (K_p 2, k 0.97, k_s 1.02, 0.94 N + 1.05 N + 3 %): -0.801 N at 5 N; without friction -0.0845 N
    (the mismatch alone)."""
    v, c, F_d = params["plant_sim"], params["dob"], params["force_step"]["F_desired"]
    screw, motor = v["effects.screw_friction"], v["effects.motor_friction"]
    F_c = v["friction.F_c_screw"] if screw else 0.0
    mu = v["friction.mu_screw"] if screw else 0.0
    F_motor = v["nominal.N_m"] * v["friction.tau_c_motor"] if motor else 0.0
    k, k_s = 1.0 + v["mismatch.k_tau"], 1.0 + v["mismatch.K_s"]
    K_p, ff = c["force.K_p"], c["force.ff_gain"]
    return (k * (ff + K_p) * F_d - F_motor - F_c) / (k_s * (1.0 + mu) + k * K_p) - F_d


#: The plant's friction parameters (sea_sim/rfsea_linkage.py, config/rfsea_linkage.yaml) and their values in
#: the Fig. 4 scenario (defaults: 1.05 N, 3 %, 1.0e-4 N m); the scaled cases are relative to these.
FRICTION_KEYS = ("friction.F_c_screw", "friction.mu_screw", "friction.tau_c_motor")
_FRICTION_0 = {k: _force_step_params()["plant_sim"][k] for k in FRICTION_KEYS}
FRICTION_OFF = tuple((k, 0.0) for k in FRICTION_KEYS)
FRICTION_X2 = tuple((k, 2.0 * _FRICTION_0[k]) for k in FRICTION_KEYS)
F_C_SCREW_X2 = (("friction.F_c_screw", 2.0 * _FRICTION_0["friction.F_c_screw"]),)


@pytest.mark.parametrize("changes", [
    (),                                           # measured -0.804 N, derived -0.801
    FRICTION_OFF,                                 # -0.0845, -0.0845 (mismatch only)
    (("effects.screw_friction", False),),         # -0.408, -0.403 (the motor friction's half)
    (("friction.F_c_screw", 0.0),),               # -0.455, -0.450
    F_C_SCREW_X2,                                 # -1.157, -1.152
    FRICTION_X2,                                  # -1.504, -1.503
], ids=["default", "friction_off", "screw_friction_off", "F_c_screw_0", "F_c_screw_x2", "friction_x2"])
def test_p_only_bias_is_the_friction_over_the_loop_gain(changes: Tuple[Tuple[str, Any], ...]) -> None:
    """The Fig. 4 bias is predicted by the plant's friction, not only calibrated to it: the measured bias
    matches ``_kinetic_friction_bias`` within 0.02 N whether the friction is off, halved by switching off the
    screw friction, or scaled (measured deviations <= 0.006 N here, seed spread about +-0.005 N). The screw
    friction is half of the default bias; the other half is the motor Coulomb friction (0.94 N at the nut), so
    switching off the screw friction alone leaves -0.41 N, and doubling ``friction.F_c_screw`` alone adds
    -F_c / (loop gain) = -0.35 N (-0.80 -> -1.16 N), not a doubling."""
    params = _force_step_params(dict(changes))
    assert _p_only_bias(changes) == pytest.approx(_kinetic_friction_bias(params), abs=0.02), changes


def test_p_only_bias_vanishes_without_friction() -> None:
    """With the screw and motor friction off, what is left is the torque-constant and spring-rate mismatch,
    -0.0845 N (derived in ``_kinetic_friction_bias``; measured -0.0845 N), about a tenth of the default bias.
    Bound 15 % of it: a feedforward gain error of -10 % alone would leave -0.25 N."""
    assert abs(_p_only_bias(FRICTION_OFF)) < 0.15 * abs(_p_only_bias()), (_p_only_bias(FRICTION_OFF), _p_only_bias())


def test_doubling_the_friction_doubles_its_bias() -> None:
    """The friction part of the bias (bias - bias without friction) is proportional to the friction: doubling
    F_c_screw, mu_screw and tau_c_motor together gives 1.97x (measured: -1.504 vs -0.804 N, -0.0845 N without
    friction; derived 1.98x, below 2 only through the mu k_s term of the loop gain). Bound 1.8x ... 2.2x."""
    b0, b1, b2 = _p_only_bias(FRICTION_OFF), _p_only_bias(), _p_only_bias(FRICTION_X2)
    assert 1.8 < (b2 - b0) / (b1 - b0) < 2.2, (b0, b1, b2)


def test_dob_removes_the_bias(force_step_metrics):
    m = force_step_metrics
    assert abs(m["p_dob_bias_n"]) < 0.02                # target: < 0.02 N at 5 N
    assert abs(m["p_dob_bias_n"]) < 0.05 * abs(m["p_only_bias_n"])


def test_dob_estimates_a_constant_disturbance():
    dob = ForceDOB(RFSEAParams(), 25.0, delay_samples=1)
    for _ in range(3000):
        d = dob.update(F_s=3.0, F_m=1.0)        # the plant gives 3 N for a 1 N command
    assert d == pytest.approx(2.0, abs=1e-6)


def test_dob_q_filter_is_the_butterworth_of_eq10():
    """|Q(j w_c)| = 1/sqrt(2) at the cutoff (prewarped bilinear keeps it exact)."""
    p = RFSEAParams()
    dob = ForceDOB(p, 10.0)
    b = np.array([dob.Q.b0, dob.Q.b1, dob.Q.b2])
    a = np.array([1.0, dob.Q.a1, dob.Q.a2])
    z = np.exp(1j * 2 * math.pi * 10.0 * p.T_s)
    H = np.polyval(b, z) / np.polyval(a, z)
    assert abs(H) == pytest.approx(1 / math.sqrt(2), abs=2e-4)


def test_nominal_cascade_is_stable_at_every_load():
    for m in (0.0, 2.5, 5.0, 7.5):
        r = cascade_poles(m=m, theta0=0.3)
        assert r["stable"], (m, r["max_abs_z"])
        # the base mode (4-30 Hz) is damped, not just inside the circle
        base = [zeta for f, zeta in r["modes"] if 3.0 < f < 40.0]
        assert base and min(base) > 0.1, (m, r["modes"][:6])


def test_cascade_poles_catch_an_unstable_tuning():
    """A stiff PID through the spring's base mode is unstable (the issue's warning), and the analysis says so."""
    r = cascade_poles({"arm_controller": {"pid.K_p": 400.0, "pid.K_d": 2.0}}, m=7.5)
    assert not r["stable"]


def test_closed_loop_tracks_with_gravity_feedforward():
    loop = RFSEALoop({"plant_sim": {"load.masses": [5.0]}}, seed=1, m_hat0=5.0)
    n = 3000
    t = np.arange(n) * loop.T_s
    log = loop.run(0.3 * (1 - np.cos(2 * np.pi * 0.25 * t)))
    err = np.degrees(log.theta - log.theta_r)[500:]
    assert np.sqrt(np.mean(err**2)) < 0.5 and not log.saturated.any()
    assert np.all(np.isfinite(log.tau_m_cmd))


def test_arm_pid_integral_bounded_and_params_rejected():
    pid = ArmPID({"pid.i_max": 1.0})
    for _ in range(10000):
        pid.update(1.0, 0.0, 0.0, 0.0, 0.0)
    assert pid.i_term == pytest.approx(1.0)
    with pytest.raises(ParamError, match="out of range"):
        ForceController({"dob.f_c_hz": -3.0})
    with pytest.raises(ParamError, match="out of range"):
        ArmPID({"pid.K_p": -1.0})
    with pytest.raises(ParamError, match="cannot close"):
        ArmPID({"geometry.l1": 0.01})


def test_set_params_validates_first_and_changes_nothing_on_error():
    fc = ForceController({})
    before = dict(fc.params)
    with pytest.raises(ParamError, match="dob.f_c_hz"):
        fc.set_params({"dob.f_c_hz": 1e6})
    assert fc.params == before
    fc.set_params({"dob.f_c_hz": 10.0})
    assert fc.dob is not None and fc.params["dob.f_c_hz"] == 10.0
    with pytest.raises(ParamError, match="Nyquist"):
        ForceController({"nominal.T_s": 0.005, "dob.f_c_hz": 150.0})
    pid = ArmPID({})
    with pytest.raises(ParamError, match="cannot reach horizontal|outside the stroke|cannot close"):
        pid.set_params({"geometry.l2": 0.3})
    assert pid.params["geometry.l2"] == 0.05


def test_arm_pid_bumpless_feedforward_transfer():
    """A jump of m_hat moves the feedforward torque change out of the integrator: F_pid + F_ff continuous."""
    pid = ArmPID({})
    th = -0.5
    for _ in range(2000):                        # integrator absorbs a load the 0 kg estimate misses
        F_pid, F_ff = pid.update(th + 0.01, th, 0.0, 0.0, 0.0)
    before = F_pid + F_ff
    i_before = pid.i_term
    F_pid, F_ff = pid.update(th + 0.01, th, 0.0, 0.0, 2.5)      # estimate jumps by 2.5 kg
    assert F_ff < -50.0                                          # the feedforward did change
    assert abs(F_pid + F_ff - before) < 0.05, (before, F_pid + F_ff)   # only one more I step, ~0.01 N
    g = pid.geometry
    assert pid.i_term == pytest.approx(i_before + 2.5 * 9.81 * g.r * np.cos(th) + 30.0 * 0.01 * pid.T_s, abs=1e-9)
    off = ArmPID({"gravity_ff": False})                          # no feedforward -> no transfer
    off.update(th, th, 0.0, 0.0, 0.0)
    off.update(th, th, 0.0, 0.0, 2.5)
    assert off.i_term == 0.0
