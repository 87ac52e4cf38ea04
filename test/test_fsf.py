"""FSF compliance shaping (paper 001, (22)-(33)): Table II, rejections, sampled loop."""
import math
from typing import Dict, Tuple

import numpy as np
import pytest

from sea_control.core.fsf import (FSFController, FSFDesignError, design_fsf, discrete_loop_poles,
                                  fsf_table)
from sea_control.core.osl_model import OSLParams
from sea_control.params import ParamError

TABLE_II = {"K1": 4932.9, "K2": 13719.7, "B1": -5.7, "B2": 21.4}


def test_table_ii_reproduced() -> None:
    d = design_fsf(50.0, 1.59, OSLParams())
    for k in ("K1", "K2", "B2"):
        assert abs(getattr(d, k) / TABLE_II[k] - 1) < 0.005, (k, getattr(d, k))
    assert abs(d.B1 - TABLE_II["B1"]) < 1.0            # the criterion: within 1 N m s/rad of the paper
    # errata (seed-errata.md, Table II check): -5.10 derived from the published parameters, J^ B~1 - b^ =
    # 172.8 - 177.9; the paper's -5.7 is within their rounding. B2 does not depend on b^, B1 does.
    assert d.B1 == pytest.approx(-5.10, abs=0.05)
    # low-frequency stiffness K1 K_s / (K_s + K1 + K2) = K_k, and (26) asymptotes 1/K_k, 1/K_s
    assert d.K1 * d.K_s / (d.K_s + d.K1 + d.K2) == pytest.approx(50.0, rel=1e-9)
    num, den = d.compliance_tf()
    assert num[-1] / den[-1] == pytest.approx(1 / 50.0, rel=1e-9)
    assert num[0] / den[0] == pytest.approx(1 / 191.0, rel=1e-12)
    assert d.p2 == pytest.approx(2 * math.pi * 50.0)


def test_joint_compliance_reduces_to_26_without_inertia() -> None:
    d = design_fsf(50.0, 1.59, OSLParams())
    s = 1j * 2 * math.pi * np.array([0.5, 5.0, 40.0])
    n26, d26 = d.compliance_tf()
    n28, d28 = d.joint_compliance_tf(0.0)
    assert np.allclose(np.polyval(n26, s) / np.polyval(d26, s), np.polyval(n28, s) / np.polyval(d28, s))
    n28, d28 = d.joint_compliance_tf(0.05)
    assert np.all(np.real(np.roots(d28)) < 0)


def test_rejects_pole_above_limit_with_its_name() -> None:
    with pytest.raises(FSFDesignError, match=r"pole p2 at 60.00 Hz is above limit_hz = 50 Hz"):
        design_fsf(50.0, 1.59, OSLParams(), p2_hz=60.0)
    with pytest.raises(FSFDesignError, match=r"pole p1 = K_k/B_k at .* Hz is above limit_hz"):
        design_fsf(5000.0, 1.59, OSLParams())
    with pytest.raises(FSFDesignError, match=r"double zero w_z at 71.\d\d Hz is above limit_hz"):
        design_fsf(5.0, 0.3, OSLParams())
    with pytest.raises(FSFDesignError, match=r"double zero w_z at 3.90 Hz is not between pole p1"):
        design_fsf(3000.0, 100.0, OSLParams())
    with pytest.raises(FSFDesignError, match=r"B_k = -1.0"):
        design_fsf(50.0, -1.0, OSLParams())


def test_table_rejects_unstable_sampled_loop() -> None:
    # the paper's design, fed back without compensation, loses stability at 6 samples of latency
    rho = [float(np.max(np.abs(discrete_loop_poles(design_fsf(50, 1.59, OSLParams()), OSLParams(), d)))) for d in (1, 5, 6)]
    assert rho[0] < rho[1] < 1.0 < rho[2]
    with pytest.raises(ParamError, match=r"sampled FSF loop unstable with latency_samples = 6 .*largest pole magnitude 1\.00"):
        fsf_table().resolve({"latency_samples": 6})
    fsf_table().resolve({"latency_samples": 6, "predictor.enable": True})  # the predictor restores it


def test_controller_set_params_validates_first() -> None:
    fsf = FSFController(fsf_table().resolve())
    k1 = fsf.design.K1
    with pytest.raises(ParamError, match="pole p2 at 80.00 Hz"):
        fsf.set_params({"K_k": 100.0, "p2_hz": 80.0})
    assert fsf.design.K1 == k1 and fsf.params["K_k"] == 50.0
    with pytest.raises(ParamError, match="read-only"):
        fsf.set_params({"nominal.J": 3e-4})
    fsf.set_params({"K_k": 40.0})
    assert fsf.design.K1 * 191.0 / (191.0 + fsf.design.K1 + fsf.design.K2) == pytest.approx(40.0)


# --- closed loop on the simulated testbed (no friction, no DOB) ---------------------------------
from sea_sim.osl_testbed import EFFECTS, OSLTestbed, plant_table  # noqa: E402

OFF = {f"enable.{e}": False for e in EFFECTS}
FREQS = (0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0)


@pytest.mark.parametrize("latency", [5, 6])
def test_simulated_loop_follows_the_predicted_poles(latency: int) -> None:
    """The prediction above, simulated: the paper's law (no predictor) on the ideal testbed with ``latency``
    samples, released from phi_a = 0.01 rad with the joint held. The late/early peak |phi_a| ratio's
    per-sample rate equals the largest pole magnitude of discrete_loop_poles (measured: d = 5, rho 0.98851,
    rate 0.98848, |phi_a| 0.01 -> 1e-9 rad; d = 6, rho 1.00469, rate 1.00472, growing ~700x in 1500 samples)."""
    p = OSLParams()
    rho = float(np.max(np.abs(discrete_loop_poles(design_fsf(50.0, 1.59, p), p, latency))))
    plant = OSLTestbed(plant_table().resolve({**OFF, "latency_samples": latency}))
    fsf = FSFController(fsf_table().resolve())           # predictor off: the law ignores latency_samples
    plant.set_state(0.01, 0.0, 0.0)
    phi = np.empty(1500)
    for k in range(phi.size):
        plant.step(fsf.update(plant.measure(), 0.0, 0.0), 0.0)
        phi[k] = abs(plant.truth()["phi_a"])
    if latency == 5:
        assert phi[1400:].max() < 1e-4 * phi[:100].max(), phi[1400:].max()
    else:
        assert phi[1400:].max() > 100 * phi[:100].max(), phi[1400:].max()
    rate = float((phi[1400:].max() / phi[400:500].max()) ** (1.0 / 1000))
    assert rate == pytest.approx(rho, abs=1e-3), (rate, rho)


def closed_loop_compliance(latency: int, predictor: bool, f: float, amp: float = 0.02, plant_set: dict = None) -> complex:
    """theta_j / tau_s of the simulated loop at f Hz, divided by the designed (26) (the report's own function)."""
    from sea_sim.osl_report import compliance_error
    return compliance_error(latency, {"predictor.enable": predictor}, f, plant_set, amp)


def compliance_errors(ratios: Dict[float, complex]) -> Tuple[Dict[float, float], Dict[float, float], Dict[float, float]]:
    """Per frequency of r = simulated / designed compliance: magnitude error ||r| - 1|, phase |arg r| [deg]
    and the complex error |r - 1| (Table III's combined RMSPE is |H_m - H_d| / |H_d|, i.e. this)."""
    return ({f: abs(abs(r) - 1) for f, r in ratios.items()}, {f: abs(math.degrees(np.angle(r))) for f, r in ratios.items()},
            {f: abs(r - 1) for f, r in ratios.items()})


def test_closed_loop_compliance_matches_26_within_2pct_latency_1() -> None:
    """Ideal plant, d = 1, predictor: (26) within 2 % in magnitude, 0.5 deg in phase and 1 % in the complex
    error (measured maxima, all at 20 Hz: +0.14 %, +0.32 deg, 0.57 %)."""
    mag_err, phase_deg, err = compliance_errors({f: closed_loop_compliance(1, True, f) for f in FREQS})
    assert max(mag_err.values()) < 0.02, mag_err
    assert max(phase_deg.values()) < 0.5, phase_deg
    assert max(err.values()) < 0.01, err
    # the paper's law without latency compensation does not: -20 % at 20 Hz
    assert abs(closed_loop_compliance(1, False, 20.0)) < 0.85


def test_closed_loop_compliance_with_default_mismatch_latency_1() -> None:
    """With the default few-% K_t/R/J/b mismatch (and quantisation, noise) the model-based FSF is within 3 %
    in magnitude (measured 2.19 % at 5 Hz; the paper's law without compensation: 23 % at 20 Hz), but only
    within 3.5 % in the complex error |r - 1| of Table III: measured 3.20 % at 15 Hz, where the magnitude is
    off by only -0.38 % and the phase by -1.83 deg (bound 2 deg). Friction is off."""
    on = {"enable.mismatch": True, "enable.quantisation": True, "enable.noise": True}
    mag_err, phase_deg, err = compliance_errors({f: closed_loop_compliance(1, True, f, plant_set=on) for f in FREQS})
    assert max(mag_err.values()) < 0.03, mag_err
    assert max(phase_deg.values()) < 2.0, phase_deg
    assert max(err.values()) < 0.035, err


BANDLIMITED = {"predictor.enable": True, "predictor.env_model": "bandlimited", "predictor.env_window": 16}


@pytest.mark.parametrize("latency", [2, 4])
def test_closed_loop_compliance_within_2pct_at_calibrated_latency_bandlimited(latency: int) -> None:
    """Issue 2, 9.2 at the plant's real latency: the FSF on the prediction with the band-limited phi_j
    predictor matches (26) within 2 % in magnitude over 0.5-20 Hz (measured at d = 4: max 0.74 %, at 15 Hz),
    0.6 deg in phase and 1.2 % in the complex error |r - 1| (measured maxima at 20 Hz: d = 2, 0.13 deg and
    0.27 %; d = 4, 0.48 deg and 0.87 %). The polynomial (Hermite) predictor misses it there (+15.7 % at
    20 Hz), which this also asserts."""
    from sea_sim.osl_report import compliance_error
    mag_err, phase_deg, err = compliance_errors({f: compliance_error(latency, BANDLIMITED, f) for f in FREQS})
    assert max(mag_err.values()) < 0.02, mag_err
    assert max(phase_deg.values()) < 0.6, phase_deg
    assert max(err.values()) < 0.012, err
    if latency == 4:
        assert abs(closed_loop_compliance(4, True, 20.0)) > 1.10


def test_bandlimited_predictor_reduces_to_hermite_and_is_quieter() -> None:
    """Window 2 with exactness up to cubics leaves no free tap: the fit is the cubic Hermite. With window 16
    the noise the predictor feeds into V_c is below the Hermite's (measured 0.15 V vs 0.53 V std)."""
    from sea_control.core.env_fit import bandlimited_env_taps
    from sea_control.core.predictor import StatePredictor
    p = OSLParams()
    herm = StatePredictor(p, 4)
    M = bandlimited_env_taps(p, design_fsf(50.0, 1.59, p), herm.h, window=2, exact_order=3)
    rng = np.random.default_rng(3)
    for _ in range(5):
        pj, pv = rng.normal(size=2), rng.normal(size=2)
        herm.reset(); herm.predict([0.0, 0.0, pj[1], pv[1]])
        ref = herm.predict([0.0, 0.0, pj[0], pv[0]])
        env = M @ np.array([pj[0], pv[0], pj[1], pv[1]])
        free = herm._Ah @ np.zeros(2) + herm._W @ np.zeros(4)
        assert np.allclose(env[2:], ref[2:], rtol=1e-6, atol=1e-9)
        assert np.allclose(env[:2] + free, ref[:2], rtol=1e-6, atol=1e-9)
    assert v_std_held_motor(BANDLIMITED) < 0.5 * v_std_held_motor({"predictor.enable": True})


def test_position_only_taps_ignore_the_rate_and_stay_exact_on_cubics() -> None:
    from sea_control.core.env_fit import bandlimited_env_taps, polynomial_response
    p = OSLParams()
    M = bandlimited_env_taps(p, design_fsf(50.0, 1.59, p), 4.5, window=16, exact_order=3, use_rate=False)
    assert not M[:, 1::2].any()
    tau = -np.arange(16) * p.T_s
    for k in range(4):                                   # phi_j(t_k + tau) = tau^k, sampled at the past 16 samples
        z = np.zeros(32)
        z[0::2] = tau**k
        assert np.allclose(M @ z, polynomial_response(p, 4.5, 3)[:, k], rtol=1e-6, atol=1e-9), k


@pytest.mark.parametrize("use_rate", [True, False])
def test_bandlimited_start_on_a_moving_joint_and_set_params_keep_the_prediction(use_rate: bool) -> None:
    """From the first sample, with a short history, phi_j^ is exact on a ramp (the history is extended back at
    constant rate; holding the first sample at rest gave 9 motor rad of error and 149 V). A set_params
    rebuild carries the phi_j history over: V_c equals that of a controller that was never rebuilt."""
    from sea_control.core.predictor import StatePredictor
    p = OSLParams()
    fx = {**BANDLIMITED, "latency_samples": 4, "predictor.env_use_rate": use_rate}
    pr = StatePredictor(p, 4, env_model="bandlimited", design=design_fsf(50.0, 1.59, p), env_window=16, env_use_rate=use_rate)
    v = 100.0                                                  # motor rad/s (2 rad/s at the joint)
    for k in range(3):
        x = pr.predict([0.0, 0.0, 1.0 + v * k * p.T_s, v])
        assert x[2] == pytest.approx(1.0 + v * (k + pr.h) * p.T_s, rel=1e-9) and x[3] == pytest.approx(v, rel=1e-6), k
        pr.push(0.0)
    from sea_sim.osl_testbed import OSLMeasurement
    a, b = FSFController(fsf_table().resolve(fx)), FSFController(fsf_table().resolve(fx))
    V = []
    for k in range(40):
        t = k * p.T_s
        m = OSLMeasurement(t, 0.1 * math.sin(9 * t), 0.5 * math.sin(20 * t), 0.9 * math.cos(9 * t), 10 * math.cos(20 * t))
        if k == 20:
            b.set_params({"K_k": 50.0})                        # rebuilds b's predictor
        V.append((a.update(m, 0.0, 0.0), b.update(m, 0.0, 0.0)))
    assert all(va == pytest.approx(vb, rel=1e-9, abs=1e-12) for va, vb in V), V[18:24]


def test_bandlimited_settings_rejected_with_reasons() -> None:
    for bad, why in (({"predictor.env_window": 2}, "expected >= 4"),
                     ({"predictor.env_window": 16, "predictor.env_filter_hz": 5.0}, "polynomial model only"),
                     ({"predictor.env_window": 16, "predictor.env_band_hz": 300.0}, "Nyquist"),
                     ({"predictor.env_window": 16, "predictor.env_sigma_phi_rad": 0.0}, "env_sigma_phi_rad")):
        with pytest.raises(ParamError, match=why):
            fsf_table().resolve({"predictor.enable": True, "predictor.env_model": "bandlimited", **bad})
    with pytest.raises(ParamError, match="env_model"):
        fsf_table().resolve({"predictor.env_model": "spline"})
    with pytest.raises(ParamError, match="positions only needs env_model = bandlimited"):
        fsf_table().resolve({"predictor.env_use_rate": False})


def test_predictor_brings_latency_4_closer_to_26() -> None:
    for f in (5.0, 15.0):
        with_p = abs(closed_loop_compliance(4, True, f) - 1)
        without = abs(closed_loop_compliance(4, False, f) - 1)
        assert with_p < 0.5 * without, (f, with_p, without)


def test_predictor_is_exact_on_the_nominal_plant() -> None:
    """With offset 0 and a cubic environment motion, x^_{k+d} equals the plant's state d samples later."""
    from sea_control.core.predictor import StatePredictor
    d = 3
    plant = OSLTestbed(plant_table().resolve({**OFF, "latency_samples": d}))
    pr = StatePredictor(plant.nominal, d, offset_samples=0.0, env_order=3)
    T = plant.T_s
    rng = np.random.default_rng(1)
    theta = lambda t: 0.01 + 0.2 * t - 0.5 * t**2 + 0.8 * t**3          # noqa: E731
    theta_dot = lambda t: 0.2 - 1.0 * t + 2.4 * t**2                    # noqa: E731
    plant.set_state(0.0, 0.0, theta(0.0), theta_dot(0.0))
    preds, states = {}, {}
    for k in range(60):
        m = plant.measure()
        preds[k + d] = pr.predict([m.phi_a, m.phi_a_dot, m.phi_j, m.phi_j_dot])
        tr = plant.truth()
        states[k] = np.array([tr["phi_a"], tr["phi_a_dot"], tr["phi_j"], tr["phi_j_dot"]])
        V = float(rng.normal(0.0, 2.0))
        pr.push(V)
        plant.step(V, theta((k + 1) * T), theta_dot((k + 1) * T))
    for k in range(5, 60):
        assert np.allclose(preds[k], states[k], rtol=1e-5, atol=1e-8), k   # plant: theta_j linear per substep


def test_predictor_rejects_bad_settings() -> None:
    from sea_control.core.predictor import StatePredictor
    with pytest.raises(ValueError, match="offset_samples = 1.0"):
        StatePredictor(OSLParams(), 2, offset_samples=1.0)
    with pytest.raises(ValueError, match="latency_samples = 0"):
        StatePredictor(OSLParams(), 0)
    with pytest.raises(ParamError, match="predictor.env_order = 4"):
        fsf_table().resolve({"predictor.env_order": 4})


def test_set_params_toggles_predictor_and_keeps_commands_in_flight() -> None:
    fsf = FSFController(fsf_table().resolve({"latency_samples": 3, "predictor.enable": True}))
    m = OSLTestbed(plant_table().resolve(OFF)).measure()
    for v in (1.0, 2.0, 3.0):
        fsf.update(m, 0.0, 0.0, V_ff=v)
    before = list(fsf.predictor.buffer)
    fsf.set_params({"predictor.env_order": 2})
    assert list(fsf.predictor.buffer) == before and fsf.predictor.order == 2
    fsf.set_params({"predictor.enable": False})
    assert fsf.predictor is None and fsf.reference_lead_samples == 0.0
    with pytest.raises(ParamError, match="latency_samples = 6"):
        fsf.set_params({"latency_samples": 6})            # paper law unstable there: rejected, unchanged
    assert fsf.params["latency_samples"] == 3


def v_std_held_motor(fsf_set: dict) -> float:
    """Std of V_c at d = 4 with the motor held by friction: V_c is then measurement noise only."""
    plant = OSLTestbed(plant_table().resolve({"latency_samples": 4, "friction.coulomb_nm": 5.0, "friction.stiction_nm": 5.0}))
    fsf = FSFController(fsf_table().resolve({"latency_samples": 4, **fsf_set}))
    V = []
    for _ in range(800):
        V.append(fsf.update(plant.measure(), 0.0, 0.0))
        plant.step(V[-1], 0.0)
    return float(np.std(V[100:]))


def test_longer_env_window_amplifies_noise_less() -> None:
    def v_std(window: int) -> float:
        return v_std_held_motor({"predictor.enable": True, "predictor.env_window": window})
    s2, s4 = v_std(2), v_std(4)
    assert s4 < 0.2 * s2, (s2, s4)                 # measured 0.53 V vs 0.057 V
    # and keeps the compliance within 2 % up to 10 Hz at d = 4 (measured +1.1 %)
    from sea_sim.osl_report import compliance_error
    fx = {"predictor.enable": True, "predictor.env_window": 4}
    assert abs(abs(compliance_error(4, fx, 10.0)) - 1) < 0.02
