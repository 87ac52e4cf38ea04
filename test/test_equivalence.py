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


SHORT_WALK = ["experiment.strides=2"]


def _osl_params(name, sets):
    import importlib

    from sea_control.experiments.cli import resolve_params
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    mod = importlib.import_module(f"sea_control.experiments.{name}")
    params = resolve_params(mod.tables(), load_params_file(config_path(name)), parse_set_args(sets))
    return mod, mod.configurations(params)["dob_on"]


def _summary(monkeypatch, mod, cfg, graph_signals=None):
    """The experiment's own summary of one configuration (frequency_response / walking_run).

    The loop runs exactly as the experiment builds it (its stability check
    included: dob_stability analyses deep copies and leaves every component
    byte-identical, test_dob_stability). With ``graph_signals`` the loop's run()
    returns the signals recorded from the node graph instead, so the summary
    numbers come from the experiment's own metric code in both cases.
    """
    from sea_control.experiments import osl_loop

    run = osl_loop.OSLLoop.run
    captured = {}

    def run_capture(self, *a, **kw):
        r = graph_signals if graph_signals is not None else run(self, *a, **kw)
        captured.update(r)
        return r

    with monkeypatch.context() as m:
        m.setattr(osl_loop.OSLLoop, "run", run_capture)
        fn = mod.frequency_response if hasattr(mod, "frequency_response") else mod.walking_run
        out = fn(cfg, seed=0)
    return out, captured


def _graph_signals(bag: Path, cfg):
    from sea_control.contract import read_signals, sample_index

    s = read_signals(bag, ["/osl/measurement", "/osl/motor_command"])
    N, K_s, T = cfg["plant_sim"]["nominal.N"], cfg["plant_sim"]["nominal.K_s"], cfg["plant_sim"]["nominal.T_s"]
    m, c = s["/osl/measurement"], s["/osl/motor_command"]
    n = len(c["V_a"])
    assert [sample_index(x, T) for x in c["stamp_ns"]] == list(range(n)), "every sample recorded, in order"
    phi_a, phi_j = np.array(m["phi_a"][:n]), np.array(m["phi_j"][:n])
    return {"t": np.arange(n) * T, "theta_j": phi_j / N, "theta_a": phi_a / N, "tau_s": K_s * (phi_j - phi_a) / N,
            "V_cmd": np.array(c["V_a"]), "V_hat": np.array(c["V_d_hat"]), "tau_s_true": np.full(n, np.nan),
            "diverged": np.array(0)}


def _compare(a, b, path=""):
    if isinstance(a, dict):
        for k in a:
            _compare(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        np.testing.assert_allclose(np.array(b, dtype=float), np.array(a, dtype=float), rtol=RTOL, atol=1e-12, err_msg=path)
    elif isinstance(a, (int, float, np.floating)) and not isinstance(a, bool):
        assert b == pytest.approx(a, rel=RTOL, abs=1e-12), path


@pytest.mark.parametrize("name,sets,single", [
    ("osl_frequency_response", SHORT_FR, False), ("osl_frequency_response", SHORT_FR, True),
    ("osl_walking_perturbation", SHORT_WALK, False), ("osl_walking_perturbation", SHORT_WALK, True)],
    ids=["fr-processes", "fr-single_process", "walk-processes", "walk-single_process"])
def test_osl_equivalence(tmp_path: Path, ros_domain: int, monkeypatch, name, sets, single):
    mod, cfg = _osl_params(name, sets)
    off, r = _summary(monkeypatch, mod, cfg)
    assert off.get("diverged") is False
    bag = _sea_run(f"config/run_{name}.yaml", sets, tmp_path / "run", single)
    sig = _graph_signals(bag, cfg)
    assert len(sig["V_cmd"]) == len(r["t"])
    for k in ("theta_j", "theta_a", "tau_s", "V_cmd", "V_hat"):
        np.testing.assert_allclose(sig[k], r[k], rtol=RTOL, atol=1e-12, err_msg=k)
    on_graph, _ = _summary(monkeypatch, mod, cfg, sig)
    _compare({k: v for k, v in off.items() if k not in ("spectral_radius",)}, on_graph)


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


@pytest.mark.parametrize("single", [False, True], ids=["processes", "single_process"])
def test_rfsea_mass_estimation_equivalence(tmp_path: Path, ros_domain: int, single: bool):
    from sea_control.contract import read_signals

    r = _offline_rf(SHORT_RF)
    bag = _sea_run("config/run_rfsea_mass_estimation.yaml", SHORT_RF, tmp_path / "run", single=single)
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
