"""Lockstep runs of the node graph reproduce the offline experiments (issue 4, sec. 6).

The graph (separate processes, and all nodes in one process) is run with
``sea_run`` on a shortened schedule; the recorded per-sample signals and the
summary metrics computed from them must equal the offline loop's for the same
seed to 1e-9 relative (in practice they are bit-identical: the nodes pass the
same float64 values in the same order).
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import PY, REPO

SHORT_FR = ["experiment.f_hi_hz=6.0", "experiment.per_decade=1", "experiment.repetitions=1",
            "experiment.cycles=3.0", "experiment.min_wavelet_s=0.0", "experiment.pause_s=0.3"]
RTOL = 1e-9


def _sea_run(scenario: str, sets, out: Path, single: bool) -> Path:
    cmd = [PY, "-m", "sea_control.bringup", scenario, "--out", str(out)] + (["--single-process"] if single else [])
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-3000:]
    return Path(r.stdout.strip().splitlines()[-1])


def _offline_fr(sets):
    from sea_control.experiments import osl_frequency_response as fr
    from sea_control.experiments.cli import resolve_params
    from sea_control.experiments.osl_loop import OSLLoop
    from sea_control.core.freq_id import log_frequencies, wavelet_schedule, wavelet_signal
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    params = resolve_params(fr.tables(), load_params_file(config_path("osl_frequency_response")), parse_set_args(sets))
    cfg = fr.configurations(params)["dob_on"]
    ex = cfg["experiment"]
    loop = OSLLoop.build(cfg, seed=0)
    # OSLLoop.build's stability check runs the FSF on unit states and leaves the
    # predictor's phi_j history (_prev, _c23) changed (dob_stability.loop_matrix
    # restores only the buffer and the DOB state): start from the reset state the
    # nodes start from. Reported to the OSL core owner.
    loop.reset()
    f = log_frequencies(ex["f_lo_hz"], ex["f_hi_hz"], ex["per_decade"])
    sched = wavelet_schedule(f, ex["repetitions"], ex["cycles"], ex["min_wavelet_s"], ex["pause_s"])
    r = loop.run(sched[-1].t1 + 0.1, lambda t: wavelet_signal(t, sched, ex["amplitude_rad"]))
    metrics = _metrics(r["t"], r["theta_j"], r["tau_s"], sched, cfg)
    return cfg, sched, r, metrics


def _metrics(t, theta_j, tau_s, sched, cfg):
    """Table III metrics exactly as osl_frequency_response.frequency_response computes them."""
    from sea_control.core.freq_id import identify, table3_metrics
    from sea_control.core.fsf import FSFController

    idf = identify(t, theta_j, tau_s, sched)
    fs = np.array(sorted(idf))
    H = np.array([complex(idf[x]["H_re"], idf[x]["H_im"]) for x in fs])
    num, den = FSFController(cfg["fsf_controller"]).design.compliance_tf()
    Hd = np.polyval(num, 2j * np.pi * fs) / np.polyval(den, 2j * np.pi * fs)
    return table3_metrics(fs, H, Hd)


def _graph_fr(bag: Path, cfg, sched):
    from sea_control.contract import read_signals

    s = read_signals(bag, ["/osl/measurement", "/osl/motor_command"])
    N, K_s = cfg["plant_sim"]["nominal.N"], cfg["plant_sim"]["nominal.K_s"]
    m, c = s["/osl/measurement"], s["/osl/motor_command"]
    n = len(c["V_a"])
    phi_a, phi_j = np.array(m["phi_a"][:n]), np.array(m["phi_j"][:n])
    T = cfg["plant_sim"]["nominal.T_s"]
    t = np.arange(n) * T
    sig = {"theta_j": phi_j / N, "tau_s": K_s * (phi_j - phi_a) / N, "V_cmd": np.array(c["V_a"]), "V_hat": np.array(c["V_d_hat"])}
    return sig, _metrics(t, sig["theta_j"], sig["tau_s"], sched, cfg), m["stamp_ns"][:n]


@pytest.mark.parametrize("single", [False, True], ids=["processes", "single_process"])
def test_osl_frequency_response_equivalence(tmp_path: Path, ros_domain: int, single: bool):
    cfg, sched, r, metrics = _offline_fr(SHORT_FR)
    bag = _sea_run("config/run_osl_frequency_response.yaml", SHORT_FR, tmp_path / "run", single)
    sig, m3, stamps = _graph_fr(bag, cfg, sched)
    n = len(r["t"])
    assert len(sig["V_cmd"]) == n, "every sample recorded"
    from sea_control.contract import sample_index
    assert [sample_index(s, cfg["plant_sim"]["nominal.T_s"]) for s in stamps] == list(range(n))
    for k in ("theta_j", "tau_s", "V_cmd", "V_hat"):
        np.testing.assert_allclose(sig[k], r[k], rtol=RTOL, atol=1e-12, err_msg=k)
    for band in ("0.5", "0.5-5", "0.5-50"):
        for q, v in metrics[band].items():
            assert m3[band][q] == pytest.approx(v, rel=RTOL, abs=1e-12), (band, q)


SHORT_RF = ["experiment.loads_increasing=[2.5]", "experiment.initial_move_s=1.0", "experiment.period_s=1.0",
            "experiment.cycles_per_load=1", "experiment.calibration=false"]


def _offline_rf(sets):
    from sea_control.experiments import rfsea_mass_estimation as me
    from sea_control.experiments.cli import resolve_params
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    params = resolve_params(me.tables(), load_params_file(config_path("rfsea_mass_estimation")), parse_set_args(sets))
    cfg, imp, ex = me._setup(params)
    sc = me._scenario(ex, list(ex["loads_increasing"]))
    return me.simulate(params, sc, 0, cfg, imp, estimate=True)


def test_rfsea_mass_estimation_equivalence(tmp_path: Path, ros_domain: int):
    from sea_control.contract import read_signals

    r = _offline_rf(SHORT_RF)
    bag = _sea_run("config/run_rfsea_mass_estimation.yaml", SHORT_RF, tmp_path / "run", single=False)
    s = read_signals(bag, ["/rfsea/state_estimate", "/rfsea/force_command"])
    e, f = s["/rfsea/state_estimate"], s["/rfsea/force_command"]
    n = len(r["t"])
    assert len(f["delta_theta"]) == n and len(e["m_hat"]) == n
    for key, got in (("theta_hat", e["theta_hat"]), ("theta_ddot_hat", e["theta_ddot_hat"]), ("tau_L_hat", e["tau_L_hat"]),
                     ("m_hat", e["m_hat"]), ("delta_theta", f["delta_theta"])):
        np.testing.assert_allclose(np.array(got), r[key], rtol=RTOL, atol=1e-12, err_msg=key)
    assert np.array_equal(np.array(e["estimation_active"]) != 0.0, r["active"])
    # the summary number of this run: the window-end RLS error
    from sea_control.experiments.rfsea_scenario import window_end_errors
    sc_min = 1.0 + 0.01
    a = window_end_errors(r["t"], r["m_hat"], r["m_true"], r["active"], sc_min)["mean_pct"]
    b = window_end_errors(r["t"], np.array(e["m_hat"]), r["m_true"], np.array(e["estimation_active"]) != 0.0, sc_min)["mean_pct"]
    assert b == pytest.approx(a, rel=RTOL)
