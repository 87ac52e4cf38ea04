"""Kalman filter (20)-(22) vs the low-pass baseline against the simulation's truth (Fig. 6)."""
import numpy as np
import pytest

from sea_control.core.kalman import InputKalman, KalmanEstimator
from sea_control.core.lowpass import Biquad, LowPassEstimator
from sea_control.experiments.rfsea_filter_compare import compare, delay_samples
from sea_control.params import ParamError


@pytest.fixture(scope="module")
def result():
    return compare(seed=3, duration=5.0)


def test_kalman_beats_lowpass_delay(result):
    k, lp = result["kalman"], result["lowpass"]
    for s in ("theta_dot", "theta_ddot", "theta_m_ddot"):
        assert abs(k[s]["delay_ms"]) < 5.0, (s, k[s])
        assert lp[s]["delay_ms"] > 8.0, (s, lp[s])
        assert abs(k[s]["delay_ms"]) < 0.5 * lp[s]["delay_ms"]


def test_kalman_low_frequency_error_below_lowpass(result):
    k, lp = result["kalman"], result["lowpass"]
    assert k["theta_ddot"]["rms_lf_error"] < 0.8 * lp["theta_ddot"]["rms_lf_error"]
    assert k["theta_dot"]["rms_lf_error"] < 0.5 * lp["theta_dot"]["rms_lf_error"]
    # and it tracks the arm acceleration to a few percent of its RMS (what the RLS windows see)
    assert k["theta_ddot"]["rms_lf_error"] < 0.06 * k["theta_ddot"]["rms_truth"]


@pytest.mark.parametrize("signal", ["theta_ddot", "theta_m_ddot"])
def test_kalman_acceleration_noise_is_small_against_the_signal(result: dict, signal: str) -> None:
    """Fig. 6: the Kalman filter gives rate and acceleration "without noise or a time delay" (paper 000,
    Section III). Noise = RMS of (estimate - truth) above 5 Hz (``compare``). Bound: below 10 % of the
    truth's RMS. Measured here (seed 3, 5 s): theta'' 0.031 / 0.586 rad/s^2 (5.3 %; seeds 0, 1, 7:
    5.3-5.6 %), theta_m'' 11.4 / 238 rad/s^2 (4.8 %). A raw double differentiator (jerk PSDs 1e9 / 1e-1)
    gives 200 % on theta'', and ``spring.model = kinematic`` gives 13 %."""
    k = result["kalman"][signal]
    assert k["rms_noise"] < 0.1 * k["rms_truth"], (signal, k)


def test_kalman_motor_acceleration_is_less_noisy_than_lowpass(result: dict) -> None:
    """Fig. 6 (top): on theta_m'' the Kalman filter is both faster and less noisy than the low-pass.
    Measured here (seed 3, 5 s): noise 11.4 against the low-pass's 26.4 rad/s^2 (0.43x; seeds 0, 1, 7:
    0.43-0.44x). Bound 0.6x."""
    k, lp = result["kalman"]["theta_m_ddot"], result["lowpass"]["theta_m_ddot"]
    assert k["rms_noise"] < 0.6 * lp["rms_noise"], (k, lp)


def test_kalman_spring_acceleration_beats_lowpass_delay_and_noise(result: dict) -> None:
    """Fig. 6 (bottom), x_s'': the one signal where the Kalman filter has a delay of its own (about 15 ms,
    docs/readme/rfsea_plant_kalman_force.md). It must still lag less and be less noisy than the low-pass.
    Measured here (seed 3, 5 s): delay 15.6 against 35.6 ms (0.44x; seeds 0, 1, 7: 0.44-0.45x), bound 0.6x;
    noise 0.00177 against 0.00294 m/s^2 (0.60x; seeds 0, 1, 7: 0.59-0.62x), bound 0.8x
    (``spring.model = kinematic`` gives 1.06x)."""
    k, lp = result["kalman"]["x_s_ddot"], result["lowpass"]["x_s_ddot"]
    assert abs(k["delay_ms"]) < 0.6 * lp["delay_ms"], (k, lp)
    assert k["rms_noise"] < 0.8 * lp["rms_noise"], (k, lp)


def test_default_spring_model_is_less_noisy_than_kinematic(result: dict) -> None:
    """Why ``spring.model`` defaults to ``force_plant_hf`` (kalman.py, docs/readme/rfsea_plant_kalman_force.md):
    without the high-passed -N_m tau_m / M_n input the spring filter does not follow the command-driven
    vibration that the motor filter follows, and theta'' = f(x_s'' + theta_m'' / N_m) keeps it. Measured here
    (seed 3, 5 s): theta'' noise 0.0755 (kinematic) against 0.0314 rad/s^2 (default), 2.4x (seeds 0, 1, 7:
    2.3-2.4x); the doc's table gives 0.076 against 0.031 (seed 0, 8 s). Bound 1.5x."""
    kin = compare({"state_estimator": {"spring.model": "kinematic"}}, seed=3, duration=5.0)["kalman"]
    assert kin["theta_ddot"]["rms_noise"] > 1.5 * result["kalman"]["theta_ddot"]["rms_noise"], (
        kin["theta_ddot"], result["kalman"]["theta_ddot"])


def test_delay_measure_recovers_a_known_lag():
    t = np.arange(3000) * 1e-3
    x = np.sin(2 * np.pi * 0.7 * t) + 0.3 * np.sin(2 * np.pi * 2.1 * t)
    lagged = np.interp(t - 0.0254, t, x)
    assert delay_samples(lagged, x) == pytest.approx(25.4, abs=0.3)


def test_input_kalman_uses_known_input():
    """A known input of the right size makes the acceleration exact with no measured motion needed."""
    kf = InputKalman(1e-3, 0.0, 0.0, r=1e-10, jerk_psd=1e-2)
    for n in range(500):
        p, v, a = kf.update(0.5 * 3.0 * (n * 1e-3) ** 2, 3.0)
    assert a == pytest.approx(3.0, rel=1e-3) and v == pytest.approx(1.497, rel=1e-3)


def test_lowpass_dc_gain_and_bad_cutoff():
    lp = Biquad(20.0, 1e-3)
    y = [lp.update(2.0) for _ in range(1000)]
    assert y[-1] == pytest.approx(2.0, abs=1e-9)
    with pytest.raises(ValueError, match="Nyquist"):
        Biquad(600.0, 1e-3)


def test_estimator_params_rejected():
    with pytest.raises(ParamError, match="out of range"):
        KalmanEstimator({"motor.jerk_psd": -1.0})
    with pytest.raises(ParamError, match="cannot close"):
        LowPassEstimator({"geometry.l2": 0.5})


def test_refused_measurement_leaves_the_filters_as_they_were():
    """A measurement the linkage cannot close raises ValueError and changes nothing: the next
    samples give exactly what they give without it (session 5, the node's compute_error)."""
    from types import SimpleNamespace as M

    a, b = KalmanEstimator({}), KalmanEstimator({})
    for k in range(50):
        y = M(t=k * 1e-3, theta_m=0.01 * k, x_s=1e-5 * k)
        ea, eb = a.update(y, 0.01, 1.0), b.update(y, 0.01, 1.0)
    with pytest.raises(ValueError, match="cannot close the linkage"):
        a.update(M(t=0.05, theta_m=5.0e4, x_s=0.0), 0.01, 1.0)
    for k in range(50, 60):
        y = M(t=k * 1e-3, theta_m=0.01 * k, x_s=1e-5 * k)
        ea, eb = a.update(y, 0.01, 1.0), b.update(y, 0.01, 1.0)
        assert ea == eb


def test_refused_measurement_leaves_the_lowpass_filters_as_they_were():
    """The same for the low-pass baseline estimator (review, session 5: it published 5e5 rad/s after)."""
    from types import SimpleNamespace as M

    a, b = LowPassEstimator({}), LowPassEstimator({})
    for k in range(50):
        y = M(t=k * 1e-3, theta_m=0.01 * k, x_s=1e-5 * k)
        a.update(y), b.update(y)
    with pytest.raises(ValueError, match="cannot close the linkage"):
        a.update(M(t=0.05, theta_m=5.0e4, x_s=0.0))
    for k in range(50, 60):
        y = M(t=k * 1e-3, theta_m=0.01 * k, x_s=1e-5 * k)
        assert a.update(y) == b.update(y)


def test_an_unstable_steady_state_gain_is_refused_with_the_reason():
    """A spring encoder of 1e-11 m with no noise puts r = 8e-24 m^2 far below jerk_psd dt^5: the
    Riccati solution loses double precision and gave |eig((I - K C) A)| = 1497 and a negative
    position gain, silently. It is refused naming the filter; 1e-10 m still gives a stable gain, and
    a refused runtime change leaves the filters as they were."""
    ok = KalmanEstimator({"spring.resolution": 1e-10, "spring.noise": 0.0})
    A, K = ok.kf_s.A, ok.kf_s.K
    assert np.abs(np.linalg.eigvals((np.eye(3) - np.outer(K, [1.0, 0.0, 0.0])) @ A)).max() < 1.0
    with pytest.raises(ParamError, match=r"state_estimator\.spring\.\*: the steady-state Kalman gain is not stable"):
        KalmanEstimator({"spring.resolution": 1e-11, "spring.noise": 0.0})
    with pytest.raises(ParamError, match="not stable"):
        ok.set_params({"spring.resolution": 1e-11})
    assert ok.params["spring.resolution"] == 1e-10 and np.array_equal(ok.kf_s.K, K)
