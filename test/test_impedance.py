"""Impedance model (11)-(13) and mass compensation (32)-(33) (paper 000).

The closed loops here are synthetic (a rigid arm with its load's inertia, a PD
position loop with a one-sample delay, torque noise); the full RFSEA loop is
exercised in test_rfsea_mass_experiment.py.
"""
import math

import numpy as np
import pytest

from sea_control.core.impedance import ImpedanceConfig, ImpedanceModel, impedance_specs
from sea_control.params import ParamError, ParamTable

T_S = 1e-3
R, J_A = 0.25, 0.02          # synthetic arm: load radius [m] (the linkage default is 0.20), arm inertia [kg m^2]
G = 9.81
K_P = 400.0                  # arm_loop's PD position gain [N m/rad]


def test_discretisation_step_response():
    K_d, B_d = 150.0, 3.0
    imp = ImpedanceModel(K_d=K_d, B_d=B_d, T_s=T_S)
    tc = B_d / K_d
    y = [imp.update(3.0) for _ in range(int(round(5 * tc / T_S)))]
    k = int(round(tc / T_S)) - 1
    assert y[k] == pytest.approx(3.0 / K_d * (1 - math.exp(-1)), rel=1e-9)   # exact at t = B_d / K_d
    assert y[-1] == pytest.approx(3.0 / K_d, rel=1e-2)
    spring = ImpedanceModel(K_d=K_d, B_d=0.0, T_s=T_S)
    assert spring.update(3.0) == pytest.approx(3.0 / K_d)


def arm_loop(m_true, m_hat_fn, f_hz=0.7, amp=0.35, cycles=2, K_d=150.0, B_d=2.0, seed=0, use_ref=True, **imp_kw):
    """Rigid arm (J_a + m r^2) theta'' = tau_L + m g r cos(theta), theta positive down (16)-(18).

    PD position loop on theta_d = theta_ref + Delta theta, gravity/inertia FF with m_hat,
    one-sample delay; impedance fed only within +-0.3 s of the lowest points (max theta).
    Returns the max theta of the last cycle [rad] and whether it stayed bounded.
    """
    rng = np.random.default_rng(seed)
    w = 2 * math.pi * f_hz
    imp_kw.setdefault("r_I", R)
    imp = ImpedanceModel(K_d=K_d, B_d=B_d, T_s=T_S, r=R, J_a=J_A, **imp_kw)
    J = J_A + m_true * R * R
    Kp, Kv = K_P, 2 * 0.7 * math.sqrt(K_P * J)
    th, thd = 0.0, 0.0
    u_prev = 0.0
    n = int(round(cycles / f_hz / T_S))
    th_log = np.empty(n)
    for k in range(n):
        t = k * T_S
        ref = -amp * math.cos(w * t) + amp     # starts at the top (0), lowest point (max) at (j + 1/2) / f
        ref_d = amp * w * math.sin(w * t)
        ref_dd = amp * w * w * math.cos(w * t)
        thdd = (u_prev + m_true * G * R * math.cos(th)) / J            # true arm acceleration
        tau_meas = u_prev + 0.03 * rng.standard_normal()               # spring-measured tau_L
        m_hat = m_hat_fn(t)
        phase = (t * f_hz) % 1.0
        window = abs(phase - 0.5) * (1.0 / f_hz) <= 0.3
        tau = imp.compensate(tau_meas, m_hat, th, thdd + 0.2 * rng.standard_normal(), ref_dd if use_ref else None) if window else 0.0
        dth = imp.update(tau)
        th_d = ref + dth
        u = Kp * (th_d - th) + Kv * (ref_d - thd) + J_A * ref_dd + m_hat * (R * R * ref_dd - G * R * math.cos(th))
        thd += thdd * T_S
        th += thd * T_S
        u_prev = u
        th_log[k] = th
        if not math.isfinite(th) or abs(th) > 3.0:
            return float("nan"), False
    last = th_log[int(round((cycles - 1) / f_hz / T_S)):]
    return float(last.max()), True


@pytest.fixture(scope="module")
def unloaded():
    return arm_loop(0.0, lambda t: 0.0)[0]


@pytest.mark.parametrize("m", [2.5, 7.5])
def test_path_invariant_with_estimation_not_without(unloaded, m):
    with_est, ok1 = arm_loop(m, lambda t: m)
    without, ok2 = arm_loop(m, lambda t: 0.0)
    assert ok1 and ok2
    dev_with = math.degrees(with_est - unloaded)
    dev_without = math.degrees(without - unloaded)
    assert abs(dev_with) < 0.5, dev_with
    th_dd_low = 0.35 * (2 * math.pi * 0.7) ** 2                     # |theta''| at the lowest point
    expected = math.degrees(m * (G * R + R * R * th_dd_low) / 150.0)  # gravity + inertia torque / K_d
    assert dev_without == pytest.approx(expected, rel=0.2), (dev_without, expected)


def test_gravity_only_leaves_inertia_torque(unloaded) -> None:
    """Paper's (32) alone (r_I = 0) leaves the load's inertia torque at the lowest point.

    Derived: the contact torque is -m r^2 theta'' with theta'' = -amp w^2 there, so the peak moves by
    m r^2 amp w^2 / K_d = 7.5 x 0.0625 x 6.77 / 150 rad = +1.21 deg (leading order; the deviation's own
    acceleration, K_d - m r^2 w^2 in the denominator, gives 1.29). Measured +1.27 deg; full compensation
    -0.0098 deg.
    """
    m = 7.5
    full, _ = arm_loop(m, lambda t: m)
    grav_only, _ = arm_loop(m, lambda t: m, r_I=0.0)
    dev = math.degrees(grav_only - unloaded)
    assert abs(dev) > 2 * abs(math.degrees(full - unloaded))
    expected = math.degrees(m * R * R * 0.35 * (2 * math.pi * 0.7) ** 2 / 150.0)
    assert dev == pytest.approx(expected, rel=0.2), (dev, expected)


def test_stable_when_estimate_overshoots(unloaded) -> None:
    """First window after a load decrease: m_hat = 7.5 kg on a 2.5 kg load, inertia compensated.

    Derived (quasi-static, at the lowest point): the compensation and the PD loop's feedforward both carry
    Delta m = m_hat - m = 5 kg, so the contact torque and the feedforward error are both
    Delta m (r^2 theta_ref'' - g r cos theta), theta_ref'' = -amp w^2, and the peak moves by that over K_d
    (impedance) plus over K_P (the position loop's lag): -6.47 deg with cos theta at theta = 2 amp + the
    deviation (0.83). Measured -6.34 deg. (The audit's -Delta m (g r + r^2 amp w^2) / K_d = -5.5 deg leaves
    out cos theta < 1, +0.9 deg, and the K_P share, -1.85 deg.) The approx also checks the sign: the
    overestimated load holds the arm short of the lowest point.
    """
    peak, ok = arm_loop(2.5, lambda t: 7.5)
    assert ok
    dev = math.degrees(peak - unloaded)
    w = 2 * math.pi * 0.7
    expected = 0.0
    for _ in range(10):                                       # cos theta at the deviated lowest point
        expected = 5.0 * (-R * R * 0.35 * w * w - G * R * math.cos(0.7 + expected)) * (1 / 150.0 + 1 / K_P)
    assert dev == pytest.approx(math.degrees(expected), rel=0.15), (dev, math.degrees(expected))
    _, ok_measured = arm_loop(2.5, lambda t: 7.5, use_ref=False)   # inertia from measured theta'': negative mass
    assert not ok_measured


@pytest.mark.parametrize(
    "kw, text",
    [({"K_d": 0.0}, "K_d > 0"), ({"B_d": -1.0}, "B_d >= 0"), ({"m_ref": -2.0}, "negative mass"),
     ({"contact_sign": 0.5}, "contact_sign"), ({"theta_ddot_lpf_hz": 600.0}, "Nyquist")],
)
def test_bad_params_rejected_with_reason(kw, text):
    with pytest.raises(ParamError, match=text):
        ImpedanceModel(**kw)
    imp = ImpedanceModel()
    with pytest.raises(ParamError, match=text):
        imp.set_params(kw)
    assert imp.cfg == ImpedanceConfig()


def test_non_finite_torque_rejected():
    with pytest.raises(ParamError, match="not finite"):
        ImpedanceModel().update(float("nan"))


def test_param_table():
    t = ParamTable("impedance_controller", impedance_specs())
    assert "out of range" in t.validate_one("impedance.K_d", 0.0)
    assert "out of range" in t.validate_one("impedance.m_ref", -1.0)
