"""Experiment rfsea_mass_estimation (paper 000, Section IV) on the true RFSEA plant, shortened.

One shortened run (the paper's 2.5 kg steps up to 5 kg and back, one
initial-estimate mass) checks the
issue's targets with the unmodelled effects and the default mismatch on; the
full run (all loads, three initial masses) is in docs/readme/rfsea_mass_impedance.md.
"""
import json
import math
from pathlib import Path

import pytest

from sea_control.experiments import cli
from sea_control.experiments.cli import run_experiment

SHORT = {"experiment": {"loads_increasing": [0.0, 2.5, 5.0], "loads_decreasing": [5.0, 2.5, 0.0], "initial_masses": [5.0]}}


@pytest.fixture(scope="module")
def summary():
    return run_experiment("rfsea_mass_estimation", SHORT, seed=0)


def test_summary_layout(summary) -> None:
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


def test_rls_targets(summary) -> None:
    """Issue targets (< 5 % initial, < 1 % window error), LMS far behind, and the torque-chain scale.

    The calibration absorbs any proportional torque-chain error, so ``rls_err_pct < 1`` alone cannot
    see one (a 6 % error in tau_L passed it). In simulation the scale is known: the calibration run
    (4 kg, seed + 1000) does not depend on the test loads, so the short run's tau_scale is the full
    run's, measured 0.98620 here and 0.986 in docs/readme/rfsea_mass_impedance.md; its raw window
    estimates are +1.40 % / +1.40 % (mismatch + CoM offset of the true plant), above the 1 % target,
    so the calibration is what meets it. abs 0.004 = a 0.4 % chain error; a paired calibration-off
    run would cost another ~13 s for the same +1.4 %.
    """
    m = summary["metrics"]
    assert m["initial"]["rls"]["err_pct_1p5s"] < 5.0
    for run in ("increasing", "decreasing"):
        assert m[run]["rls_err_pct"] < 1.0, m[run]["rls"]
        assert m[run]["lms_err_pct"] >= 10 * m[run]["rls_err_pct"]          # paper-like LMS step
        assert m[run]["lms_best_err_pct"] >= 10 * m[run]["rls_err_pct"]     # best-tuned LMS too (short run: ~900x)
    cal = m["calibration"]
    assert cal["tau_scale"] == pytest.approx(0.986, abs=0.004), cal                  # measured (see docstring)
    raw_pct = [100.0 * (x / cal["mass_kg"] - 1.0) for x in cal["raw_window_estimates_kg"]]
    assert all(1.0 < e < 1.8 for e in raw_pct), (raw_pct, cal)                       # uncalibrated: misses 1 %


def test_lowest_point_invariant_with_estimation_not_without(summary) -> None:
    """Fig. 10: with the RLS in the loop the lowest point and the impedance output do not depend on the
    load; without estimation (m_hat = m_ref = 0) the impedance output at the lowest point is the load
    torque over K_d (derived from (13), (18), (32)): m (g r cos(dip) + r^2 A w^2 / 2) / K_d, the
    gravity of the load at the 40 deg dip plus its inertia at the dip's acceleration (A w^2 / 2 for
    the reference A (1 - cos w t) / 2), with the nominal r, K_d and the scenario of this run. The
    calibration makes the measured torque read the nominal model, so the true plant's r + dr and beta
    do not enter. 2.988 / 1.494 deg at 5 / 2.5 kg; measured 2.940 / 1.482 (-1.6 / -0.8 %: the arm,
    not at the reference, sits 0.94 / 0.33 deg deeper, cos falls by 1.4 / 0.5 %). rel 4 %.
    """
    p = summary["parameters"]
    r_arm, K_d = p["state_estimator"]["geometry.r"], p["impedance_controller"]["impedance.K_d"]
    A, w = math.radians(p["experiment"]["dip_deg"]), 2 * math.pi / p["experiment"]["period_s"]
    per_kg = math.degrees((9.81 * r_arm * math.cos(A) + r_arm ** 2 * A * w * w / 2) / K_d)   # 0.598 deg/kg
    for run in ("increasing", "decreasing"):
        r = summary["metrics"][run]
        by_mass = dict(zip(r["loads_kg"], zip(r["lowest_point_dev_deg_with"], r["lowest_point_dev_deg_without"])))
        assert max(abs(d) for d in r["lowest_point_dev_deg_with"]) < 0.5, r      # second dip of each load
        w0, w25, w5 = (by_mass[m][1] for m in (0.0, 2.5, 5.0))
        assert w0 < w25 - 0.2 < w5 - 0.4, r                                      # without: grows with mass
        assert w5 > abs(by_mass[5.0][0]) + 0.4, r
        imp = dict(zip(r["loads_kg"], zip(r["delta_theta_deg_at_lowest_with"], r["delta_theta_deg_at_lowest_without"])))
        assert max(abs(v[0]) for v in imp.values()) < 0.3, r                   # impedance output: mass-independent
        for mass, (_, without) in imp.items():                                  # ... and not without: derived
            assert without == pytest.approx(mass * per_kg, rel=0.04, abs=0.02), (mass, without, mass * per_kg)


QUICK = {"loads_increasing": [2.5], "loads_decreasing": [2.5], "initial_masses": [2.5], "calibration": False,
         "initial_move_s": 2.0, "period_s": 1.0, "cycles_per_load": 1}   # a 4-s run of each kind


def _quick(**over) -> dict:
    return {"experiment": {**QUICK, **over.pop("experiment", {})}, **over}


def test_cli_writes_summary_and_rejects_bad_set(tmp_path, capsys) -> None:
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
                     # the estimator is state_estimator.estimator (graph) or fixed (RLS here): no method parameter
                     ("impedance_controller.mass_estimator.method=nlms", "mass_estimator.method is not a parameter"),
                     ("impedance_controller.mass_estimator.lms_mu=0.01", "experiment.lms_paper_tau_s / lms_mu_grid")):
        assert cli.main(["rfsea_mass_estimation", "--set", bad, "--out", str(tmp_path / "bad")]) == 2
        assert why in capsys.readouterr().err
    assert not (tmp_path / "bad" / "summary.json").exists()


def test_gate_torque_threshold_is_applied() -> None:
    """gating.tau_min reaches the experiment's gate: above every load torque of the run no sample
    is used, so there is no window estimate (it was accepted and ignored)."""
    on = run_experiment("rfsea_mass_estimation", _quick(), seed=0)["metrics"]
    off = run_experiment("rfsea_mass_estimation", _quick(impedance_controller={"gating.tau_min": 100.0}), seed=0)["metrics"]
    assert on["increasing"]["rls"]["mean_pct"] is not None and on["increasing"]["rls"]["mean_pct"] < 10.0, on["increasing"]
    assert off["increasing"]["rls"]["mean_pct"] is None, off["increasing"]["rls"]


def test_initial_errors_of_a_shorter_run_are_not_read_at_its_end() -> None:
    """With a 1-s initial move the estimate at 1.5 s and 2.0 s does not exist: '-' (None), not the
    value at 1 s printed beside the paper's 1.5 s / 2.0 s figures."""
    m = run_experiment("rfsea_mass_estimation", _quick(experiment={"initial_move_s": 1.0}), seed=0)["metrics"]["initial"]
    for k in ("rls", "lms", "lms_best", "nlms_best"):
        assert m[k]["err_pct_1p5s"] is None and m[k]["err_pct_2p0s"] is None, m[k]
        assert m[k]["err_pct_end"] is not None, m[k]


def test_a_load_the_actuator_cannot_hold_is_a_one_line_error(tmp_path, capsys) -> None:
    """50 kg is within the load range but beyond the 897 N force limit: the arm drops into its end stop
    and the run stops with the reason (was a ValueError traceback, exit 1)."""
    heavy = [a for k, v in {**QUICK, "loads_increasing": [50.0], "loads_decreasing": [50.0], "initial_masses": [50.0]}.items()
             for a in ("--set", f"experiment.{k}={json.dumps(v)}")]
    assert cli.main(["rfsea_mass_estimation", *heavy, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "simulated run stopped at t = " in err and "50 kg load" in err and "cannot hold" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "o" / "summary.json").exists(), err


def test_scenario_docstring_examples() -> None:
    import doctest

    from sea_control.experiments import rfsea_scenario

    assert doctest.testmod(rfsea_scenario, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0


@pytest.mark.parametrize("inertia_acc", ["desired", "measured"])
def test_impedance_loop_stable_when_estimate_overshoots(inertia_acc: str) -> None:
    """A 7.5 kg estimate on a 2.5 kg load for a whole run (worse than the first samples after a
    decrease) on the true plant: the loop stays bounded, Delta theta stays near (m_hat - m) g r cos / K_d,
    with the inertia of Delta m taken on the desired acceleration (the default) and on the measured one
    (with this arm PID, softer than K_d, both are bounded: rfsea_mass_impedance.md).

    Numbers (K_d 150 N m/rad, r 0.2 m, 40 deg dip, 3 s period, windows +-0.3 s, no calibration here):
    - static = 5 kg g r cos(40 deg) / K_d = 2.87 deg. Delta theta peaks at the window's end, where the
      reference is back at 36.2 deg: 5 kg g r cos(36.2 deg) / K_d = 3.02 deg (derived); measured
      -3.084 / -3.100 deg (desired / measured theta''; +2.0 / +2.5 %: mostly the load inertia and the
      uncalibrated +1.4 % torque chain); rel 6 %, so a 10 % error in K_d fails. The sign: an
      overshooting estimate lifts the arm (theta is positive down), Delta theta never goes positive.
    - tracking: the largest error, 13.96 deg, is the 1-s move from 30 deg to 0, before any window
      (Delta theta = 0 there): the bound 18 deg only says the run did not diverge. From the first
      window on, where the overshoot acts: measured 3.30 deg (arm PID lag about 3 deg, plus
      Delta theta), bound 5 deg.
    """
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
    err = np.degrees(np.abs(log.theta - ref[:, 0]))
    from_window = np.arange(n) * imp.T_s >= sc.centres[0] - 0.3     # from the first window on
    assert err.max() < 18.0, err.max()                                      # 13.96 deg, in the initial move
    assert err[from_window].max() < 5.0, err[from_window].max()             # 3.30 deg
    static = np.degrees(5.0 * 9.81 * imp.r * np.cos(np.radians(ex["dip_deg"])) / imp.K_d)   # 2.87 deg
    assert static == pytest.approx(2.87, abs=0.01)
    edge = np.radians(ex["dip_deg"]) / 2 * (1 + np.cos(2 * np.pi * 0.3 / ex["period_s"]))   # 36.2 deg, window end
    peak = np.degrees(5.0 * 9.81 * imp.r * np.cos(edge) / imp.K_d)                         # 3.02 deg
    dth = np.degrees(log.delta_theta)
    assert dth.max() < 0.05 and dth.min() == pytest.approx(-peak, rel=0.06), (dth.min(), dth.max(), peak)


def test_first_dip_after_load_change_bumpless(summary) -> None:
    """The first dip after each load change (estimate still stale at its start): with the bumpless
    feedforward transfer of ArmPID measured -0.7 deg (increases) and +1.3 deg (decreases) in the full
    run; without it -3.5 deg and up to +10 deg. Bound 2.0 deg = measured plus margin."""
    m = summary["metrics"]
    for run in ("increasing", "decreasing"):
        first = m[run]["lowest_point_dev_deg_with_first_dip"][1:]       # dips right after a change
        assert max(abs(d) for d in first) < 2.0, (run, first)


def test_graph_refuses_a_mass_estimator_method(tmp_path: Path) -> None:
    """The graph's estimator is ``state_estimator.estimator``. Until session 18 the tables also held
    ``mass_estimator.method``, which sea_run accepted and the state_estimator ignored: a run with
    ``method=lms`` ran RLS. It is refused now, and ``estimator`` is what the reason offers."""
    import subprocess
    import sys

    repo = Path(__file__).resolve().parents[1]
    base = [sys.executable, "-m", "sea_control.bringup", "config/run_rfsea_mass_estimation.yaml", "--write-params"]
    for sect in ("state_estimator", "impedance_controller"):
        r = subprocess.run(base + ["--out", str(tmp_path / sect), "--set", f"{sect}.mass_estimator.method=lms"],
                           cwd=repo, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
        assert f"{sect}.mass_estimator.method is not a parameter" in r.stderr, r.stderr[-2000:]
        assert sect != "state_estimator" or ", estimator," in r.stderr, r.stderr[-2000:]   # offered instead
    r = subprocess.run(base + ["--out", str(tmp_path / "ok"), "--set", "state_estimator.estimator=lms"],
                       cwd=repo, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "estimator: lms" in (tmp_path / "ok" / "params.yaml").read_text()
