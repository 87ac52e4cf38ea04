"""Table III metric definitions and the wavelet/phasor identification (paper 001, Sec. III-A)."""
import numpy as np
import pytest
from scipy import signal

from sea_control.core.freq_id import (
    error_metrics, experiment_frequencies, experiment_schedule, identify, linear_frequencies, log_frequencies, phasor_fit, table3_metrics, wavelet_schedule, wavelet_signal,
)
from sea_control.core.walking_metrics import impedance_rmse, tracking_rmse


def test_phasor_fit_recovers_amplitude_phase_with_offset_and_noise():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 3.0, 1 / 450)
    x = 0.2 * np.cos(2 * np.pi * 5 * t + 0.7) + 0.3 + 0.01 * t + 1e-3 * rng.standard_normal(t.size)
    X = phasor_fit(t, x, 5.0)
    assert abs(abs(X) - 0.2) < 1e-3
    assert abs(np.angle(X) - 0.7) < 1e-2


def test_identify_recovers_known_lti_system():
    """A 2nd-order LTI 'compliance' driven by the wavelet schedule is recovered within 1 %."""
    fs = 450.0
    sched = wavelet_schedule([0.5, 5.0, 20.0], repetitions=2, cycles=6, pause_s=0.5)
    t = np.arange(0.0, sched[-1].t1 + 0.5, 1 / fs)
    tau = np.array([wavelet_signal(x, sched, amplitude=1.0) for x in t])
    num, den = [1.0, 20.0], [0.02 * 1.0, 0.02 * 50.0, 0.02 * 2000.0]   # H(s)
    dsys = signal.cont2discrete((num, den), 1 / fs, method="bilinear")
    th = signal.lfilter(np.ravel(dsys[0]), dsys[1], tau)
    r = identify(t, th, tau, sched)
    assert sorted(r) == [0.5, 5.0, 20.0], sorted(r)     # one entry per scheduled frequency: an empty result fails
    for f, v in r.items():
        s = 2j * np.pi * f
        # bilinear warping is < 1 % up to 20 Hz at 450 Hz
        H = np.polyval(num, s) / np.polyval(den, s)
        Hm = complex(v["H_re"], v["H_im"])
        assert abs(Hm - H) / abs(H) < 0.01, f
        assert v["n"] == 2, (f, v["n"])                    # both repetitions averaged


def test_table3_metric_definitions_and_bands():
    f = np.array([0.5, 1.0, 5.0, 10.0, 50.0])
    Hd = np.ones(5, complex)
    Hm = np.array([1.1, 1.0, 1.0, np.exp(1j * np.radians(30)), 1.0])
    m = table3_metrics(f, Hm, Hd)
    assert m["0.5"]["magnitude_rmspe_pct"] == pytest.approx(10.0)
    # [0.5, 5] includes 0.5: errors (10, 0, 0) %
    assert m["0.5-5"]["magnitude_rmspe_pct"] == pytest.approx(10.0 / np.sqrt(3))
    # (0.5, 50] excludes 0.5: only the 30 deg phase error at 10 Hz, among 4 points
    assert m["0.5-50"]["magnitude_rmspe_pct"] == pytest.approx(0.0, abs=1e-12)
    assert m["0.5-50"]["phase_rmse_deg"] == pytest.approx(30.0 / 2.0)
    comb = abs(np.exp(1j * np.radians(30)) - 1.0)
    assert m["0.5-50"]["combined_rmspe_pct"] == pytest.approx(100 * comb / 2.0)


def test_table3_rejects_missing_band_and_bad_shapes():
    with pytest.raises(ValueError, match="band '0.5'"):
        table3_metrics(np.array([1.0, 2.0]), np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="shapes"):
        table3_metrics(np.array([0.5, 2.0]), np.ones(3), np.ones(2))


def test_phase_error_wraps():
    m = error_metrics(np.array([np.exp(1j * np.radians(179))]), np.array([np.exp(-1j * np.radians(179))]))
    assert m["phase_rmse_deg"] == pytest.approx(2.0)


def test_log_frequencies_hits_band_edges():
    f = log_frequencies(0.5, 50.0, 5)
    assert f[0] == 0.5 and f[-1] == 50.0 and 5.0 in f


def test_linear_grid_and_the_experiment_sections_choice():
    """spacing linear: 0.5 Hz, then every multiple of step_hz; a section without ``spacing`` (a bag
    recorded before it existed) is read as log spaced."""
    f = linear_frequencies(0.5, 50.0, 1.0)
    assert f.tolist() == [0.5] + [float(k) for k in range(1, 51)]
    assert linear_frequencies(0.5, 50.0, 0.5).tolist()[:3] == [0.5, 1.0, 1.5] and linear_frequencies(0.5, 50.0, 0.5).size == 100
    assert linear_frequencies(0.5, 12.0, 5.0).tolist() == [0.5, 5.0, 10.0]
    ex = {"f_lo_hz": 0.5, "f_hi_hz": 50.0, "per_decade": 5, "step_hz": 2.0, "repetitions": 2, "cycles": 6.0,
          "min_wavelet_s": 1.0, "pause_s": 2.0}
    assert np.array_equal(experiment_frequencies(ex), log_frequencies(0.5, 50.0, 5))
    assert np.array_equal(experiment_frequencies({**ex, "spacing": "linear"}), linear_frequencies(0.5, 50.0, 2.0))
    sched = experiment_schedule({**ex, "spacing": "linear"})
    assert [w.f_hz for w in sched[:4]] == [0.5, 0.5, 2.0, 2.0] and len(sched) == 2 * 27   # 25 multiples of 2, 0.5 and 5


def test_every_grid_holds_the_table3_band_edges():
    """Table III's bands end at 5 and 50 Hz: a grid that misses them (another f_hi_hz, a linear step
    that 5 is no multiple of) gets them merged in, once, so each band ends where the paper's does."""
    for f in (log_frequencies(0.5, 100.0, 5), log_frequencies(0.5, 20.0, 5), log_frequencies(0.5, 50.0, 7),
              linear_frequencies(0.5, 50.0, 2.0), linear_frequencies(0.5, 60.0, 0.3)):
        edges = [e for e in (0.5, 5.0, 50.0) if e <= f[-1]]
        assert all(e in f.tolist() for e in edges), f.tolist()
        assert np.all(np.diff(f) > 0), f.tolist()
    assert log_frequencies(0.5, 50.0, 5).tolist() == [0.5, 0.79, 1.26, 1.99, 3.15, 5.0, 7.92, 12.56, 19.91, 31.55, 50.0]


def test_impedance_rmse_zero_for_ideal_and_positive_for_off():
    t = np.arange(0.0, 1.2, 1 / 450)
    A, Tp = np.radians(5), 0.3
    dth = A * np.sin(np.pi * np.clip(t / Tp, 0, 1)) ** 2
    dth_dot = np.where(t < Tp, A * np.pi / Tp * np.sin(2 * np.pi * t / Tp), 0.0)   # analytic, not the code's np.gradient
    Ks, Kk, Bk = 191.0, 50.0, 1.59
    tau_ideal = Kk * dth + Bk * dth_dot
    z = np.zeros_like(t)
    # the differentiation error of a 450 Hz sampled derivative: a few 1e-4 N m
    assert impedance_rmse(t, tau_ideal / Ks, z, dth, z, Ks, Kk, Bk)["impedance_rmse_nm"] < 5e-3
    # a damping term of the wrong sign (or a derivative misaligned by one sample) is seen
    assert impedance_rmse(t, (Kk * dth - Bk * dth_dot) / Ks, z, dth, z, Ks, Kk, Bk)["impedance_rmse_nm"] > 0.1
    assert impedance_rmse(t, (Kk * dth + Bk * np.roll(dth_dot, 1)) / Ks, z, dth, z, Ks, Kk, Bk)["impedance_rmse_nm"] > 5e-3
    r = impedance_rmse(t, 1.2 * tau_ideal / Ks, z, dth, z, Ks, Kk, Bk)
    assert r["impedance_rmse_nm"] == pytest.approx(0.2 * np.sqrt(np.mean(tau_ideal**2)), rel=5e-3)
    assert tracking_rmse(np.radians([1.0, -1.0]), [0, 0], [0, 0], [0, 0])["angle_tracking_rmse_deg"] == pytest.approx(1.0)
