"""True RFSEA plant, nominal model and linkage kinematics (paper 000, (1)-(2), (8)-(9), (14)-(19))."""
import math

import numpy as np
import pytest

from sea_control.core.linkage import (LinkageGeometry, arm_from_actuator, f_phi, gravity_ff_force, phi_of_theta,
                                      theta_of_xl, xl_of_theta)
from sea_control.core.rfsea_model import RFSEAParams, force_plant_tf, rfsea_ss
from sea_control.params import ParamError
from sea_sim.rfsea_linkage import RFSEAPlant, plant_table


def test_table1_derived_quantities():
    p = RFSEAParams()
    assert p.M_r == pytest.approx(551.0, abs=0.5)          # N_m^2 J_m (errata: 551 kg)
    assert p.K_s == 166712.0 and p.N_m == 9425.0
    num, den = force_plant_tf(p)                             # P_n (8)-(9) from Table I's literal values:
    J_m, B_m, M_s, B_s, K_s, N_m = 6.2e-6, 2.14e-4, 1.6, 200.0, 166712.0, 9425.0
    assert list(den) == pytest.approx([N_m**2 * J_m + M_s, N_m**2 * B_m + B_s, K_s], rel=1e-12)   # 552.35 kg, ...
    assert list(num) == pytest.approx([K_s], rel=1e-12)
    assert np.sqrt(den[2] / den[0]) / (2 * np.pi) == pytest.approx(2.765, abs=5e-4)     # f_n [Hz]
    assert den[1] / (2 * np.sqrt(den[2] * den[0])) == pytest.approx(1.0009, abs=1e-4)   # zeta: about critical
    A, B, C, D = rfsea_ss(p, 2.5)
    ev = np.linalg.eigvals(A)
    assert np.all(ev.real < 1e-9)                           # passive: no unstable mode
    # static: a motor torque against a locked-free load moves x_l freely (one rigid mode)
    assert np.sum(np.abs(ev) < 1e-6) == 1


def test_locked_plant_matches_derived_Pn():
    """With mismatch and effects off, the locked true plant's force step equals P_n (8)-(9) as derived."""
    off = {f"mismatch.{k}": 0.0 for k in ("K_s", "J_m", "B_m", "M_s", "B_s", "B_l", "k_tau", "J_a", "r", "l2")}
    off.update({"arm_locked": True, "effects.motor_friction": False, "effects.screw_friction": False,
                "effects.quantisation": False, "effects.noise": False, "init_hold": False})
    plant = RFSEAPlant(off)
    p = plant.nominal
    F_m = 10.0
    F = []
    for _ in range(400):
        F.append(plant.measure().F_s)
        plant.step(F_m / p.N_m)
    F = np.array(F)
    # P_n is critically damped (zeta = 1.0): step response K (1 - (1 + w t) e^{-w t}), delayed 1 sample
    w, zeta = p.omega_n, p.B_n / (2 * math.sqrt(p.K_n * p.M_n))
    assert zeta == pytest.approx(1.0, abs=0.02)
    t = np.arange(400) * p.T_s - 2 * p.T_s
    ref = np.where(t > 0, F_m * (1 - (1 + w * t) * np.exp(-w * t)), 0.0)
    assert np.max(np.abs(F - ref)) < 0.02 * F_m


def test_linkage_round_trip_and_transmission():
    g = LinkageGeometry()
    for th in (-0.5, 0.0, 0.4, 0.9):
        assert theta_of_xl(xl_of_theta(th, g), g) == pytest.approx(th, abs=1e-12)
        phi = phi_of_theta(th, g)
        h = 1e-7   # f = dL/dphi, (15) corrected
        assert f_phi(phi, g) == pytest.approx((xl_of_theta(th + h, g) - xl_of_theta(th - h, g)) / (2 * h), rel=1e-6)
    # rate / acceleration mapping is the exact derivative chain
    th0, thd, thdd = 0.3, 0.7, -1.1
    h = 1e-5
    xl = [xl_of_theta(th0 + thd * s + 0.5 * thdd * s * s, g) for s in (-h, 0.0, h)]
    x_dot, x_ddot = (xl[2] - xl[0]) / (2 * h), (xl[2] - 2 * xl[1] + xl[0]) / h**2
    th, td, tdd = arm_from_actuator(xl[1], x_dot, x_ddot, g)
    assert (th, td) == pytest.approx((th0, thd), abs=1e-6) and tdd == pytest.approx(thdd, abs=1e-3)


def test_gravity_ff_holds_the_arm():
    """F_l = -f^-1 tau_g (31, sign corrected) holds a loaded arm: the plant starts at rest and stays."""
    plant = RFSEAPlant({"load.masses": [5.0], "theta_0": 0.3, "effects.noise": False})
    tau0 = plant.measure().tau_m
    assert tau0 * plant.N_m * plant.k_tau == pytest.approx(
        gravity_ff_force(5.0, 0.3, plant.g) * (plant.r_c / plant.g.r), rel=0.02)
    for _ in range(300):
        plant.step(tau0)
    assert abs(plant.truth()["theta"] - 0.3) < 1e-3


#: Spring encoder step [m]: 20 000 counts/rev (Section II: 5000 lines, interpolated), one rev spanning the
#: full 897.2 N range over K_s = 166712 N/m (Section II's "5.38 N per 1 mm" read as 897.2 N / 166.7 N/mm =
#: 5.38 mm; docs/readme/rfsea_plant_kalman_force.md): 0.269 um, 0.045 N per count.
DX_SPRING_PAPER = 897.2 / 166712.0 / 20000


def test_encoders_quantise_to_the_papers_resolution() -> None:
    """The spring encoder step is the paper's, in the plant's defaults and in config/rfsea_linkage.yaml (which
    rounds m_per_rev to 0.0053817361 m, 1.3e-8 relative), and it is the step the Kalman filter assumes
    (``state_estimator.spring.resolution``, its measurement variance q^2 / 12): if the two drift apart the
    filter's r is silently wrong. The motor encoder likewise: 4096 counts/rev (our choice, not in the paper)
    against ``motor.resolution``. With a 5 kg load the spring is deflected by about 4660 counts and the
    seeded 0.3-count noise makes the samples differ, so the measured values are multiples of the paper's
    step and the smallest difference between two samples is one step (a coarser or finer encoder fails)."""
    from sea_control.core.kalman import KalmanEstimator
    from sea_control.params import load_params_file
    from sea_control.share import config_path

    plant = RFSEAPlant({"load.masses": [5.0]})
    assert plant.dx_s == pytest.approx(DX_SPRING_PAPER, rel=1e-12)
    yaml_plant = RFSEAPlant(load_params_file(config_path("rfsea_linkage"))["plant_sim"])
    assert yaml_plant.dx_s == pytest.approx(DX_SPRING_PAPER, rel=1e-7)
    assert plant.dth_m == pytest.approx(2 * math.pi / 4096, rel=1e-12)
    est = KalmanEstimator({}).params
    assert est["spring.resolution"] == pytest.approx(plant.dx_s, rel=1e-12)
    assert est["motor.resolution"] == pytest.approx(plant.dth_m, rel=1e-12)
    xs = []
    for _ in range(200):
        y = plant.measure()
        xs.append(y.x_s)
        plant.step(y.tau_m)                                  # hold the static torque: the arm stays put
    n = np.array(xs) / DX_SPRING_PAPER                       # measured: 4660 ... 4662 counts
    assert np.min(np.abs(n)) > 1000
    assert np.max(np.abs(n - np.round(n))) < 1e-6
    steps = np.diff(np.unique(np.round(n)))
    assert steps.size >= 1 and steps.min() == 1.0


def test_unmodelled_effects_are_on_and_switchable():
    on = RFSEAPlant({"load.masses": [5.0]})
    assert on.M_s > 0 and on.tau_c > 0 and on.F_c_screw > 0 and on.beta != 0 and on.k_tau != 1.0
    off = RFSEAPlant({"load.masses": [5.0], "effects.spring_side_mass": False, "effects.screw_friction": False,
                      "effects.com_offset": False})
    assert off.M_s == 0 and off.F_c_screw == 0 and off.beta == 0 and off.r_c == off.g.r


def test_latency_and_load_events():
    plant = RFSEAPlant({"latency_samples": 3, "load.times": [0.0, 0.005], "load.masses": [0.0, 2.5],
                        "init_hold": False})
    for k in range(3):
        assert plant.measure().tau_m == 0.0
        plant.step(0.01 * (k + 1))
    assert plant.measure().tau_m == pytest.approx(0.01)      # u_0 applies over [t_3, t_4)
    for _ in range(3):
        plant.step(0.0)
    assert plant.truth()["m_true"] == 2.5


@pytest.mark.parametrize("changes, words", [
    ({"load.masses": [2.5, -1.0], "load.times": [0.0, 1.0]}, "out of range"),
    ({"geometry.l1": 0.05}, "cannot close"),
    ({"mismatch.K_s": 0.9}, "out of range"),
    ({"load.masses": [1.0, 2.0]}, "same non-zero number"),
    ({"theta_0": 1.5}, "outside the arm range"),
    ({"geometry.L_min": 0.3}, "L_max"),
    ({"spring_encoder.counts_per_rev": 0}, "out of range"),
])
def test_bad_parameters_rejected_with_reason(changes, words):
    with pytest.raises(ParamError, match=words):
        plant_table().resolve(changes)


def test_set_params_validates_first_and_read_only():
    plant = RFSEAPlant()
    with pytest.raises(ParamError, match="read-only"):
        plant.set_params({"substeps": 20})
    with pytest.raises(ParamError):
        plant.set_params({"mismatch.K_s": 2.0})
    assert plant.params["mismatch.K_s"] == 0.02
    plant.set_params({"mismatch.K_s": 0.0})
    assert plant.K_s == plant.nominal.K_s
    with pytest.raises(ParamError, match="mass"):
        plant.set_load(-2.0)
    with pytest.raises(ParamError, match="not finite"):
        plant.step(float("nan"))


def _ls_mass(plant_params):
    """Least-squares fit of (18), tau_L = J_a theta'' - m g r cos(theta), on the loop's own estimates."""
    from sea_control.experiments.rfsea_loop import RFSEALoop

    loop = RFSEALoop({"plant_sim": plant_params}, seed=0, m_hat0=5.0)
    t = np.arange(4000) * loop.T_s
    log = loop.run(0.3 * (1 - np.cos(2 * np.pi * 0.25 * t)))
    w = slice(500, None)
    A = np.c_[log.theta_ddot_hat[w], -9.81 * 0.20 * np.cos(log.theta_hat[w])]
    return np.linalg.lstsq(A, log.tau_L_hat[w], rcond=None)[0][1]


def test_unmodelled_effects_make_a_perfect_fit_impossible():
    """With mismatch and the (18)-violating effects on (default), even a batch fit of (18) misses the mass;
    with them off it recovers it: the plant is not the estimator's model."""
    m_on = _ls_mass({"load.masses": [5.0]})
    off = {"load.masses": [5.0], "effects.spring_side_mass": False, "effects.screw_friction": False,
           "effects.com_offset": False}
    off.update({f"mismatch.{k}": 0.0 for k in ("K_s", "J_m", "B_m", "M_s", "B_s", "B_l", "k_tau", "J_a", "r", "l2")})
    m_off = _ls_mass(off)
    assert abs(m_off / 5.0 - 1) < 0.005
    assert abs(m_on / 5.0 - 1) > 0.015


def test_plant_conserves_energy_without_damping_and_friction():
    """Checks the Lagrangian of the linkage plant (incl. the f'(phi) theta'^2 term): with B_m = B_s = B_l = 0,
    no friction and no torque, spring + kinetic + gravity energy stays constant while the loaded arm falls."""
    v = {"nominal.B_m": 0.0, "nominal.B_s": 0.0, "nominal.B_l": 0.0, "load.masses": [5.0], "init_hold": False,
         "effects.motor_friction": False, "effects.screw_friction": False, "theta_0": -0.3}
    plant = RFSEAPlant(v)

    def energy():
        tr = plant.truth()
        u = tr["theta_m_dot"] / plant.N_m
        J = plant.g.J_a + plant.m * (plant.r_c**2 + 0.5 * plant.rho**2)
        return (0.5 * plant.M_s * tr["x_s_dot"] ** 2 + 0.5 * plant.M_r * u**2 + 0.5 * J * tr["theta_dot"] ** 2
                + 0.5 * plant.K_s * tr["x_s"] ** 2 - plant.m * 9.81 * plant.r_c * math.sin(tr["theta"] + plant.beta))

    E0 = energy()
    drop = []
    for _ in range(400):
        plant.step(0.0)
        drop.append(energy() - E0)
    moved = plant.truth()["theta"] + 0.3
    assert moved > 0.3                                   # it really fell (gravity did work ~ m g r_c moved)
    work = plant.m * 9.81 * plant.r_c * moved
    assert max(abs(d) for d in drop) < 0.005 * work


def test_rejected_command_changes_nothing():
    plant = RFSEAPlant({"latency_samples": 2, "init_hold": False})
    plant.step(0.01)
    with pytest.raises(ParamError, match="not finite"):
        plant.step(float("inf"))
    assert list(plant.fifo) == [0.0, 0.01] and plant.k == 1


@pytest.mark.parametrize("changes, F_lim", [({}, None), ({"F_max": 300.0}, 300.0)])
def test_command_limits_force_and_motor_torque(changes, F_lim):
    """The applied command is clipped to min(tau_m_max, F_max / N_m) and flagged as saturated."""
    plant = RFSEAPlant({"latency_samples": 1, **changes})     # measure() shows the queued command
    lim = min(plant.params["tau_m_max"], plant.params["F_max"] / plant.N_m)
    if F_lim is not None:
        assert lim == pytest.approx(F_lim / plant.N_m)            # the force limit binds here
    for cmd in (10.0, -10.0, 0.5 * lim):
        plant.step(cmd)
        y = plant.measure()
        assert abs(y.tau_m) == pytest.approx(min(abs(cmd), lim)) and math.copysign(1, y.tau_m) == math.copysign(1, cmd)
        assert y.saturated == (abs(cmd) > lim)


def test_divergence_is_a_reason_not_nan():
    """An in-range value the explicit substep cannot carry (B_m = 1.0, 4700 x Table 1) stops with a
    reason naming the substep and the reflected damping (bad-input review, session 5), instead of NaN."""
    plant = RFSEAPlant({"nominal.B_m": 1.0})
    with pytest.raises(ParamError, match=r"diverged at t = .* raise plant_sim.substeps"):
        for _ in range(2000):
            plant.step(0.05)
            plant.measure()
    ok = RFSEAPlant({})  # the default parameters stay finite over the same run
    for _ in range(2000):
        ok.step(0.05)
        assert math.isfinite(ok.measure().x_s)
