"""`sea_experiment rfsea_force_step` end to end: summary.json layout, table beside the paper, bad --set."""
import json

import pytest

from sea_control.experiments.cli import main


def test_cli_writes_summary_and_table(tmp_path, capsys):
    """Fig. 4 at 5 N, short run (2 s, bias over the last 0.8 s), seed 2.

    - P-only: the paper's bias of "approximately 0.8 N" (Fig. 4; the text gives no sign). The
      ball-screw friction was calibrated to it (config/rfsea_linkage.yaml); measured here -0.804 N
      (below the desired force: friction holds the nut back). Without the screw friction it is -0.455 N,
      at F_c_screw = 0.5 N -0.62 N: the band -0.9..-0.7 N fails both.
    - P+DOB, measured force: |bias| < 0.02 N (issue target; measured +0.006 N).
    - True force on the load (derived): the sensor reads F_s = -K_s,nom x_s, the load gets
      -K_s,true x_s = (1 + dK_s) F_s with dK_s = mismatch.K_s = +2 %, so at rest
      true bias = (1 + dK_s)(F_d + bias) - F_d (measured: to 1e-4 N), = F_d dK_s = +0.10 N for a zero
      measured bias (measured: P+DOB +0.106 N, P-only -0.720 N). The loop zeroes what its sensor sees,
      not the force on the load: plant != model.
    """
    rc = main(["rfsea_force_step", "--set", "force_step.duration=2.0", "--set", "force_step.settle_window=0.8",
               "--seed", "2", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["experiment"] == "rfsea_force_step" and s["seed"] == 2
    m = s["metrics"]
    assert m["p_only_bias_n"] == pytest.approx(-0.8, abs=0.1), m                  # Fig. 4 "approximately 0.8 N"
    assert abs(m["p_dob_bias_n"]) < 0.02, m
    F_d, dK = s["parameters"]["force_step"]["F_desired"], s["parameters"]["plant_sim"]["mismatch.K_s"]
    assert F_d == 5.0 and dK == 0.02                       # Fig. 4's step; the default +2 % spring-rate mismatch
    for label in ("p_only", "p_dob"):                      # true force = (1 + dK_s) x measured force, at rest
        assert m[f"{label}_true_bias_n"] == pytest.approx((1 + dK) * (F_d + m[f"{label}_bias_n"]) - F_d, abs=0.005), m
    assert m["p_dob_true_bias_n"] == pytest.approx(F_d * dK, abs=0.015), m        # plant != model: +0.1 N not seen
    assert s["parameters"]["plant_sim"]["arm_locked"] is True      # from config/rfsea_force_step.yaml
    assert s["paper"]["p_only_bias_n"] == 0.8              # the summary's paper block carries Fig. 4's figure
    out = capsys.readouterr().out
    assert "P+DOB steady bias" in out and "~0.8" in out


def test_cli_rejects_bad_set_with_reason(tmp_path, capsys):
    rc = main(["rfsea_force_step", "--set", "plant_sim.load.masses=[-2.0]", "--out", str(tmp_path)])
    assert rc == 2
    assert "load.masses" in capsys.readouterr().err
    assert not (tmp_path / "summary.json").exists()


def test_experiment_module_examples_hold():
    """The docstring examples of the RFSEA experiment modules (not covered by test_doctests)."""
    import doctest
    import importlib

    for name in ("rfsea_loop", "rfsea_cascade", "rfsea_filter_compare", "rfsea_force_step"):
        mod = importlib.import_module(f"sea_control.experiments.{name}")
        assert doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0, name
