"""Experiment rfsea_mass_estimation (paper 000, Section IV) on the true RFSEA plant, shortened.

One shortened run (the paper's 2.5 kg steps up to 5 kg and back, one
initial-estimate mass) checks the
issue's targets with the unmodelled effects and the default mismatch on; the
full run (all loads, three initial masses) is in docs/readme/rfsea_mass_impedance.md.
"""
import json

import pytest

from sea_control.experiments import cli
from sea_control.experiments.cli import run_experiment

SHORT = {"experiment": {"loads_increasing": [0.0, 2.5, 5.0], "loads_decreasing": [5.0, 2.5, 0.0], "initial_masses": [5.0]}}


@pytest.fixture(scope="module")
def summary():
    return run_experiment("rfsea_mass_estimation", SHORT, seed=0)


def test_summary_layout(summary):
    m = summary["metrics"]
    for est in ("rls", "lms"):
        for key in ("err_pct_1p5s", "err_pct_2p0s"):
            assert isinstance(m["initial"][est][key], float)
    for run in ("increasing", "decreasing"):
        r = m[run]
        for key in ("rls_err_pct", "lms_err_pct"):
            assert isinstance(r[key], float)
        assert len(r["lowest_point_dev_deg_with"]) == 3 and len(r["lowest_point_dev_deg_without"]) == 3
    json.dumps(summary, allow_nan=False)          # strict JSON


def test_rls_targets(summary):
    m = summary["metrics"]
    assert m["initial"]["rls"]["err_pct_1p5s"] < 5.0
    for run in ("increasing", "decreasing"):
        assert m[run]["rls_err_pct"] < 1.0, m[run]["rls"]
        assert m[run]["lms_err_pct"] >= 10 * m[run]["rls_err_pct"]          # paper-like LMS step
        assert m[run]["lms_best_err_pct"] >= 10 * m[run]["rls_err_pct"]     # best-tuned LMS too (short run: ~900x)
    assert 0.9 < m["calibration"]["tau_scale"] < 1.1


def test_lowest_point_invariant_with_estimation_not_without(summary):
    for run in ("increasing", "decreasing"):
        r = summary["metrics"][run]
        by_mass = dict(zip(r["loads_kg"], zip(r["lowest_point_dev_deg_with"], r["lowest_point_dev_deg_without"])))
        assert max(abs(d) for d in r["lowest_point_dev_deg_with"]) < 0.5, r      # second dip of each load
        w0, w25, w5 = (by_mass[m][1] for m in (0.0, 2.5, 5.0))
        assert w0 < w25 - 0.2 < w5 - 0.4, r                                      # without: grows with mass
        assert w5 > abs(by_mass[5.0][0]) + 0.4, r
        imp = dict(zip(r["loads_kg"], zip(r["delta_theta_deg_at_lowest_with"], r["delta_theta_deg_at_lowest_without"])))
        assert max(abs(v[0]) for v in imp.values()) < 0.3, r                   # impedance output: mass-independent
        assert imp[5.0][1] > 2.5 and imp[2.5][1] > 1.2, r                        # ... and not without (g r m cos / K_d)


QUICK = {"loads_increasing": [2.5], "loads_decreasing": [2.5], "initial_masses": [2.5], "calibration": False,
         "initial_move_s": 2.0, "period_s": 1.0, "cycles_per_load": 1}   # a 4-s run of each kind


def _quick(**over) -> dict:
    return {"experiment": {**QUICK, **over.pop("experiment", {})}, **over}


def test_cli_writes_summary_and_rejects_bad_set(tmp_path, capsys):
    quick = [a for k, v in QUICK.items() for a in ("--set", f"experiment.{k}={json.dumps(v)}")]
    assert cli.main(["rfsea_mass_estimation", *quick, "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["experiment"] == "rfsea_mass_estimation" and "paper" in s
    assert s["metrics"]["initial"]["rls"]["err_pct_2p0s"] is not None
    out = capsys.readouterr().out
    assert "25.570" in out                        # the paper column is printed beside ours
    for bad, why in (("impedance_controller.mass_estimator.lam=1.5", "0 < mass_estimator.lam <= 1"),
                     ("impedance_controller.mass_estimator.m0=-1", "out of range"),
                     ("experiment.loads_increasing=[2.5,-1]", "out of range"),
                     ("plant_sim.load.masses=[5.0]", "set experiment.loads_increasing"),
                     ("impedance_controller.mass_estimator.method=nlms", "is the ROS graph's setting and would be ignored"),
                     ("impedance_controller.mass_estimator.lms_mu=0.01", "experiment.lms_paper_tau_s / lms_mu_grid")):
        assert cli.main(["rfsea_mass_estimation", "--set", bad, "--out", str(tmp_path / "bad")]) == 2
        assert why in capsys.readouterr().err
    assert not (tmp_path / "bad" / "summary.json").exists()


def test_gate_torque_threshold_is_applied():
    """gating.tau_min reaches the experiment's gate: above every load torque of the run no sample
    is used, so there is no window estimate (it was accepted and ignored)."""
    on = run_experiment("rfsea_mass_estimation", _quick(), seed=0)["metrics"]
    off = run_experiment("rfsea_mass_estimation", _quick(impedance_controller={"gating.tau_min": 100.0}), seed=0)["metrics"]
    assert on["increasing"]["rls"]["mean_pct"] is not None and on["increasing"]["rls"]["mean_pct"] < 10.0, on["increasing"]
    assert off["increasing"]["rls"]["mean_pct"] is None, off["increasing"]["rls"]


def test_initial_errors_of_a_shorter_run_are_not_read_at_its_end():
    """With a 1-s initial move the estimate at 1.5 s and 2.0 s does not exist: '-' (None), not the
    value at 1 s printed beside the paper's 1.5 s / 2.0 s figures."""
    m = run_experiment("rfsea_mass_estimation", _quick(experiment={"initial_move_s": 1.0}), seed=0)["metrics"]["initial"]
    for k in ("rls", "lms", "lms_best", "nlms_best"):
        assert m[k]["err_pct_1p5s"] is None and m[k]["err_pct_2p0s"] is None, m[k]
        assert m[k]["err_pct_end"] is not None, m[k]


def test_a_load_the_actuator_cannot_hold_is_a_one_line_error(tmp_path, capsys):
    """50 kg is within the load range but beyond the 897 N force limit: the arm drops into its end stop
    and the run stops with the reason (was a ValueError traceback, exit 1)."""
    heavy = [a for k, v in {**QUICK, "loads_increasing": [50.0], "loads_decreasing": [50.0], "initial_masses": [50.0]}.items()
             for a in ("--set", f"experiment.{k}={json.dumps(v)}")]
    assert cli.main(["rfsea_mass_estimation", *heavy, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "simulated run stopped at t = " in err and "50 kg load" in err and "cannot hold" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "o" / "summary.json").exists(), err


def test_scenario_docstring_examples():
    import doctest

    from sea_control.experiments import rfsea_scenario

    assert doctest.testmod(rfsea_scenario, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0


@pytest.mark.parametrize("inertia_acc", ["desired", "measured"])
def test_impedance_loop_stable_when_estimate_overshoots(inertia_acc: str):
    """A 7.5 kg estimate on a 2.5 kg load for a whole run (worse than the first samples after a
    decrease) on the true plant: the loop stays bounded, Delta theta stays near (m_hat - m) g r cos / K_d,
    with the inertia of Delta m taken on the desired acceleration (the default) and on the measured one
    (with this arm PID, softer than K_d, both are bounded: rfsea_mass_impedance.md)."""
    import numpy as np

    from sea_control.core.gating import WindowGate
    from sea_control.core.impedance import ImpedanceModel
    from sea_control.experiments import rfsea_mass_estimation as me
    from sea_control.experiments.cli import resolve_params
    from sea_control.experiments.rfsea_loop import FixedMass, RFSEALoop

    params = resolve_params(me.tables(), {}, {"experiment": {"initial_move_s": 1.0}})
    _, imp, ex = me._setup(params)
    sc = me._scenario(ex, [2.5])
    n = int(round(sc.t_end / imp.T_s))
    ref = np.array([sc.reference(k * imp.T_s) for k in range(n)])
    loop_params = {s: dict(params[s]) for s in ("plant_sim", "state_estimator", "dob", "arm_controller")}
    loop_params["plant_sim"].update({"load.masses": [2.5], "theta_0": sc.theta_init})
    hook = me.ScheduledImpedance(ImpedanceModel(imp), sc, WindowGate(sc.centres, 0.3), imp.T_s)
    if inertia_acc == "measured":
        class Measured(me.ScheduledImpedance):
            def compensate(self, tau_meas: float, m_hat: float, theta: float, theta_ddot: float) -> float:
                if not self.windows.update(self.k * self.T_s):
                    return 0.0
                return self.model.compensate(tau_meas, m_hat, theta, theta_ddot)   # no theta_ddot_ref
        hook = Measured(ImpedanceModel(imp), sc, WindowGate(sc.centres, 0.3), imp.T_s)
    log = RFSEALoop(loop_params, seed=0, mass_estimator=FixedMass(7.5), impedance=hook).run(ref[:, 0], ref[:, 1])
    assert np.all(np.isfinite(log.theta)) and np.all(np.isfinite(log.delta_theta))
    assert np.degrees(np.abs(log.theta - ref[:, 0])).max() < 25.0
    static = np.degrees(5.0 * 9.81 * imp.r * np.cos(np.radians(ex["dip_deg"])) / imp.K_d)   # 2.3 deg
    assert np.degrees(np.abs(log.delta_theta)).max() < 2.0 * static


def test_first_dip_after_load_change_bumpless(summary):
    """The first dip after each load change (estimate still stale at its start): with the bumpless
    feedforward transfer of ArmPID measured -0.7 deg (increases) and +1.3 deg (decreases) in the full
    run; without it -3.5 deg and up to +10 deg. Bound 2.0 deg = measured plus margin."""
    m = summary["metrics"]
    for run in ("increasing", "decreasing"):
        first = m[run]["lowest_point_dev_deg_with_first_dip"][1:]       # dips right after a change
        assert max(abs(d) for d in first) < 2.0, (run, first)
