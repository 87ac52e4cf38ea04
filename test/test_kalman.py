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
