"""OSL frequency response (paper 001), one shortened run shared by the module (``freq_summary``; 5
frequencies, 2 repetitions, conftest_osl.SHORT): the summary's keys, the calibrated DOB-off column and
the paper's DOB against Table III, the DOB stability limits, our default design's targets, and Table
III read on the admittance against the impedance.

The full experiment (5 repetitions, 11 frequencies) runs in `make demo` / `sea_experiment`.
"""
import pytest

from conftest_osl import SHORT
from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import run_experiment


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
