"""DOB (17)-(21) of paper 001: realisations, friction rejection, no hunting, parameter rejection."""
import numpy as np
import pytest

from sea_control.core.dob import DisturbanceObserver, DOBFilter, dob_table
from sea_control.core.dob_stability import knee_zoh
from sea_control.core.osl_model import OSLParams
from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params
from sea_control.experiments.osl_loop import OSLLoop
from sea_control.params import ParamError, load_params_file
from sea_control.share import config_path

P = OSLParams()


def _open_loop(variant, d, V_delta, n=4000, f_q=20.0, zeta=0.7):
    """Nominal knee plant (phi_j = 0) with latency d and a constant input disturbance; DOB in the loop, no FSF."""
    A, B = knee_zoh(P)
    dob = DOBFilter(P, f_q, zeta, variant, d)
    x = np.zeros(2)
    fifo = [0.0] * d
    out = np.zeros(n)
    for k in range(n):
        V_hat = dob.update(float(x[0]), 0.0, 0.0)     # V_des = 0
        fifo.append(0.0 - V_hat)
        x = A @ x + B[:, 0] * (fifo.pop(0) + V_delta)
        out[k] = V_hat
    return out


@pytest.mark.parametrize("variant", ["exact_inverse", "zpet", "tustin", "proper_zoh"])
def test_latency_aware_dob_estimates_constant_disturbance(variant):
    d = 4
    V_hat = _open_loop(variant, d, V_delta=0.5)
    assert V_hat[-1] == pytest.approx(0.5, rel=1e-3)


@pytest.mark.parametrize("variant", ["exact_inverse", "zpet"])
def test_exact_variants_are_silent_on_the_nominal_plant(variant):
    """No disturbance, nominal plant incl. its latency: V^_d stays 0 to rounding under an arbitrary V_des."""
    d = 3
    A, B = knee_zoh(P)
    dob = DOBFilter(P, 40.0, 0.7, variant, d)
    rng = np.random.default_rng(1)
    x, fifo, worst = np.zeros(2), [0.0] * d, 0.0
    for k in range(2000):
        V_des = float(rng.standard_normal())
        V_hat = dob.update(float(x[0]), 0.0, V_des)
        fifo.append(V_des - V_hat)
        x = A @ x + B[:, 0] * fifo.pop(0)
        worst = max(worst, abs(V_hat))
    assert worst < 1e-8


def test_e_is_q_over_one_minus_q():
    """(20): E(s) = Q(s) / (1 - Q(s)) with Q of (18), at a few frequencies (e_tf and q_tf are checked
    against each other here; the realisation test below takes E from e_tf)."""
    from sea_control.core.dob import e_tf, q_tf
    for f_q, zeta in ((10.0, 0.7), (5.0, 1.5), (120.0, 0.7)):
        qn, qd = q_tf(f_q, zeta)
        en, ed = e_tf(f_q, zeta)
        s = 2j * np.pi * np.array([0.3, 2.0, 10.0, 60.0])
        Q = np.polyval(qn, s) / np.polyval(qd, s)
        np.testing.assert_allclose(np.polyval(en, s) / np.polyval(ed, s), Q / (1 - Q), rtol=1e-12)


def test_paper_variant_matches_eq21_transfer_functions():
    """paper: V^ = E(z)/G(z) phi_a - E(z)(V_des + Psi phi_j); check at one frequency against E, G by ZOH."""
    from scipy import signal
    from sea_control.core.dob import e_tf
    from sea_control.core.osl_model import actuator_tf
    f = DOBFilter(P, 10.0, 0.7, "paper")
    z = np.exp(1j * 2 * np.pi * 3.0 * P.T_s)
    H = f.C @ np.linalg.solve(z * np.eye(f.order) - f.A, f.B) + f.D
    gn, gd, _ = signal.cont2discrete(actuator_tf(P), P.T_s, "zoh")
    en, ed, _ = signal.cont2discrete(e_tf(10.0, 0.7), P.T_s, "zoh")
    G = np.polyval(np.ravel(gn), z) / np.polyval(gd, z)
    E = np.polyval(np.ravel(en), z) / np.polyval(ed, z)
    np.testing.assert_allclose(H[0], [E / G, -E * P.Psi, -E], rtol=1e-6)


def test_bad_parameters_rejected_with_reasons():
    t = dob_table()
    assert "expected one of" in t.validate_one("variant", "magic")
    assert "out of range" in t.validate_one("f_q_hz", 0.0)
    assert "wrong type" in t.validate_one("zeta", "high")
    obs = DisturbanceObserver(t.resolve())
    with pytest.raises(ParamError, match="zeta"):
        obs.set_params({"zeta": -1.0})
    assert obs.params["zeta"] == 0.7           # nothing changed
    with pytest.raises(ParamError, match="q_dc = 0.95 with variant = paper: expected 1.0"):
        obs.set_params({"variant": "paper"})     # q_dc would be silently ignored by (21)
    obs.set_params({"variant": "paper", "q_dc": 1.0})
    assert obs.params["variant"] == "paper"


def _params(plant=None, dob=None, fsf=None, exp=None):
    """Calibrated testbed, our default design (config/osl_frequency_response.yaml), short wavelet test."""
    return resolve_params(fr.tables(), load_params_file(config_path("osl_frequency_response")), {
        "plant_sim": dict(plant or {}), "dob": dict(dob or {}), "fsf_controller": dict(fsf or {}),
        "experiment": dict({"per_decade": 1, "repetitions": 2, "pause_s": 0.5, "f_hi_hz": 5.01}, **(exp or {}))})


def test_dob_reduces_friction_induced_error():
    """0.5-5 Hz wavelets on the calibrated testbed, Table III's 0.5 Hz combined RMSPE.

    DOB off: the friction calibration target (docs/readme/osl_dob_experiments.md: 39.8 % against the paper's
    36.3 %; measured 39.8 % on this short schedule), so 30-45 % only checks that the calibration holds. DOB
    on (our default design): below the paper's DOB-on 8.9 % (measured 6.8 %), which with e_off > 30 % is
    also a >= 3x cut (the bound asserted here before).
    """
    cfgs = fr.configurations(_params())
    off = fr.frequency_response(cfgs["dob_off"], check=False)
    on = fr.frequency_response(cfgs["dob_on"])
    e_off, e_on = off["0.5"]["combined_rmspe_pct"], on["0.5"]["combined_rmspe_pct"]
    print(f"0.5 Hz combined RMSPE: DOB off {e_off:.1f} %, on {e_on:.1f} %")
    assert 30.0 < e_off < 45.0                  # calibration against the paper's 36.3 %
    assert e_on < 8.9                           # the paper's DOB-on value (Table III)


@pytest.mark.parametrize("q_dc,hunts", [(0.9, False), (0.95, False), (1.0, True)])
def test_no_hunting_after_growing_burst_with_stiction(q_dc, hunts):
    """A perturbation burst of growing amplitude, then rest, on the calibrated testbed (stiction on).

    Our default leaky DOB (q_dc 0.95; 0.9 before session 6) leaves no limit cycle; the integral DOB
    (q_dc = 1, Q(1) = 1 as in (18)) hunts: that case documents why the default is leaky.
    """
    params = _params(dob={"q_dc": q_dc})
    cfg = fr.configurations(params)["dob_on"]
    loop = OSLLoop.build(cfg)
    T_burst, T_rest = 2.0, 2.0

    def theta_j(t):
        if t >= T_burst:
            return 0.0
        a = 0.1 * t / T_burst                      # growing amplitude, 0 -> 0.1 rad
        return a * np.sin(2 * np.pi * 3.0 * t) * np.sin(np.pi * t / T_burst) ** 2
    r = loop.run(T_burst + T_rest, theta_j)
    tail = r["tau_s_true"][r["t"] > T_burst + 1.0]
    amp = 0.5 * (tail.max() - tail.min())
    print(f"q_dc = {q_dc}: residual oscillation amplitude after the burst: {amp:.4f} N m (spring torque)")
    assert not r["diverged"]
    if hunts:
        assert amp > 0.05                         # 0.21 N m (the Hermite extrapolation: 0.099; at 60 Hz 0.16)
    else:
        assert amp < 0.05
