"""The node executables at start: bad values and bad params files fail (status 2) with a clear reason;
``--help`` lists every parameter with default, units and range (the table of the model it says) and
starts nothing, also into a closed pipe; state_estimator builds each mass estimator and comes up.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any, Callable, List, Tuple

import pytest

from conftest import PY, REPO, start_node, wait_for_line


BAD = [
    ("fsf_controller", ["-p", "K_k:=-5.0"], "fsf_controller.K_k = -5.0 is out of range"),
    ("fsf_controller", ["-p", "K_k:=stiff"], "fsf_controller: error: -p: fsf_controller.K_k = 'stiff' has the wrong type: expected a number"),
    ("fsf_controller", ["-p", "predictor.enable:=true", "-p", "predictor.env_model:=bandlimited"], "expected >= 4, e.g. 16"),
    ("dob", ["-p", "variant:=paper", "-p", "q_dc:=1.0", "-p", "f_q_hz:=60.0"], "predicted unstable"),
    ("dob", ["-p", "variant:=paper"], "q_dc = 0.95 with variant = paper: expected 1.0"),
    ("gait_trajectory", ["-p", "nominal.N:=0.5"], "nominal.N = 0.5 is out of range"),
    ("plant_sim", ["-p", "model:=osl"], "plant_sim.model = 'osl' is not allowed"),
    ("state_estimator", ["-p", "estimator:=kalman_rls"], "state_estimator.estimator = 'kalman_rls' is not allowed"),
    # an OSL params file for the force DOB: the reason says which model's table was used
    ("dob", ["--params-file", "config/osl_frequency_response.yaml", "-p", "model:=rfsea_linkage"],
     "dob.enabled is not a parameter of dob: expected one of"),
    ("dob", ["--params-file", "config/osl_frequency_response.yaml", "-p", "model:=rfsea_linkage"],
     "(the table of model 'rfsea_linkage': is the params file for another model?)"),
]


@pytest.mark.parametrize("name,args,reason", BAD, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD)])
def test_bad_value_fails_with_reason(ros_domain: int, name: str, args: List[str], reason: str) -> None:
    p = start_node(name, args)
    out = p.communicate(timeout=30)[0]
    assert p.returncode == 2, out
    assert reason in out, out


#: One node-specific row of each node's --help: (name, default, units, range), as in docs/readme/ros_nodes.md and
#: the node's table (plant_sim's mismatch.b, gait_trajectory's walking-gait stride, the FSF stiffness, the Q cutoff, ...)
HELP_ROWS = {
    "plant_sim": ("mismatch.b", "0.05", "-", "[-0.5, 5]"),
    "gait_trajectory": ("stride_period_s", "1.2", "s", "[0.3, 10]"),
    "fsf_controller": ("K_k", "50.0", "N m/rad", "(0, 10000]"),
    "dob": ("f_q_hz", "120.0", "Hz", "[0.1, 220]"),
    "state_estimator": ("spring.hp_hz", "15.0", "Hz", "[0.01, 200]"),
    "impedance_controller": ("impedance.K_d", "150.0", "N m/rad", "(0, 100000]"),
}


@pytest.mark.parametrize("name", ["plant_sim", "gait_trajectory", "fsf_controller", "dob", "state_estimator", "impedance_controller"])
def test_help_lists_the_parameters_and_starts_nothing(name: str) -> None:
    """``<node> --help`` prints the usage and every parameter with default, units, range; exit 0, no node.

    Every parameter: each spec of the node's table (runner.offline_table of the node class, the table the
    node declares) has a row giving its name and repr(default). With its units and range, written out
    here: a common one (diagnostics_period_s) and a node-specific one (HELP_ROWS)."""
    import importlib
    import re

    from sea_control.nodes.base import SeaNode
    from sea_control.nodes.runner import offline_table

    r = subprocess.run([PY, "-m", f"sea_control.nodes.{name}", "--help"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: {name} [--help] [--ros-args") and "ready:" not in r.stdout + r.stderr
    rows = {ln.split()[0]: ln.split()[1] for ln in r.stdout.splitlines()[3:] if ln.startswith("  ")}
    mod = importlib.import_module(f"sea_control.nodes.{name}")
    cls = next(c for c in vars(mod).values() if isinstance(c, type) and issubclass(c, SeaNode) and c.NODE_NAME == name)
    specs = offline_table(cls).specs
    assert len(specs) > 8 and {sp.name: repr(sp.default).split()[0] for sp in specs} == rows, r.stdout
    for row in (("diagnostics_period_s", "1.0", "s", "[0.05, 60]"), HELP_ROWS[name]):
        pattern = r"^  " + r"\s+".join(re.escape(f) for f in row) + r"\s"
        assert re.search(pattern, r.stdout, re.M), (row, r.stdout)


def test_help_says_which_model_its_table_is_for_and_how_to_see_the_other() -> None:
    """plant_sim's (and dob's, gait_trajectory's) table depends on a read-only switch: ``--help`` printed
    the default model's alone, with nothing saying so (README walk-through, session 18). It says so now,
    and ``--help`` after ``--ros-args`` is help too (it was "bad ROS arguments")."""
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([PY, "-m", "sea_control.nodes.plant_sim", *args], cwd=REPO, capture_output=True, text=True, timeout=60)

    r = run("--help")
    assert r.returncode == 0 and "  arm_locked " not in r.stdout, r.stdout[-500:]
    assert ("(The parameters of model 'osl_testbed'. For 'rfsea_linkage': plant_sim --help --ros-args -p model:=rfsea_linkage)"
            in r.stdout), r.stdout[-500:]
    for args in (("--help", "--ros-args", "-p", "model:=rfsea_linkage"), ("--ros-args", "-p", "model:=rfsea_linkage", "--help")):
        r = run(*args)
        assert r.returncode == 0 and "  arm_locked " in r.stdout and "  driver.deadband_v " not in r.stdout, (args, r.stderr)
        assert "The parameters of model 'rfsea_linkage'" in r.stdout and "ready:" not in r.stdout + r.stderr


@pytest.mark.parametrize("name", ["plant_sim", "recorder"])
def test_help_into_a_closed_pipe_is_not_an_error(name: str) -> None:
    """``<node> --help | head -3``: the reader may close the pipe before the text is written; that is
    exit 0 without a traceback (it was a BrokenPipeError). Deterministic: the read end is closed first."""
    r_fd, w_fd = os.pipe()
    p = subprocess.Popen([PY, "-m", f"sea_control.nodes.{name}", "--help"], cwd=REPO, stdout=w_fd, stderr=subprocess.PIPE,
                         text=True)
    os.close(w_fd)
    os.close(r_fd)                       # nobody reads: the first write fails with EPIPE
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0 and "Traceback" not in err and "BrokenPipe" not in err, err


def test_bad_params_files(tmp_path: Path, ros_domain: int) -> None:
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("fsf_controller:\n  ros__parameters:\n    K_k: [1, 2\n")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("fsf_controller:\n  ros__parameters:\n    K_kk: 50.0\n")
    inconsistent = tmp_path / "friction.yaml"
    inconsistent.write_text("plant_sim:\n  ros__parameters:\n    friction.coulomb_nm: 0.5\n    friction.stiction_nm: 0.1\n")
    cases = [("fsf_controller", bad_yaml, f"params file {bad_yaml} is not valid YAML"),
             ("fsf_controller", unknown, "fsf_controller.K_kk is not a parameter of fsf_controller"),
             ("fsf_controller", tmp_path / "missing.yaml", "does not exist"),
             ("plant_sim", inconsistent, "expected stiction >= Coulomb")]
    procs = [(n, start_node(n, ["--params-file", str(f)]), r) for n, f, r in cases]
    for n, p, r in procs:
        out = p.communicate(timeout=30)[0]
        assert p.returncode == 2 and r in out, (n, out)


@pytest.mark.parametrize("estimator", ["lms", "nlms", "none"])
def test_state_estimator_takes_each_estimator(ros_domain: int, make_node: Callable[..., Any], estimator: str) -> None:
    """``state_estimator`` builds the mass estimator named by ``estimator``: LMSMassEstimator, plain
    for lms and normalised for nlms, FixedMass at ``impedance.m_ref`` for none (rls is the default of
    every graph test; the estimators' accuracy is in test_mass_estimation.py). Checked on the node
    built in process, and by its behaviour: the same excited samples move an lms/nlms estimate (the
    two differently) and leave none's at m_ref = 1.5 kg. The executable then comes up and stops cleanly."""
    import signal

    from sea_control.core.mass_estimation import LMSMassEstimator
    from sea_control.experiments.rfsea_loop import FixedMass
    from sea_control.nodes.state_estimator import StateEstimatorNode

    def run(e: str) -> Tuple[Any, float]:
        mass = make_node(StateEstimatorNode, "-p", f"estimator:={e}", "-p", "impedance.m_ref:=1.5").core["mass"]
        m0 = mass.m_hat
        for i in range(200):  # a static load with the arm moving slowly (excited, active)
            m = mass.update(0.3 + 0.001 * i, 0.5 * (-1) ** i, -9.81 * 0.2 * 2.0, True)
        return mass, m - m0

    mass, moved = run(estimator)
    if estimator == "none":
        assert type(mass) is FixedMass and mass.m_hat == 1.5 and moved == 0.0, (type(mass), mass.m_hat)
    else:
        assert type(mass) is LMSMassEstimator and mass.normalized == (estimator == "nlms"), type(mass)
        other = run("nlms" if estimator == "lms" else "lms")[1]
        assert moved != 0.0 and moved != other, (moved, other)

    p = start_node("state_estimator", ["-p", f"estimator:={estimator}"])
    lines: List[str] = []
    wait_for_line(p, "ready: lockstep mode", 30.0, lines)  # fails naming the line, the output and the status
    p.send_signal(signal.SIGINT)
    out = p.communicate(timeout=30)[0]
    assert p.returncode == 0, "".join(lines) + out
