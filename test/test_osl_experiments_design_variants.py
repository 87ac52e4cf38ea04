"""OSL frequency response (paper 001), design variants on short runs of their own: the default on a
linear wavelet grid, the phi_j extrapolation (order 2, Hermite, band-limited) at two frictions, a
lagging rate estimate, and a driver dead band in place of the friction.
"""
import pytest

from conftest_osl import SHORT
from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import run_experiment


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
