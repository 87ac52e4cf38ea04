"""The plant of every experiment and schedule: one table (``sea_control.experiments.cli.PLANTS``).

Until session 19 it was guessed from the name's prefix twice: ``run_config._model_of`` gave
``rfsea_linkage`` to any ``rfsea_*`` name and ``osl_testbed`` to every other one, misspelt or not,
and ``analysis.experiments.configuration`` took any ``osl_*`` name for an OSL one. An unknown name
is now an error naming the known ones. No ROS: the tables and sea_run's resolve step only.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sea_control.params import ParamError

REPO = Path(__file__).resolve().parents[1]


def test_every_experiment_and_schedule_has_its_plant_in_the_one_table() -> None:
    from sea_control.experiments.cli import EXPERIMENTS, PLANTS, plant_of
    from sea_control.nodes.sources import TRAJECTORIES

    assert set(PLANTS) == set(EXPERIMENTS) | set(TRAJECTORIES), (sorted(PLANTS), EXPERIMENTS, sorted(TRAJECTORIES))
    assert set(PLANTS.values()) == {"osl_testbed", "rfsea_linkage"}
    assert plant_of("osl_zero") == "osl_testbed" and plant_of("rfsea_force_step") == "rfsea_linkage"
    for name in ("rfsea_typo", "osl_typo", "walking", ""):
        with pytest.raises(ParamError) as e:
            plant_of(name)
        assert str(e.value).startswith(f"unknown experiment or trajectory {name!r}: expected one of ") \
            and all(n in str(e.value) for n in PLANTS), str(e.value)


@pytest.mark.parametrize("experiment, model", [("rfsea_mass_estimaton", "rfsea_linkage"),
                                               ("rfsea_mass_estimaton", "osl_testbed"),
                                               ("walking", "osl_testbed")])
def test_sea_run_refuses_an_unknown_experiment_naming_the_known_ones(experiment: str, model: str) -> None:
    """The run table's check: 'rfsea_mass_estimaton' with the OSL model was said to need the RFSEA
    model, and 'walking' (any name without the prefix) passed as an OSL experiment."""
    from sea_control.experiments.cli import EXPERIMENTS
    from sea_control.run_config import RUN_TABLE

    with pytest.raises(ParamError) as e:
        RUN_TABLE.resolve({"experiment": experiment, "model": model})
    msg = str(e.value)
    assert f"sea_run.experiment = {experiment!r} is not an experiment: expected one of {', '.join(EXPERIMENTS)}" in msg, msg
    assert "sea_run.model" not in msg and len(msg.splitlines()) == 1, msg


def test_sea_run_command_line_names_the_misspelt_experiment(tmp_path: Path) -> None:
    """Through sea_run itself (--write-params: nothing is started): status 2, one line, a did-you-mean."""
    r = subprocess.run([sys.executable, "-m", "sea_control.bringup", "config/run_osl_frequency_response.yaml",
                        "--set", "sea_run.experiment=rfsea_mass_estimaton", "--write-params", "--out", str(tmp_path / "o")],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "is not an experiment" in err \
        and "(did you mean 'rfsea_mass_estimation'?)" in err, err
    assert not (tmp_path / "o" / "params.yaml").exists()


def test_a_schedule_of_the_other_plant_is_named_by_its_table_entry() -> None:
    from sea_control.run_config import RUN_TABLE

    with pytest.raises(ParamError, match="sea_run.trajectory = 'osl_zero' is a osl_testbed schedule: expected one for "
                                         "sea_run.experiment = 'rfsea_mass_estimation' \\(rfsea_linkage\\)"):
        RUN_TABLE.resolve({"experiment": "rfsea_mass_estimation", "model": "rfsea_linkage", "trajectory": "osl_zero",
                           "nodes": ["plant_sim", "gait_trajectory", "state_estimator", "impedance_controller", "dob"]})


def test_sea_analyze_configuration_takes_the_plant_from_the_table() -> None:
    """``configuration`` gave any ``osl_*`` name a DOB configuration ('osl_typo' -> 'dob_on')."""
    from sea_control.analysis.experiments import EXPERIMENT_TOPICS, configuration

    assert configuration("osl_frequency_response", {"dob": {"enabled": False}}) == "dob_off"
    assert configuration("osl_walking_perturbation", {"dob": {"variant": "paper"}}) == "dob_paper"
    assert configuration("rfsea_mass_estimation", {"state_estimator": {"estimator": "none"}}) == "increasing_without"
    assert configuration("generic", {}) == ""
    assert all(isinstance(configuration(e, {}), str) for e in EXPERIMENT_TOPICS)
    with pytest.raises(ParamError, match="unknown experiment or trajectory 'osl_typo': expected one of osl_frequency_response"):
        configuration("osl_typo", {})
