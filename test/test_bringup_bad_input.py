"""Bad input to ``sea_run`` and to the nodes it starts gets one line saying what, where and what was
expected, and the right exit status: never a traceback, a hang or a params file the nodes would refuse
(review_s18_c, items A5, A6, A7, A9, A11, A12). Real processes throughout."""
from __future__ import annotations

import subprocess
from pathlib import Path
from typing import List

from conftest import PY, REPO

SCENARIO = "config/run_osl_frequency_response.yaml"


def _run(args: List[str], timeout: float = 60.0) -> subprocess.CompletedProcess:
    r = subprocess.run([PY, "-m", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)
    assert "Traceback" not in r.stderr + r.stdout, r.stderr
    return r


def _write_params(out: Path, *sets: str) -> subprocess.CompletedProcess:
    return _run(["sea_control.bringup", SCENARIO, "--write-params", "--out", str(out)] + [a for s in sets for a in ("--set", s)])


def test_recorder_refuses_bad_ros_arguments_and_stray_arguments(tmp_path: Path, ros_domain: int) -> None:
    """A5: as every other node (runner.run_nodes), not rclpy's UnknownROSArgsError, nor a recording that ignores them."""
    rec = ["sea_control.nodes.recorder"]
    r = _run(rec + ["--ros-args", "--bogus", "-p", f"output:={tmp_path / 'b1'}"], timeout=30)
    assert r.returncode == 2 and "recorder: error: bad ROS arguments" in r.stderr, r.stderr
    assert "unknown ROS argument(s) '--bogus': expected --params-file FILE, -p NAME:=VALUE" in r.stderr, r.stderr
    r = _run(rec + ["extra_arg", "--ros-args", "-p", f"output:={tmp_path / 'b2'}"], timeout=30)
    assert r.returncode == 2 and "unexpected argument 'extra_arg'" in r.stderr, r.stderr
    assert not (tmp_path / "b2").exists()


def test_node_only_sets_are_validated_at_resolve_time(tmp_path: Path) -> None:
    """A6: a node-only ``--set`` its node would refuse fails before params.yaml is written (was: a ValueError
    traceback for n_steps=abc, exit 0 and the bad value in params.yaml for the others)."""
    for i, (s, words) in enumerate((("plant_sim.n_steps=abc", "plant_sim.n_steps = 'abc' has the wrong type"),
                                    ("recorder.bogus=1", "recorder.bogus is not a parameter of recorder"),
                                    ("fsf_controller.stale_timeout_s=.nan", "fsf_controller.stale_timeout_s = nan is not finite"),
                                    ("plant_sim.lockstep.timeout_s=-5", "plant_sim.lockstep.timeout_s = -5.0 is out of range"))):
        r = _write_params(tmp_path / f"w{i}", s)
        assert r.returncode == 2 and "sea_run: error: " + words in r.stderr, (s, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / f"w{i}" / "params.yaml").exists(), r.stderr


def test_plant_waits_for_missing_nodes_no_longer_than_its_timeout(tmp_path: Path, ros_domain: int) -> None:
    """A7: before sample 0 the plant waits for an expected node until its waits have not changed for
    ``lockstep.start_timeout_s``, then exits 3 naming them (it waited for ever); and sea_run refuses a node list
    that cannot close the loop."""
    r = _run(["sea_control.nodes.plant_sim", "--ros-args", "-p", "lockstep.expect_nodes:=[dob]",
              "-p", "lockstep.start_timeout_s:=1.0", "-p", "lockstep.ack_timeout_s:=0.0"], timeout=30)
    assert r.returncode == 3, r.stderr
    assert "lockstep start timeout: 1.0 s unchanged before sample 0: waiting for node dob not running" in r.stderr, r.stderr
    r = _write_params(tmp_path / "w", "sea_run.nodes=[plant_sim,recorder]")
    assert r.returncode == 2 and "gait_trajectory, fsf_controller, dob missing: the osl_testbed loop needs" in r.stderr, r.stderr


def test_single_process_records_the_params_file_in_the_bag(tmp_path: Path, ros_domain: int) -> None:
    """A9: in one process the recorder records every node's section of the run's params file at once, as
    with separate processes (it read sea_run's own argv: only 'recorder' without the service snapshots)."""
    from sea_control.bagio import BagReader

    out = tmp_path / "run"
    r = _run(["sea_control.bringup", SCENARIO, "--single-process", "--out", str(out), "--set", "sea_run.duration_s=0.2",
              "--set", "recorder.snapshot_parameters=false"], timeout=120)
    assert r.returncode == 0, r.stderr
    params = BagReader(out / "bag").parameters
    assert sorted(params) == ["dob", "fsf_controller", "gait_trajectory", "plant_sim", "recorder"], sorted(params)
    assert params["plant_sim"]["n_steps"] == 90 and params["gait_trajectory"]["trajectory"] == "osl_frequency_response"


def test_model_mismatch_refused_and_plant_failure_reported(tmp_path: Path, ros_domain: int) -> None:
    """A11: a model or trajectory of another plant than the experiment's is refused with the reason; a plant
    that exits non-zero in a run has its status and error line on sea_run's stderr (was: only "run failed")."""
    r = _write_params(tmp_path / "w1", "sea_run.model=rfsea_linkage")
    assert r.returncode == 2 and "sea_run.model = 'rfsea_linkage' does not match sea_run.experiment" in r.stderr, r.stderr
    r = _write_params(tmp_path / "w2", "sea_run.trajectory=rfsea_mass_estimation")
    assert r.returncode == 2 and "is a rfsea_linkage schedule: expected one for sea_run.experiment" in r.stderr, r.stderr
    # a plant that waits for a node no one starts: status 3 after its lockstep.start_timeout_s, the reason on the terminal
    r = _run(["sea_control.bringup", SCENARIO, "--out", str(tmp_path / "run"), "--set", "sea_run.duration_s=0.2",
              "--set", "sea_run.timeout_s=30", "--set", "plant_sim.lockstep.expect_nodes=[ghost]",
              "--set", "plant_sim.lockstep.start_timeout_s=1.0"], timeout=120)
    assert r.returncode == 3, r.stderr
    assert "sea_run: plant_sim exited with status 3: [plant_sim]: lockstep start timeout: 1.0 s unchanged before sample " \
           "0: waiting for node ghost not running" in r.stderr, r.stderr


def test_n_steps_is_bounded_and_blamed(tmp_path: Path) -> None:
    """A12: an n_steps whose stamps would overflow int64 (or longer than 1e6 s) is refused as plant_sim.n_steps,
    not later as the recorder's derived drain.final_stamp_ns."""
    r = _write_params(tmp_path / "w1", "plant_sim.n_steps=4611686018427387904")
    assert r.returncode == 2 and "plant_sim.n_steps = 4611686018427387904 is out of range" in r.stderr, r.stderr
    r = _write_params(tmp_path / "w2", "plant_sim.n_steps=1000000000")
    assert r.returncode == 2 and "plant_sim: n_steps = 1000000000 samples is 2.22222e+06 s" in r.stderr, r.stderr
    assert "drain.final_stamp_ns" not in r.stderr
