"""Force DOB (8)-(10), P + feedforward, arm PID + gravity FF (31), cascade stability (computed poles)."""
import math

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


@pytest.fixture(scope="module")
def force_step_metrics():
    tabs = fs.tables()
    params = resolve_params(tabs, load_params_file(config_path("rfsea_force_step")),
                            {"force_step": {"duration": 2.5, "settle_window": 1.0}})
    return fs.run(params, seed=0)


def test_p_only_is_biased_like_fig4(force_step_metrics):
    m = force_step_metrics
    assert 0.4 < abs(m["p_only_bias_n"]) < 1.2          # paper: about 0.8 N at 5 N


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
