"""The sea_experiment command line: an invalid --set exits non-zero in one line without a summary,
inputs that failed after the run are refused before it, and --set '**.name=value' reaches every section.
"""
import subprocess
import sys

import pytest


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
