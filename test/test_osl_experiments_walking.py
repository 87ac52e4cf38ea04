"""OSL walking perturbation (paper 001, (34)-(37)): the 4-stride run against the measured values and the
paper, walking_metrics on synthetic signals, and settings that would measure no impedance refused.
"""
import math
from pathlib import Path
from typing import List

import numpy as np
import pytest

from sea_control.experiments.cli import run_experiment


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
