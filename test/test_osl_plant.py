"""True OSL testbed plant (paper 001, (1)-(12)) and its unmodelled effects."""
import math

import numpy as np
import pytest

from sea_control.core.osl_model import testbed_ss as ss_model, zoh
from sea_control.params import ParamError
from sea_sim.osl_testbed import EFFECTS, OSLTestbed, plant_table

OFF = {f"enable.{e}": False for e in EFFECTS}


def test_frictionless_plant_is_the_exact_zoh_model() -> None:
    pl = OSLTestbed(plant_table().resolve({**OFF, "latency_samples": 2}))
    A, B, _ = ss_model(pl.nominal)
    Ak, Bk = zoh(A[:2, :2], B[:2, :1], pl.T_s)
    x = np.zeros(2)
    u = [0.0, 0.0] + [1.0 + 0.5 * math.sin(0.1 * k) for k in range(300)]
    for k in range(300):
        pl.step(u[k + 2], 0.0)
        x = Ak @ x + Bk[:, 0] * u[k]     # latency 2: u_k computed at k acts over [t_{k+2}, t_{k+3})
    tr = pl.truth()
    assert tr["phi_a"] == pytest.approx(x[0], rel=1e-9)
    assert tr["phi_a_dot"] == pytest.approx(x[1], rel=1e-9)


def test_mismatch_is_applied_and_on_by_default() -> None:
    pl = OSLTestbed(plant_table().resolve())
    assert pl.true.K_t == pytest.approx(pl.nominal.K_t * 0.97)
    assert pl.true.J == pytest.approx(pl.nominal.J * 1.05)
    assert all(plant_table().defaults()[f"enable.{e}"] for e in EFFECTS)


def test_quantisation_noise_and_seed() -> None:
    p = plant_table().resolve({"enable.noise": False})
    pl = OSLTestbed(p)
    for _ in range(50):
        pl.step(3.0, 0.0)
    q = math.radians(0.022)
    m = pl.measure()
    assert abs(m.phi_a / q - round(m.phi_a / q)) < 1e-9 and abs(m.phi_a - pl.truth()["phi_a"]) <= q / 2
    a, b = OSLTestbed(plant_table().resolve(), seed=3), OSLTestbed(plant_table().resolve(), seed=3)
    c = OSLTestbed(plant_table().resolve(), seed=4)
    for pl in (a, b, c):
        pl.step(1.0, 0.0)
    assert a.measure() == b.measure() and a.measure().phi_a_dot != c.measure().phi_a_dot
    assert a.measure() == a.measure()


def test_saturation_at_supply_voltage() -> None:
    pl = OSLTestbed(plant_table().resolve({"v_supply": 24.0}))
    pl.step(100.0, 0.0)
    pl.step(0.0, 0.0)
    assert pl.truth()["V_applied"] == 24.0


@pytest.mark.parametrize("L_a", [0.0, 0.28e-3])   # eq. (2), and with the armature inductance (tau_e 1 ms)
def test_stiction_holds_then_breaks_away_without_chatter(L_a: float) -> None:
    p = plant_table().resolve({**OFF, "enable.coulomb": True, "enable.stiction": True,
                               "friction.coulomb_nm": 0.02, "friction.stiction_nm": 0.03,
                               "electrical.inductance_h": L_a})
    pl = OSLTestbed(p)
    # holding torque K_t V / R = 0.14 * 0.05 / 0.28 = 0.025 N m < F_s: stays stuck, velocity exactly 0
    for _ in range(200):
        pl.step(0.05, 0.0)
        assert pl.truth()["phi_a_dot"] == 0.0
    # 0.035 N m > F_s: breaks away
    for _ in range(50):
        pl.step(0.07, 0.0)
    assert pl.truth()["phi_a_dot"] > 0.0


def test_bad_parameters_and_inputs_rejected() -> None:
    with pytest.raises(ParamError, match=r"expected stiction >= Coulomb"):
        plant_table().resolve({"friction.stiction_nm": 0.01, "friction.coulomb_nm": 0.02})
    with pytest.raises(ParamError, match=r"env.mode = 'robot' is not allowed"):
        plant_table().resolve({"env.mode": "robot"})
    pl = OSLTestbed(plant_table().resolve())
    with pytest.raises(ParamError, match="read-only"):
        pl.set_params({"latency_samples": 3})
    with pytest.raises(ParamError, match="mismatch.R"):
        pl.set_params({"mismatch.R": 20.0, "friction.coulomb_nm": 0.1})
    assert pl.params["friction.coulomb_nm"] == 0.02
    with pytest.raises(ValueError, match="V_a = nan is not finite"):
        pl.step(float("nan"), 0.0)


# --- stiction: no hunting after a growing perturbation burst (FSF only; the DOB variant is B's) ----
from sea_control.core.fsf import FSFController, fsf_table  # noqa: E402

PRED = {"predictor.enable": True}


@pytest.mark.parametrize("latency, fsf_set, plant_set", [
    (1, {}, {}),                                                   # the paper's law
    (1, PRED, {}),
    (4, {**PRED, "predictor.env_order": 2}, {}),
    (4, PRED, {"enable.noise": False}),                            # order 3, window 2 amplifies noise at d = 4 (docs)
    (4, {**PRED, "predictor.env_window": 4}, {}),                  # a longer fit window tames it
])
def test_stiction_no_hunting_after_growing_burst(latency, fsf_set, plant_set) -> None:
    plant = OSLTestbed(plant_table().resolve({"latency_samples": latency, **plant_set}))
    fsf = FSFController(fsf_table().resolve({"latency_samples": latency, **fsf_set}))
    T, w, t_burst = plant.T_s, 2 * math.pi * 3.0, 1.5            # 3 Hz burst growing to 0.05 rad, then hold
    slip, tail = 0, []
    for k in range(int(3.5 / T)):
        tn = (k + 1) * T
        on = tn < t_burst
        A = 0.05 * tn / t_burst if on else 0.0
        V = fsf.update(plant.measure(), 0.0, 0.0)
        plant.step(V, A * math.sin(w * tn), A * w * math.cos(w * tn) if on else 0.0)
        tr = plant.truth()
        slip += tr["phi_a_dot"] != 0.0
        if tr["t"] > 2.5:
            tail.append(tr["tau_s"])
    amplitude = float(np.ptp(tail))
    print(f"hunting amplitude (tau_s peak-to-peak, last 1 s), latency {latency}, {fsf_set}: {amplitude:.2e} N m")
    assert slip > 100                      # the burst really broke stiction
    assert amplitude < 0.05, amplitude     # < 5 % of the joint-frame Coulomb band N F_c = 1 N m


def test_realistic_env_motor_cannot_impose_01_rad_at_50hz() -> None:
    ideal = OSLTestbed(plant_table().resolve())
    real = OSLTestbed(plant_table().resolve({"env.mode": "motor"}))
    w, amp = 2 * math.pi * 50.0, 0.1
    th_i, th_r, v_r = [], [], []
    for k in range(450):
        tn = (k + 1) * ideal.T_s
        for pl in (ideal, real):
            pl.step(0.0, amp * math.sin(w * tn), amp * w * math.cos(w * tn))
        th_i.append(ideal.truth()["theta_j"]); th_r.append(real.truth()["theta_j"]); v_r.append(real.truth()["theta_j_dot"])
    assert np.ptp(th_i[225:]) == pytest.approx(0.2, rel=2e-2)   # 9 samples per cycle
    assert np.max(np.abs(v_r)) <= real.params["env.max_speed_rad_s"] + 1e-9
    assert np.ptp(th_r[225:]) < 0.2 * 0.2          # speed-limited: about a sixth of the commanded swing
    # a slow 0.5 Hz, 0.1 rad command is followed closely by the realistic motor
    real.reset()
    err = 0.0
    for k in range(900):
        tn = (k + 1) * real.T_s
        cmd = 0.1 * math.sin(math.pi * tn)
        real.step(0.0, cmd, 0.1 * math.pi * math.cos(math.pi * tn))
        err = max(err, abs(real.truth()["theta_j"] - cmd))
    assert err < 1e-3


def test_optional_current_limit() -> None:
    p = plant_table().resolve({**OFF, "enable.current_limit": True, "i_max_a": 10.0})
    pl = OSLTestbed(p)
    pl.step(20.0, 0.0)                     # applies the FIFO's initial 0 V
    pl.step(20.0, 0.0)                     # 20 V would drive 71 A; limited to 10 A
    dv = pl.truth()["phi_a_dot"]
    assert dv == pytest.approx(pl.true.K_t * 10.0 * pl.T_s / pl.true.J, rel=0.05)   # K_t I_max T_s / J
    assert pl.truth()["V_applied"] < 20.0
    assert not plant_table().defaults()["enable.current_limit"]


def test_optional_driver_deadband() -> None:
    """driver.deadband_v: V -> sign(V) max(abs(V) - V_db, 0) after the supply clip; 0 (none) by default."""
    assert plant_table().defaults()["driver.deadband_v"] == 0.0
    pl = OSLTestbed(plant_table().resolve({**OFF, "enable.saturation": True, "v_supply": 48.0, "driver.deadband_v": 2.5}))
    applied = []
    for V in (0.0, 2.0, -2.0, 10.0, -10.0, 60.0):    # latency 1: each applied one step later
        pl.step(V, 0.0)
        applied.append(pl.truth()["V_applied"])
    pl.step(0.0, 0.0)
    applied.append(pl.truth()["V_applied"])
    assert applied == [0.0, 0.0, 0.0, 0.0, 7.5, -7.5, 45.5]
    with pytest.raises(ParamError, match="deadband_v"):
        plant_table().resolve({"driver.deadband_v": -1.0})


def _rate_ratio(pl: OSLTestbed, f: float, cycles: int = 6) -> complex:
    """Measured phi_j' over true N theta_j' at f Hz (phasors over the last cycles), ideal env motor."""
    T, w, A = pl.T_s, 2 * math.pi * f, 0.02
    n0, n = int(round(1.0 / f / T)), int(round(cycles / f / T))
    meas, true, t = [], [], []
    for k in range(n0 + n):
        tn = (k + 1) * T
        pl.step(0.0, A * math.sin(w * tn), A * w * math.cos(w * tn))
        if k >= n0:
            meas.append(pl.measure().phi_j_dot); true.append(pl.truth()["phi_j_dot"]); t.append(pl.truth()["t"])
    E = np.exp(-1j * w * np.array(t))
    return complex(np.dot(meas, E) / np.dot(true, E))


def test_velocity_filter_lags_the_rate_estimate_and_is_off_by_default() -> None:
    """velocity_filter_hz: one pole in the driver's rate estimate (no published figure, so 0 = off).
    At 20 Hz behind an 80 Hz pole the measured rate is 1/(1 + j f/f_v): -3.0 % and -14.0 deg."""
    assert plant_table().defaults()["velocity_filter_hz"] == 0.0
    r0 = _rate_ratio(OSLTestbed(plant_table().resolve(OFF)), 20.0)
    assert abs(r0 - 1) < 1e-9
    r = _rate_ratio(OSLTestbed(plant_table().resolve({**OFF, "velocity_filter_hz": 80.0})), 20.0)
    want = 1 / (1 + 1j * 20.0 / 80.0)
    assert abs(abs(r) / abs(want) - 1) < 0.01 and abs(math.degrees(np.angle(r / want))) < 1.0, (r, want)


def test_velocity_filter_converges_to_the_true_rate_and_switches_on_without_a_jump() -> None:
    """A very high cutoff must reproduce the unfiltered rate (both channels fed end-of-substep rates);
    switching the filter on while the joint moves starts it at the true rates, not at stale ones."""
    r = _rate_ratio(OSLTestbed(plant_table().resolve({**OFF, "velocity_filter_hz": 1e5})), 50.0)
    assert abs(r - 1) < 2e-3, r
    pl = OSLTestbed(plant_table().resolve(OFF))
    T, w = pl.T_s, 2 * math.pi * 2.0
    for k in range(100):
        tn = (k + 1) * T
        pl.step(0.0, 0.1 * math.sin(w * tn), 0.1 * w * math.cos(w * tn))
    before = pl.measure().phi_j_dot
    pl.set_params({"velocity_filter_hz": 10.0})
    assert pl.measure().phi_j_dot == pytest.approx(before, rel=1e-12)


def test_spring_rate_mismatch_is_invisible_to_the_encoder_metric() -> None:
    """mismatch.K_s = -20 %: the FSF (paper law, d = 1, all other effects off) renders the same encoder-level
    compliance (tau_s = K_s,nominal (phi_j - phi_a) / N, the paper's metric) within 0.5 % at 0.5 Hz, while the
    true spring torque is 20 % lower, so the true compliance is 25 % higher. Neither the FSF nor the DOB can
    see a spring-rate error: K_s must be calibrated (measured with the calibrated testbed: the DOB-off
    column moves by <= 0.3 point for +-20 %)."""
    pl = OSLTestbed(plant_table().resolve({**OFF, "enable.mismatch": True, "mismatch.K_t": 0.0, "mismatch.R": 0.0,
                                           "mismatch.J": 0.0, "mismatch.b": 0.0, "mismatch.K_s": -0.2}))
    fsf = FSFController(fsf_table().resolve())
    T, f, A = pl.T_s, 0.5, 0.02
    w, N, K_s = 2 * math.pi * f, pl.nominal.N, pl.nominal.K_s
    t, th, enc, true = [], [], [], []
    for k in range(int(round(3 / f / T))):
        m = pl.measure()
        if k * T >= 1 / f:
            t.append(m.t); th.append(m.phi_j / N); enc.append(K_s * (m.phi_j - m.phi_a) / N); true.append(pl.truth()["tau_s"])
        tn = (k + 1) * T
        pl.step(fsf.update(m, 0.0, 0.0), A * math.sin(w * tn), A * w * math.cos(w * tn))
    E = np.exp(-1j * w * np.array(t))
    ph = lambda x: complex(np.dot(x, E))                      # noqa: E731
    num, den = fsf.design.compliance_tf()
    Cd = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
    assert abs(abs(ph(th) / ph(enc) / Cd) - 1) < 0.005
    assert abs(ph(th) / ph(true) / Cd) == pytest.approx(1.25, rel=0.01)
