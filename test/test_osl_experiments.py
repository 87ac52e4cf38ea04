"""OSL offline experiments (paper 001): shortened runs against the targets, CLI contract, calibration.

The full experiments (5 repetitions, 11 frequencies) run in `make demo` / `sea_experiment`;
here fewer frequencies and repetitions keep each check meaningful and the file < ~1.5 min.
"""
import math
import subprocess
import sys
from pathlib import Path
from typing import List

import numpy as np
import pytest

from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import run_experiment

SHORT = {"per_decade": 2, "repetitions": 2, "pause_s": 1.0, "compare_predictor": False}  # 0.5, 1.58, 5, 15.8, 50 Hz


@pytest.fixture(scope="module")
def freq_summary():
    return run_experiment("osl_frequency_response", {"experiment": SHORT})


def test_summary_keys_are_the_contract(freq_summary):
    m = freq_summary["metrics"]
    assert set(m["gains"]) == {"K1", "K2", "B1", "B2"}
    assert m["latency_samples"] == 4                     # the calibrated testbed is the default
    for k in ("default", "paper"):
        assert set(m["dob_max_stable_cutoff_hz"][k]) == {"0.7", "1.5"}
    for sec in ("fsf_controller", "dob"):              # the effective values, not the overridden defaults
        assert freq_summary["parameters"][sec]["latency_samples"] == 4, sec
    for c in ("dob_off", "dob_paper", "dob_on"):
        for b in ("0.5", "0.5-5", "0.5-50"):
            assert set(m[c][b]) >= {"magnitude_rmspe_pct", "phase_rmse_deg", "combined_rmspe_pct"}


def test_calibrated_dob_off_column_close_to_table3(freq_summary):
    """Calibration-drift guard, not evidence: osl_calibrate fits the testbed's friction so that these
    DOB-off cells match Table III 'Off' (its cost is the squared relative error of the nine cells),
    so agreement with the paper is fitted here, not found.

    The bounds are this file's short run (5 frequencies, 2 repetitions, seed 0; measured in session
    17; seeds 1-3 give the same cells to 0.01, F_c +-0.1 % moves them by at most 0.03) +- 1.5 points,
    which F_c 3.8 N m (-8 %) already leaves (0.5 Hz magnitude 26.9 %):

    =====================  =========  =====  ===================
    cell                   short run  paper  full run (README)
    =====================  =========  =====  ===================
    0.5 Hz magnitude %     29.24      28.0   29.2
    0.5 Hz combined %      39.83      36.3   39.8
    [0.5, 5] combined %    36.59      38.7   36.7
    (0.5, 50] magnitude %  32.87      46.2   32.3
    (0.5, 50] phase deg    16.66      30.1   19.2
    (0.5, 50] combined %   41.58      53.2   43.2
    =====================  =========  =====  ===================

    Recorded negative result (README "Where we differ"; docs/readme/issue2_audit.md, 7.4 "partly"):
    the high band stays 10-14 points below the paper's. The fitted disturbance, gearbox friction at
    the motor, reaches tau_s only as about f/99 under the FSF (docs/readme/osl_transmission.md) and
    fits the low band only; none of the mechanisms tried in sessions 4-13 closes the high band.
    Asserted: magnitude < 46.2 - 10 and combined < 53.2 - 8 over (0.5, 50] Hz.
    """
    off, paper = freq_summary["metrics"]["dob_off"], fr.PAPER["dob_off"]
    for band, metric, ours in (("0.5", "magnitude_rmspe_pct", 29.24), ("0.5", "combined_rmspe_pct", 39.83),
                               ("0.5-5", "combined_rmspe_pct", 36.59), ("0.5-50", "magnitude_rmspe_pct", 32.87),
                               ("0.5-50", "phase_rmse_deg", 16.66), ("0.5-50", "combined_rmspe_pct", 41.58)):
        assert off[band][metric] == pytest.approx(ours, abs=1.5), (band, metric, off[band][metric])
    assert off["0.5-50"]["magnitude_rmspe_pct"] < paper["0.5-50"]["magnitude_rmspe_pct"] - 10.0   # the known gap
    assert off["0.5-50"]["combined_rmspe_pct"] < paper["0.5-50"]["combined_rmspe_pct"] - 8.0


#: The paper's DOB (10 Hz, zeta 0.7) on this file's short run (5 frequencies, 2 repetitions, seed 0),
#: measured in session 17: (magnitude %, phase deg, combined %) per Table III band.
PAPER_DOB_SHORT = {"0.5": (3.73, 0.89, 4.05), "0.5-5": (14.08, 9.20, 22.52), "0.5-50": (30.09, 19.09, 41.56)}
#: Their bounds. Seeds 1-3 move the cells by up to 0.05 / 0.05 / 0.02 at 0.5 Hz, 0.45 / 0.65 / 1.29
#: over [0.5, 5] and 0.17 / 0.25 / 0.54 over (0.5, 50] (session 17); about twice that is allowed.
PAPER_DOB_TOL = {"0.5": (1.0, 0.5, 1.0), "0.5-5": (1.5, 1.5, 2.5), "0.5-50": (1.5, 1.5, 2.0)}


def test_paper_dob_limits_and_validation(freq_summary):
    """The paper's DOB at its Table III setting (10 Hz, zeta 0.7) on the calibrated testbed against
    Table III 'On': the only column the calibration did not fit, so the only held-out validation.

    Measured (session 17; the full run from the README / issue2_audit.md 7.5; the last column is the
    same short run with the paper's DOB at 5 Hz, half its setting):

    =====================  =========  =====  ========  =========================================  =====
    cell                   short run  paper  full run  against the paper                          5 Hz
    =====================  =========  =====  ========  =========================================  =====
    0.5 Hz magnitude %     3.73       7.2    3.7       **disagrees**: about half                  7.02
    0.5 Hz phase deg       0.89       2.88   0.9       **disagrees**: a third                     2.75
    0.5 Hz combined %      4.05       8.9    4.0       **disagrees**: about half                  8.60
    [0.5, 5] magnitude %   14.08      11.8   12.4      agrees within 3                            13.95
    [0.5, 5] phase deg     9.20       14.9   8.1       **disagrees**: 5.7 (full run 6.8) below    16.85
    [0.5, 5] combined %    22.52      28.3   19.7      **disagrees**: 5.8 (full run 8.6) below    30.70
    (0.5, 50] magnitude %  30.09      31.1   35.9      agrees here; the full run is 4.8 above     28.88
    (0.5, 50] phase deg    19.09      21.7   18.2      2.6 (full run 3.5) below                   20.34
    (0.5, 50] combined %   41.56      47.0   44.9      5.4 (full run 2.1) below                   43.09
    =====================  =========  =====  ========  =========================================  =====

    So the model matches the paper's DOB-on magnitude over the two wide bands and not at 0.5 Hz, where
    our loop is about twice as accurate as the paper's (3.7 against 7.2 %). Asserted: every cell
    two-sided at this run's value (PAPER_DOB_TOL), the two wide-band magnitudes within 3.5 points of
    the paper, and the 0.5 Hz magnitude below 0.6 x the paper's (a recorded negative result).

    The setting is told apart from half of it by the 0.5 Hz cells (the wide-band magnitudes are within
    1.3 points of each other): asserted, the 10 Hz magnitude at 0.5 Hz below 0.6 x the 5 Hz one (one
    extra configuration, about 1.5 s; seeds 0-2 give the 5 Hz cell as 7.02-7.03 %). Eight of the nine
    cells of the paper's column lie closer to our 5 Hz run than to our 10 Hz run on this grid (all but
    the (0.5, 50] magnitude); Table III states 10 Hz, and that is what is asserted against.

    The limits: 10.34 Hz at zeta 0.7 is a calibration-drift guard, not a prediction of the paper's
    ~10 Hz: osl_calibrate's cost penalises limits below LIMIT_FLOOR_HZ = 10.3 and pulls the limit
    toward 10 Hz. 14.06 Hz at zeta 1.5 is a recorded miss (paper ~5 Hz; README "The paper's DOB
    limit at zeta 1.5 is not reproduced": no latency or parameter error of the linear loop gives it).
    Both are regression values of dob_stability.max_stable_cutoff (the README prints 10.3 / 14.1).
    """
    from sea_control.experiments.cli import resolve_params
    from sea_control.params import load_params_file
    from sea_control.share import config_path

    m = freq_summary["metrics"]
    lim = m["dob_max_stable_cutoff_hz"]["paper"]
    assert lim["0.7"] == pytest.approx(10.34, abs=0.1)                # drift guard (fitted; floor 10.3)
    assert lim["1.5"] == pytest.approx(14.06, abs=0.1)                # recorded miss: paper about 5 Hz
    assert lim["1.5"] > 2.5 * fr.PAPER["dob_max_stable_cutoff_hz"]["paper"]["1.5"]
    on_p, paper = m["dob_paper"], fr.PAPER["dob_paper"]
    assert not on_p["diverged"]
    for band, values in PAPER_DOB_SHORT.items():
        for metric, ours, tol in zip(fr.METRICS, values, PAPER_DOB_TOL[band]):
            assert on_p[band][metric] == pytest.approx(ours, abs=tol), (band, metric, on_p[band][metric])
    for band in ("0.5-5", "0.5-50"):                                  # the held-out agreement
        assert on_p[band]["magnitude_rmspe_pct"] == pytest.approx(paper[band]["magnitude_rmspe_pct"], abs=3.5), band
    mag05 = on_p["0.5"]["magnitude_rmspe_pct"]
    assert mag05 < 0.6 * paper["0.5"]["magnitude_rmspe_pct"]           # recorded miss: 3.7 against 7.2 %

    # the paper's setting against half of it, everything else equal
    scenario = load_params_file(config_path("osl_frequency_response"))
    cfg10, cfg5 = (fr.configurations(resolve_params(fr.tables(), scenario, {"experiment": dict(SHORT, paper_f_q_hz=f)}))
                   ["dob_paper"] for f in (10.0, 5.0))
    assert (cfg10["dob"]["f_q_hz"], cfg5["dob"]["f_q_hz"], cfg5["dob"]["zeta"]) == (10.0, 5.0, 0.7)
    for sec in cfg10:
        assert {k for k in cfg10[sec] if cfg5[sec][k] != cfg10[sec][k]} <= {"f_q_hz", "paper_f_q_hz"}, sec
    half = fr.frequency_response(cfg5, seed=0)
    assert not half["diverged"] and mag05 < 0.6 * half["0.5"]["magnitude_rmspe_pct"], (mag05, half["0.5"])


def test_default_design_targets(freq_summary):
    """Targets of issue 2 sec. 8 for our default design (full run: 0.7 %, 4.5 %, 19.7 %).

    The short run here has 5 frequencies instead of 11 and measures 0.67 %, 6.1 %, 20.1 %;
    the targets themselves are asserted (the session-5 default, Hermite extrapolation and
    q_dc 0.9, gave 2.1 %, 4.4 %, 24.6 % here; with f_q = 60 Hz 25.7 %).
    """
    m = freq_summary["metrics"]
    assert freq_summary["parameters"]["fsf_controller"]["predictor.enable"]
    assert m["dob_max_stable_cutoff_hz"]["default"]["0.7"] >= 30.0
    assert m["dob_on_setting"]["f_q_hz"] >= 30.0 and not m["dob_on"]["diverged"]
    assert m["dob_on"]["0.5"]["magnitude_rmspe_pct"] <= 3.0
    assert m["dob_on"]["0.5-5"]["magnitude_rmspe_pct"] < 7.7
    assert m["dob_on"]["0.5-50"]["combined_rmspe_pct"] < 25.0


def test_default_design_meets_the_high_band_target_on_a_linear_grid():
    """The paper does not state its wavelet grid. On a linear one (experiment.spacing linear, every
    2 Hz here, 1 repetition) the (0.5, 50] band leans on its upper decade: our default measures
    18.3 % combined (target < 25 %); the session-5 default (Hermite extrapolation, q_dc 0.9) 27.7 %."""
    ex = {"spacing": "linear", "step_hz": 2.0, "repetitions": 1, "pause_s": 1.0, "run_paper_configs": False,
          "compare_predictor": False}
    s = run_experiment("osl_frequency_response", {"experiment": ex})
    assert s["parameters"]["experiment"]["spacing"] == "linear"
    m = s["metrics"]["dob_on"]
    assert m["0.5-50"]["combined_rmspe_pct"] < 25.0
    assert m["0.5-5"]["magnitude_rmspe_pct"] < 7.7 and m["0.5"]["magnitude_rmspe_pct"] <= 3.0
    old = run_experiment("osl_frequency_response", {"experiment": ex, "dob": {"q_dc": 0.9},
                                                    "fsf_controller": {"predictor.env_order": 3}})
    assert old["metrics"]["dob_on"]["0.5-50"]["combined_rmspe_pct"] > 25.0


def test_phi_j_extrapolation_order_2_default_against_hermite_and_bandlimited():
    """The phi_j extrapolation of the FSF predictor (fsf_controller.predictor.env_order / env_model), our
    DOB on, short run (5 frequencies), at the calibrated friction (4.15 / 4.64 N m at the motor) and at a
    plausible one (0.5 / 0.6 N m). Measured, magnitude RMSPE over [0.5, 5] Hz and combined over (0.5, 50]:

    ============  ==================  ===================
    extrapolation  calibrated           plausible
    ============  ==================  ===================
    order 2       6.1 % / 20.1 %      1.4 % / 11.5 %
    Hermite (3)   3.1 % / 24.9 %      5.0 % / 22.0 %
    band-limited  6.7 % / 26.5 %      0.8 % / 18.5 %
    ============  ==================  ===================

    With the DOB in the loop the cubic Hermite's gain peak above 20 Hz costs the high band; the
    constant-acceleration extrapolation (the default since session 6) is best there at both frictions.
    The Hermite keeps the lowest [0.5, 5] Hz error on the calibrated testbed, the band-limited predictor
    at plausible friction (docs/readme/osl_plant_fsf_gait.md)."""
    ex = {**SHORT, "run_paper_configs": False}
    bl = {"predictor.env_model": "bandlimited", "predictor.env_window": 16, "predictor.env_order": 3}
    out = {}
    for name, fx in (("order2", {}), ("hermite", {"predictor.env_order": 3}), ("bandlimited", bl)):
        for fric, (c, st) in (("plausible", (0.5, 0.6)), ("calibrated", (4.15, 4.64))):
            s = run_experiment("osl_frequency_response", {"experiment": ex, "fsf_controller": fx,
                                                          "plant_sim": {"friction.coulomb_nm": c, "friction.stiction_nm": st}})
            assert s["parameters"]["fsf_controller"]["predictor.env_order"] == (2 if name == "order2" else 3)
            out[name, fric] = s["metrics"]["dob_on"]
    hi = {k: v["0.5-50"]["combined_rmspe_pct"] for k, v in out.items()}
    lo = {k: v["0.5-5"]["magnitude_rmspe_pct"] for k, v in out.items()}
    for fric in ("plausible", "calibrated"):
        assert hi["order2", fric] < hi["hermite", fric] - 3.0 and hi["order2", fric] < hi["bandlimited", fric] - 3.0, hi
    assert lo["order2", "calibrated"] < 7.7 and lo["hermite", "calibrated"] < lo["order2", "calibrated"], lo
    assert lo["bandlimited", "plausible"] < lo["order2", "plausible"] < 0.5 * lo["hermite", "plausible"], lo


#: Walking test, 4 strides, seed 0 (session 17): impedance RMSE (37) and torque tracking RMSE [N m] per
#: configuration. Seeds 1 and 2 and F_c +0.1 % move them by at most 0.0014 / 0.0023 N m.
WALKING_MEASURED = {"dob_on": (0.7533, 1.1903), "dob_paper": (1.0221, 1.7402), "dob_off": (1.1001, 2.4686)}


def test_walking_runs_and_reports(tmp_path):
    """Walking perturbation (34)-(37), 4 strides, seed 0. Impedance RMSE / torque tracking RMSE:
    ours 0.75 / 1.19 N m, the paper's DOB (5 Hz, zeta 1.5) 1.02 / 1.74, DOB off 1.10 / 2.47 (the full
    run is the same, README). Asserted two-sided at these values (WALKING_MEASURED, +-0.05 / +-0.1
    N m), the ordering, and the target of issue 2 (8.5): ours < 1 N m.

    Recorded negative result: the paper's 4.17 N m (Sec. III-D, its DOB at 5 Hz / 1.5, on the
    hardware) is not reproduced; its DOB measures 1.02 N m here, a quarter of that (asserted < 0.35 x
    4.17). The docs name no cause: the supply does not move it (1.01 N m at 41 V, 1.02 at 48 V,
    docs/readme/osl_dob_walking_limit.md); the error left in simulation is mostly stick-slip of the
    calibrated friction after the pulse (docs/readme/osl_dob_experiments.md); and the set-up departs
    from the paper where the paper cannot be read as printed (the "3-second" pulse is 0.3 s here; (36)
    uses Delta theta_j; docs/readme/paper_errata.md).

    Angle tracking: the environment motor is ideal (``env.mode: ideal``), so theta_j is the imposed
    angle and its "tracking error" is the encoder's own error, quantisation and noise, in the joint
    frame: sqrt(q^2 / 12 + sigma^2) / N = sqrt(0.022^2 / 12 + 0.00573^2) deg / 50 = 1.71e-4 deg
    (measured 1.747e-4 in every configuration, session 17). Asserted within 10 %: it fails if theta_j
    is not the imposed angle at the reference's sample (one sample of misalignment gives 0.35 deg). With ``env.mode: motor``, the 30 Hz servo,
    it is 0.036 deg, also the same in every configuration: the servo sets it, not the knee, so that
    mode is not asserted.
    """
    s = run_experiment("osl_walking_perturbation", {"experiment": {"strides": 4}})
    m, per, ps = s["metrics"], s["metrics"]["per_config"], s["parameters"]["plant_sim"]
    for c, (imp, torque) in WALKING_MEASURED.items():
        assert per[c]["impedance_rmse_nm"] == pytest.approx(imp, abs=0.05), (c, per[c])
        assert per[c]["torque_tracking_rmse_nm"] == pytest.approx(torque, abs=0.1), (c, per[c])
    assert m["impedance_rmse_nm"] == per["dob_on"]["impedance_rmse_nm"] < 1.0     # target (paper: 4.17 Nm)
    assert m["impedance_rmse_nm"] < per["dob_paper"]["impedance_rmse_nm"] < per["dob_off"]["impedance_rmse_nm"]
    paper = s["paper"]["dob_paper"]["impedance_rmse_nm"]
    assert paper == 4.17 and per["dob_paper"]["impedance_rmse_nm"] < 0.35 * paper   # recorded miss, see above
    assert ps["env.mode"] == "ideal" and ps["enable.quantisation"] and ps["enable.noise"]
    encoder_deg = math.hypot(ps["encoder_resolution_deg"] / math.sqrt(12.0), math.degrees(ps["noise.phi_std_rad"]))
    for c in per:
        assert per[c]["angle_tracking_rmse_deg"] == pytest.approx(encoder_deg / ps["nominal.N"], rel=0.1), (c, per[c])
    assert per["dob_on"]["strides_used"] == [2, 3]


def test_walking_metrics_from_signals_picks_the_last_stride_pair():
    """walking_metrics (signals in, (34)-(37) out): stride 3 vs stride 2 of 4; stride 1 is ignored."""
    from sea_control.experiments.osl_walking_perturbation import walking_metrics
    from sea_control.core.gait import gait_table
    gp = gait_table().resolve()
    T, spn, K_s, K_k = 1.0 / 450.0, 540, 191.0, 50.0
    t = np.arange(4 * spn) * T
    theta_j = np.zeros_like(t)
    theta_j[3 * spn:] = 0.01                                # perturbed stride: Delta theta_j = 0.01 rad, constant
    theta_j[spn:2 * spn] = 0.3                              # stride 1: must not enter
    theta_a = theta_j.copy()                                # no spring deflection: eps = K_k * 0.01 = 0.5 N m
    r = walking_metrics(t, theta_j, theta_a, K_s * (theta_j - theta_a), theta_j, np.zeros_like(t), 4, gp,
                        K_s, K_k, 1.59)
    assert r["strides_used"] == [2, 3]
    assert r["impedance_rmse_nm"] == pytest.approx(0.5, rel=1e-12)
    assert r["angle_tracking_rmse_deg"] == 0.0 and r["torque_tracking_rmse_nm"] == 0.0
    with pytest.raises(ValueError, match="beyond the"):
        walking_metrics(t, theta_j, theta_a, theta_j, theta_j, theta_j, 6, gp, K_s, K_k, 1.59)
    with pytest.raises(ValueError, match="at least 2 strides"):
        walking_metrics(t, theta_j, theta_a, theta_j, theta_j, theta_j, 1, gp, K_s, K_k, 1.59)


@pytest.mark.parametrize("arg,reason", [
    ("dob.nonsense=1", "not a parameter of dob"),
    ("nosuch.x=1", "unknown section 'nosuch'"),
    ("dob.f_q_hz=-3", "out of range"),
    ("dob.f_q_hz=abc", "wrong type"),
    ("fsf_controller.p2_hz=80", "pole p2 at 80.00 Hz is above limit_hz"),
    ("fsf_controller.latency_samples=6", "conflicts with experiment.design_for_plant_latency"),
    ("experiment.paper_f_q_hz=40", "predicted unstable"),
    ("experiment.spacing=linear --set experiment.step_hz=8", "expected <= 5 Hz, so that [0.5, 5] Hz holds more than 0.5 Hz"),
    ("experiment.spacing=lin", "not allowed"),
    ("dob.v_supply=24", "conflicts with experiment.design_for_plant_latency = true, which designs for the plant's v_supply"),
    ("dob.nominal.T_s=0.005", "dob.nominal.T_s = 0.005 differs from plant_sim.nominal.T_s"),
    ("**.nominal.T_z=1", "/** parameter 'nominal.T_z' is declared by no section"),
])
def test_invalid_set_exits_nonzero_without_summary(tmp_path, arg, reason):
    out = tmp_path / "o"
    p = subprocess.run([sys.executable, "-m", "sea_control.experiments.cli", "osl_frequency_response",
                        *[x for a in arg.split(" --set ") for x in ("--set", a)], "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode != 0
    assert reason in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (out / "summary.json").exists()


@pytest.mark.parametrize("argv,reason", [
    (["osl_frequency_response", "--seed", "-1"], "--seed -1 is out of range: expected 0 <= seed <= 2147483647"),
    (["osl_walking_perturbation", "--set", "gait_trajectory.pulse.first_stride=3"],
     "pulse.first_stride = 3: the walking perturbation test needs 1"),
    (["osl_walking_perturbation", "--set", "gait_trajectory.pulse.every_n_strides=3"],
     "pulse.every_n_strides = 3: the walking perturbation test needs 2"),
    (["rfsea_mass_estimation", "--set", "experiment.nlms_mu_grid=[2.0]"], "expected 0 < nlms_mu_grid < 2"),
    (["rfsea_mass_estimation", "--set", "experiment.nlms_mu_grid=[]"], "nlms_mu_grid is empty"),
    (["rfsea_mass_estimation", "--set", "experiment.lms_mu_grid=[0.0]"], "expected 0 < lms_mu_grid"),
])
def test_cli_refuses_before_running(tmp_path, capsys, argv, reason):
    """Inputs that used to give a traceback after the run (a negative seed, a step-size grid the tuner
    cannot use) or were overridden silently (the walking test's pulse strides): exit 2, one line, no summary,
    nothing simulated."""
    import time

    from sea_control.experiments.cli import main

    t0 = time.monotonic()
    rc = main(argv + ["--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and reason in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
    assert time.monotonic() - t0 < 20.0   # refused up front: the experiments themselves take minutes


def test_set_under_the_ros_wildcard_reaches_every_section(tmp_path):
    """--set '**.name=value' applies to every section that declares the name (it was ignored)."""
    from sea_control.experiments.cli import resolve_params
    from sea_control.experiments.rfsea_force_step import tables

    p = resolve_params(tables(), None, {"**": {"nominal.T_s": 0.002}})
    assert {s: v["nominal.T_s"] for s, v in p.items() if "nominal.T_s" in v} == {"plant_sim": 0.002, "dob": 0.002}


def test_lagging_rate_estimate_breaks_the_hermite_not_the_default_or_position_only_predictor():
    """A one-pole lag of 80 Hz in the driver's rate estimate (plant_sim.velocity_filter_hz; the paper
    says the ActPack differentiates, not how) at friction 0.5 / 0.6 N m, our DOB on, short run.
    The Hermite's phi_j extrapolation (env_order 3) mixes positions and rates: [0.5, 5] Hz magnitude
    RMSPE goes from 5.0 % to 48 %. The default constant-acceleration extrapolation (env_order 2) goes
    from 1.4 % to 2.5 %. The band-limited predictor on positions only (predictor.env_use_rate false,
    exact to cubics) does not use the rate: 0.47 % -> 0.40 %."""
    ex = {**SHORT, "run_paper_configs": False}
    pos = {"predictor.env_model": "bandlimited", "predictor.env_window": 16, "predictor.env_use_rate": False,
           "predictor.env_order": 3}
    mag = {}
    for name, fx in (("hermite", {"predictor.env_order": 3}), ("default", {}), ("positions", pos)):
        for fv in (0.0, 80.0):
            s = run_experiment("osl_frequency_response", {"experiment": ex, "fsf_controller": fx, "plant_sim": {
                "friction.coulomb_nm": 0.5, "friction.stiction_nm": 0.6, "velocity_filter_hz": fv}})
            mag[name, fv] = s["metrics"]["dob_on"]["0.5-5"]["magnitude_rmspe_pct"]
    assert mag["hermite", 80.0] > 3.0 * mag["hermite", 0.0] and mag["hermite", 80.0] > 15.0, mag
    assert mag["default", 80.0] < 4.0 and mag["default", 80.0] < 0.2 * mag["hermite", 80.0], mag
    assert mag["positions", 80.0] < 1.0 and abs(mag["positions", 80.0] - mag["positions", 0.0]) < 0.5, mag


def test_table3_is_read_on_the_admittance(freq_summary):
    """Sec. III-A says the combined error subtracts "desired and measured impedance values". Read on
    tau_s / theta_j (``form="impedance"``), the cells need less friction (the refit of
    ``osl_calibrate --form impedance``: F_c 3.0 against 4.15 N m at d = 4), but the paper's DOB at
    10 Hz / 0.7 then measures about twice Table III's 31.1 % magnitude RMSPE over (0.5, 50] Hz, at
    the calibrated friction (61.6 % on this 5-frequency run) and at the refitted one (64.5 %; the
    refit's DOB-off 0.5 Hz cell is 26.8 %, paper 28.0). On the admittance it is 30.1 % in both.

    The refit's friction (3.005 / 3.493 N m) is pasted from ``osl_calibrate --form impedance``, which
    fitted it to these DOB-off cells: its 0.5 Hz cell against 28.0 is a calibration-drift guard
    (measured 26.78 % here, session 17; bound +-1.5). The content is the other assertions: the
    admittance reading keeps the paper's DOB at Table III's 31.1 % (both 30.1 %, asserted two-sided at
    this run's value +-1.5, seed 1 moves them by 0.34), the impedance reading doubles it."""
    from sea_control.experiments import osl_calibrate as cal

    target = fr.PAPER["dob_paper"]["0.5-50"]["magnitude_rmspe_pct"]
    m = freq_summary["metrics"]
    calibrated = {"bode": m["bode"]["dob_paper"]}
    assert cal.reread(calibrated, "admittance") is calibrated
    assert m["dob_paper"]["0.5-50"]["magnitude_rmspe_pct"] == pytest.approx(PAPER_DOB_SHORT["0.5-50"][0], abs=1.5)
    assert cal.reread(calibrated, "impedance")["0.5-50"]["magnitude_rmspe_pct"] > 1.5 * target
    refit = cal.base_params(4, {"friction.coulomb_nm": 3.005, "friction.stiction_nm": 3.493}, SHORT)
    cfgs = fr.configurations(refit)
    off = cal.reread(fr.frequency_response(cfgs["dob_off"], check=False), "impedance")
    assert off["0.5"]["magnitude_rmspe_pct"] == pytest.approx(26.78, abs=1.5)    # drift guard: fitted to 28.0
    paper = fr.frequency_response(cfgs["dob_paper"], check=False)
    assert paper["0.5-50"]["magnitude_rmspe_pct"] == pytest.approx(30.11, abs=1.5)   # Table III 31.1
    assert cal.reread(paper, "impedance")["0.5-50"]["magnitude_rmspe_pct"] > 1.5 * target


def test_a_driver_deadband_stands_in_for_the_friction_and_is_no_more_plausible():
    """Issue 2, 7.4: the DOB-off 0.5 Hz cell (paper 28.0 %) needs 4.15 N m of motor friction, about
    30 A of the 0.14 N m/A motor. A driver dead band does the same with 0.3 N m: 8 V, a sixth of the
    48 V supply, no more plausible (PWM dead time costs a few percent). The high band stays short.
    Measured on the calibration's run (11 frequencies, 1 repetition), magnitude RMSPE at 0.5 Hz /
    over (0.5, 50] Hz: 0.9 / 24.8 % without the dead band, 28.4 / 32.0 % with it (paper 28.0 / 46.2;
    the calibrated 4.15 N m: 29.2 / 32.3).

    The 8 V was chosen by hand to reach 28.0 %, so the 0.5 Hz check with 8 V is a calibration-drift
    guard; the content is the first and the last assertion (no dead band: the cell collapses; with
    it: the high band stays short)."""
    from sea_control.experiments import osl_calibrate as cal

    paper = fr.PAPER["dob_off"]["0.5"]["magnitude_rmspe_pct"]
    cells = {}
    for v_db in (0.0, 8.0):
        params = cal.base_params(4, {"friction.coulomb_nm": 0.3, "friction.stiction_nm": 0.4, "driver.deadband_v": v_db})
        cells[v_db] = fr.frequency_response(fr.configurations(params)["dob_off"], check=False)
    assert cells[0.0]["0.5"]["magnitude_rmspe_pct"] < 3.0
    assert cells[8.0]["0.5"]["magnitude_rmspe_pct"] == pytest.approx(paper, abs=2.0)
    assert cells[8.0]["0.5-50"]["magnitude_rmspe_pct"] < fr.PAPER["dob_off"]["0.5-50"]["magnitude_rmspe_pct"] - 10.0


@pytest.mark.parametrize("sets, reason", [
    (["experiment.strides=2"], "experiment.fade_in_s = 0.6 s reaches into stride 0, the unperturbed stride (34) compares "
                               "(it starts at 0 s): expected experiment.strides >= 4 with this fade-in"),
    (["experiment.fade_in_s=3.0"], "experiment.fade_in_s = 3 s reaches into stride 2"),
    (["gait_trajectory.pulse.enable=false"], "gait_trajectory.pulse.enable = false or pulse.amplitude_deg = 0: the walking "
                                             "test measures the impedance by a perturbation"),
    (["gait_trajectory.pulse.amplitude_deg=0"], "pulse.amplitude_deg = 0"),
])
def test_walking_settings_that_measure_no_impedance_are_refused(tmp_path: Path, sets: List[str], reason: str):
    """strides = 2 compared the faded-in stride 0 (11.4 Nm for 0.75); no pulse gave 0.003 Nm beside the
    paper's 4.17: refused before simulating, one line, no summary."""
    from conftest_osl import assert_refused_up_front

    assert_refused_up_front("osl_walking_perturbation", sets, reason, tmp_path / "o")
