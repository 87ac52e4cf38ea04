"""RLS / LMS / NLMS load-mass estimators (paper 000, (24)-(30)) on synthetic noisy data.

The synthetic arm here is *not* the estimator's model: it has a different
arm inertia than the estimator's initial guess, the load's own inertia,
Coulomb friction and torque noise, so a perfect fit is impossible.
"""
import math

import numpy as np
import pytest

from sea_control.core.gating import EstimationGate, WindowGate
from sea_control.core.mass_estimation import (
    EstimatorConfig,
    LMSMassEstimator,
    RLSMassEstimator,
    calibrate_tau_scale,
    config_from,
    estimator_specs,
    lms_mu_for_time_constant,
)
from sea_control.params import ParamError, ParamTable

T_S = 1e-3
R = 0.2          # load radius [m]
J_A_TRUE = 0.062  # true arm inertia [kg m^2]
J_A_NOM = 0.05   # estimator's nominal guess


def synthetic_run(masses, seed=0, cycles_per_load=2, noise=0.05, f_hz=0.7, amp=0.35):
    """Sinusoid theta = amp cos(w t) (lowest points at (k + 1/2)/f), hold at the top for one cycle, where the load changes.

    Returns t, theta, theta_ddot_est, tau_L, m_true, window centres.
    """
    rng = np.random.default_rng(seed)
    w = 2 * math.pi * f_hz
    period = 1.0 / f_hz
    t_list, th, thdd, m_list, centres = [], [], [], [], []
    t0 = 0.0
    for m in masses:
        n = int(round((cycles_per_load + 1) * period / T_S))
        tt = t0 + np.arange(n) * T_S
        tl = tt - t0
        moving = tl < cycles_per_load * period
        th_s = np.where(moving, amp * np.cos(w * tl), amp)
        thdd_s = np.where(moving, -amp * w * w * np.cos(w * tl), 0.0)
        centres += [t0 + (k + 0.5) * period for k in range(cycles_per_load)]
        t_list.append(tt); th.append(th_s); thdd.append(thdd_s); m_list.append(np.full(n, m))
        t0 = tt[-1] + T_S
    t = np.concatenate(t_list); th = np.concatenate(th); thdd = np.concatenate(thdd); m = np.concatenate(m_list)
    thd = np.gradient(th, T_S)
    tau = (J_A_TRUE + m * R * R) * thdd - m * 9.81 * R * np.cos(th) + 0.05 * np.tanh(thd / 0.01)
    tau = tau + noise * rng.standard_normal(t.size)
    thdd_est = thdd + 0.2 * rng.standard_normal(t.size)   # Kalman-like acceleration noise [rad/s^2]
    return t, th, thdd_est, tau, m, centres


def run_estimator(est, t, th, thdd, tau, centres, half_width=0.3):
    gate = EstimationGate(WindowGate(centres, half_width))
    m_hat = np.empty_like(t)
    active = np.zeros(t.size, bool)
    for k in range(t.size):
        active[k] = gate.update(t[k], th[k], tau[k])
        m_hat[k] = est.update(th[k], thdd[k], tau[k], active[k])
    return m_hat, active


def window_end_errors(m_hat, m_true, active):
    """Relative error [%] at the end of every window with m > 0; absolute [kg] for m = 0."""
    ends = np.flatnonzero(active[:-1] & ~active[1:])
    rel, absz = [], []
    for k in ends:
        if m_true[k] > 0:
            rel.append(100 * abs(m_hat[k] - m_true[k]) / m_true[k])
        else:
            absz.append(abs(m_hat[k]))
    return np.array(rel), np.array(absz)


CFG = EstimatorConfig(r=R, r_I=R, J_a0=J_A_NOM, P0_J=1e-3)


@pytest.fixture(scope="module")
def data_up():
    return synthetic_run([2.5, 5.0, 7.5, 0.0, 5.0], seed=1)


def test_rls_recovers_mass_in_windows(data_up):
    t, th, thdd, tau, m, centres = data_up
    m_hat, active = run_estimator(RLSMassEstimator(CFG), t, th, thdd, tau, centres)
    rel, absz = window_end_errors(m_hat, m, active)
    assert rel.size == 8 and absz.size == 2
    assert rel.max() < 1.0, rel          # < 1 % at the end of every window, even the first after a change
    assert absz.max() < 0.03, absz       # 0 kg recovered within 30 g
    assert np.all(np.isfinite(m_hat))


def test_window_trap_without_reset(data_up):
    """lambda = 1 and no reset at the window start cannot forget the previous load."""
    t, th, thdd, tau, m, centres = data_up
    m_hat, active = run_estimator(RLSMassEstimator(CFG, reset_on_window=False), t, th, thdd, tau, centres)
    rel, _ = window_end_errors(m_hat, m, active)
    assert rel.max() > 5.0, rel


def test_lms_paper_like_is_10x_worse(data_up):
    t, th, thdd, tau, m, centres = data_up
    mu = lms_mu_for_time_constant(0.41, R, T_S)
    m_rls, act = run_estimator(RLSMassEstimator(CFG), t, th, thdd, tau, centres)
    m_lms, _ = run_estimator(LMSMassEstimator(CFG, mu=mu), t, th, thdd, tau, centres)
    e_rls, _ = window_end_errors(m_rls, m, act)
    e_lms, _ = window_end_errors(m_lms, m, act)
    assert e_lms.mean() > 10 * e_rls.mean(), (e_lms.mean(), e_rls.mean())
    m_nlms, _ = run_estimator(LMSMassEstimator(CFG, mu=0.05, normalized=True), t, th, thdd, tau, centres)
    e_nlms, _ = window_end_errors(m_nlms, m, act)
    assert np.isfinite(e_nlms).all() and e_nlms.mean() > e_rls.mean()


@pytest.mark.parametrize("lam", [1.0, 0.99, 0.9])
@pytest.mark.parametrize("inp", [(0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0), (0.3, 2.0, -4.0), (1e3, 1e6, 1e6)])
def test_rls_finite_and_bounded_on_zero_and_constant_input(lam, inp):
    est = RLSMassEstimator(CFG, lam=lam, P_max=2e3)
    for _ in range(20000):
        m_hat = est.update(*inp, True)
    P = np.array(est.P)
    assert np.all(np.isfinite(P)) and math.isfinite(m_hat) and math.isfinite(est.J_a_hat)
    assert np.trace(P) <= 2e3 * (1 + 1e-12)
    assert np.all(np.linalg.eigvalsh(P) >= -1e-9)    # still a covariance
    for normalized in (False, True):
        lms = LMSMassEstimator(CFG, mu=1e-4 if not normalized else 0.5, normalized=normalized)
        for _ in range(2000):
            v = lms.update(*inp[:2], inp[2] * 1e-3, True)
        assert math.isfinite(v)


def test_inactive_gate_freezes_everything():
    est = RLSMassEstimator(CFG, lam=0.9)
    P0 = est.P
    for _ in range(1000):
        est.update(0.1, 1.0, -5.0, False)
    assert est.P == P0 and est.m_hat == CFG.m0 and est.n_updates == 0


def test_non_finite_input_is_skipped_and_counted():
    est = RLSMassEstimator(CFG)
    est.update(float("nan"), 0.0, -1.0, True)
    est.update(0.0, float("inf"), -1.0, True)
    assert est.n_skipped == 2 and est.m_hat == 0.0 and np.isfinite(est.P).all()


@pytest.mark.parametrize(
    "kw, text",
    [
        ({"lam": 0.0}, "forgetting factor"),
        ({"lam": 1.2}, "forgetting factor"),
        ({"lam": -0.5}, "forgetting factor"),
        ({"m0": -1.0}, "negative mass"),
        ({"P0_m": 0.0}, "covariance"),
        ({"lam": float("nan")}, "not finite"),
    ],
)
def test_bad_params_rejected_with_reason(kw, text):
    with pytest.raises(ParamError, match=text):
        RLSMassEstimator(CFG, **kw)
    est = RLSMassEstimator(CFG)
    with pytest.raises(ParamError, match=text):
        est.set_params(kw)
    assert est.cfg == CFG.checked()            # nothing changed


def test_window_reset_survives_a_skipped_first_sample():
    """The covariance reset belongs to the window's first *used* sample: a non-finite first sample
    (a dropped measurement) must not use up the window start and bring back the window trap."""
    tau = lambda m: -9.81 * CFG.r * m                      # static arm at theta = 0: tau_L = -m g r
    ests = {}
    for first in ("finite", "nan"):
        est = RLSMassEstimator(CFG)
        for _ in range(2000):                               # window 1: 5 kg, P converges
            est.update(0.0, 0.0, tau(5.0), True)
        est.update(0.0, 0.0, tau(5.0), False)               # pause: the load changes
        est.update(float("nan") if first == "nan" else 0.0, 0.0, tau(2.5), True)
        for _ in range(5):                                   # window 2: 2.5 kg
            est.update(0.0, 0.0, tau(2.5), True)
        ests[first] = est
    assert ests["nan"].n_skipped == 1
    for est in ests.values():
        assert est.m_hat == pytest.approx(2.5, rel=1e-3), est.m_hat


def test_nlms_step_bound_holds_at_runtime_too():
    """0 < mu < 2 is checked by set_params as by the constructor (mu = 5 diverged to -2.5e30)."""
    est = LMSMassEstimator(CFG, mu=0.5, normalized=True)
    with pytest.raises(ParamError, match="NLMS: mu = 5.0 is out of range: expected 0 < mu < 2"):
        est.set_params({"mu": 5.0})
    assert est.cfg.mu == 0.5 and est._pending is None
    LMSMassEstimator(CFG, mu=0.5).set_params({"mu": 5.0})   # plain LMS: a step size, guarded per sample


def test_param_table_rejects_bad_values():
    t = ParamTable("impedance_controller", estimator_specs())
    assert "0 < mass_estimator.lam <= 1" in t.validate_one("mass_estimator.lam", 1.5)
    assert "out of range" in t.validate_one("mass_estimator.m0", -2.0)
    assert t.validate_one("mass_estimator.lam", 1.0) is None


def test_set_params_applies_at_next_update():
    est = RLSMassEstimator(CFG)
    est.set_params({"lam": 0.95})
    assert est.cfg.lam == 1.0
    est.update(0.0, 0.0, -1.0, True)
    assert est.cfg.lam == 0.95


def test_calibration_factor():
    assert calibrate_tau_scale(5.0, 5.115) == pytest.approx(5.0 / 5.115)
    with pytest.raises(ParamError, match="reference mass"):
        calibrate_tau_scale(0.0, 1.0)
    with pytest.raises(ParamError, match="calibration run failed"):
        calibrate_tau_scale(5.0, float("nan"))



def test_gate_window_and_excitation_check():
    """+-0.3 s around each lowest point, and inside a window only where the gravity regressor and the
    torque are large enough (|cos theta| >= cos_min, |tau_L| >= tau_min)."""
    gate = EstimationGate(WindowGate([1.0, 4.0], 0.3), cos_min=0.2, tau_min=0.5)
    assert gate.update(1.29, 0.0, 1.0) and gate.update(3.71, 0.0, 1.0)
    assert not gate.update(1.31, 0.0, 1.0) and not gate.update(2.5, 0.0, 1.0)      # outside the windows
    assert not gate.update(1.0, math.radians(85.0), 1.0)                            # |cos| = 0.087 < 0.2
    assert gate.update(1.0, math.radians(75.0), 1.0)                                # |cos| = 0.26
    assert not gate.update(1.0, 0.0, 0.4) and gate.update(1.0, 0.0, -0.6)          # torque resolvable
    assert not gate.update(1.0, float("nan"), 1.0)
    with pytest.raises(ParamError, match="cos_min"):
        EstimationGate(WindowGate([1.0]), cos_min=1.0)


def test_lms_prior_weighting_holds_J_a_like_the_rls_prior() -> None:
    """lms_prior_weight scales the J_a step by P0_J/P0_m: J_a stays at its prior, m still adapts."""
    g, r, J_a, m = 9.81, 0.2, 0.05, 3.0
    theta = np.linspace(-0.6, 0.6, 400)
    theta_ddot = 4.0 * np.sin(7.0 * theta)
    tau = J_a * 1.1 * theta_ddot - m * g * r * np.cos(theta)      # true J_a 10 % above the prior
    out = {}
    for weighted in (False, True):
        est = LMSMassEstimator(EstimatorConfig(r=r, J_a0=J_a, mu=0.01, lms_prior_weight=weighted))
        for th, thdd, tl in zip(theta, theta_ddot, tau):
            est.update(float(th), float(thdd), float(tl), True)
        out[weighted] = (est.J_a_hat, est.m_hat)
    assert abs(out[False][0] - J_a) > 1e-4                          # plain LMS moves J_a
    assert abs(out[True][0] - J_a) < 1e-6 * J_a                     # weighted: held at the prior (step x 1e-9)
    assert abs(out[True][1] - m) < 0.05 * m                          # and m still converges
    spec_names = [s.name for s in estimator_specs()]
    assert "mass_estimator.lms_prior_weight" in spec_names
    assert config_from({"mass_estimator.lms_prior_weight": True}, r=r, J_a0=J_a).lms_prior_weight
