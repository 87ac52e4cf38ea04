"""`sea_experiment rfsea_force_step` end to end: summary.json layout, table beside the paper, bad --set."""
import json

from sea_control.experiments.cli import main


def test_cli_writes_summary_and_table(tmp_path, capsys):
    rc = main(["rfsea_force_step", "--set", "force_step.duration=2.0", "--set", "force_step.settle_window=0.8",
               "--seed", "2", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["experiment"] == "rfsea_force_step" and s["seed"] == 2
    m = s["metrics"]
    assert abs(m["p_dob_bias_n"]) < 0.02 < 0.4 < abs(m["p_only_bias_n"])
    assert s["paper"]["p_only_bias_n"] == 0.8
    assert s["parameters"]["plant_sim"]["arm_locked"] is True      # from config/rfsea_force_step.yaml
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
