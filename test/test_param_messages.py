"""Parameter messages of the nodes: what, where and what was expected, in the project's words.

One group per defect of review_s19_b:

1. a ``/**`` name that no sea_control node declares (a typo) was ignored by every node, silently;
   now each node warns, naming the file and the closest declared name (not a failure), while
   another node's names and rclpy's own (``use_sim_time``) stay silent;
2. a renamed node (``-r __node:=my_dob``) said ``dob.f_q_hz`` for the value of ``/my_dob``; now the
   node is named as it runs, and the table it uses is said once;
3. ``use_sim_time`` of another type than bool was rclpy's exception text (``("Trying to set
   parameter 'use_sim_time' to '3' of type 'INTEGER', expecting type 'Type.BOOL'", ...)``); now one
   line saying where it came from and that a bool was expected, status 2;
4. a runtime change of a read-only recorder parameter got rclpy's "Trying to set a read-only
   parameter"; now the recorder's reason, worded as the other nodes word theirs.

Real rclpy nodes throughout: in-process (``make_node``, the recorder's ``make_node`` on a context of
its own domain) and the executables as subprocesses.
"""
from __future__ import annotations

import glob
import subprocess
from pathlib import Path
from typing import Any, Callable, Iterator, List, Tuple

import pytest

from conftest import PY, REPO


def _run(module: str, args: List[str], timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", module, *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


def _one_error_line(p: subprocess.CompletedProcess) -> str:
    """The single ``error:`` line of a node that refused to start (status 2, no traceback)."""
    assert "Traceback" not in p.stderr, p.stderr[-2000:]
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and ": error: " in lines[0], p.stderr[-2000:]
    return lines[0]


def _unwritable(tmp_path: Path) -> Path:
    """A bag path no one can create, root included (tests here may run as root, who can create /nonexistent):
    its parent is a regular file."""
    (tmp_path / "a_file").write_text("")
    return tmp_path / "a_file" / "bag"


def _params_file(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def recorder_node(ros_domain: int, tmp_path: Path) -> Iterator[Callable[..., Tuple[Any, Any]]]:
    """``recorder_node(*ros_args)``: the recorder's node as its ``main`` builds it (``make_node``), on a
    context initialised with those arguments; the bag goes to ``tmp_path/bag``. Closed afterwards."""
    import rclpy

    from sea_control.nodes import recorder

    made: List[Tuple[Any, Any]] = []

    def make(*ros_args: str) -> Tuple[Any, Any]:
        args = ["--ros-args", "-p", f"output:={tmp_path / 'bag'}", "-p", "model:=osl_testbed", *ros_args]
        rclpy.init(args=["recorder"] + args, domain_id=ros_domain)
        made.append(recorder.make_node(cli_args=args))
        return made[-1]

    try:
        yield make
    finally:
        for node, writer in made:
            writer.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


# ---- 1. a /** name no node declares ---------------------------------------------------------------

SHARED = ("/**:\n  ros__parameters:\n"
          "    v_suply: 48.0\n"          # a typo of plant_sim's v_supply: no node declares it
          "    v_supply: 48.0\n"         # plant_sim's: for the plant, silent elsewhere
          "    f_q_hz: 100.0\n"          # the dob's own
          "    use_sim_time: false\n"    # rclpy's own
          "    nominal.K_s: 191.0\n")    # the OSL nodes' nominal model


def _warnings_about(err: str, path: Path) -> List[str]:
    return [ln for ln in err.splitlines() if f"params file {path}: /** sets " in ln]


def test_a_shared_name_no_node_declares_is_warned_by_each_node(make_node: Callable[..., Any], tmp_path: Path,
                                                                capfd: pytest.CaptureFixture) -> None:
    """Each node (dob, fsf_controller) warns about ``v_suply`` once, with the file and the name of another
    node's table that is closest; the names some node declares and use_sim_time are not mentioned; the
    node starts and takes its own /** value."""
    from sea_control.nodes.dob import DOBNode
    from sea_control.nodes.fsf_controller import FSFNode

    shared = _params_file(tmp_path, "shared.yaml", SHARED)
    capfd.readouterr()
    dob = make_node(DOBNode, "--params-file", str(shared))
    make_node(FSFNode, "--params-file", str(shared))
    warned = _warnings_about(capfd.readouterr().err, shared)
    expected = (f"params file {shared}: /** sets v_suply, which no sea_control node declares (did you mean "
                "'v_supply'?): ignored (a /** value applies to each node that declares the name; see NODE --help)")
    assert len(warned) == 2 and all(expected in w for w in warned), warned
    assert dob.values["f_q_hz"] == 100.0


def test_the_recorder_warns_about_a_shared_name_no_node_declares(recorder_node: Callable[..., Tuple[Any, Any]],
                                                                 tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    """The recorder, which declares none of the shared names, still names only the typo."""
    shared = _params_file(tmp_path, "shared.yaml", SHARED)
    capfd.readouterr()
    recorder_node("--params-file", str(shared))
    warned = _warnings_about(capfd.readouterr().err, shared)
    assert len(warned) == 1 and "/** sets v_suply, which no sea_control node declares" in warned[0], warned


def test_shipped_params_files_hold_no_shared_name_unknown_to_every_node() -> None:
    """No params file of config/ makes a node warn: every /** name of theirs is some node's (any model)."""
    from sea_control.nodes.known_params import all_node_param_names, unknown_shared

    assert {"v_supply", "f_q_hz", "nominal.K_s", "geometry.l1", "output", "lockstep.expect_nodes"} <= all_node_param_names()
    files = sorted(glob.glob(str(REPO / "config" / "*.yaml")))
    assert files
    assert [u for f in files for u in unknown_shared(["x", "--ros-args", "--params-file", f], ())] == []


def test_the_written_out_names_are_those_of_the_tables() -> None:
    """node_param_names.NAMES (read at every start instead of building every table) is up to date."""
    from sea_control.nodes import known_params
    from sea_control.nodes.node_param_names import NAMES

    assert NAMES == known_params.all_node_param_names(), (
        f"sea_control/nodes/node_param_names.py is out of date (missing {sorted(known_params.all_node_param_names() - NAMES)}, "
        f"stale {sorted(NAMES - known_params.all_node_param_names())}): run python -m sea_control.nodes.known_params")
    assert (Path(known_params.__file__).with_name("node_param_names.py").read_text() == known_params.names_module())


# ---- 2. a renamed node ----------------------------------------------------------------------------

RANGE = "is out of range: expected 0.1 <= f_q_hz <= 220 Hz"
NOTE = "(node /my_dob uses the dob parameter table)"


def test_a_renamed_node_names_itself_as_it_runs_at_start(make_node: Callable[..., Any], tmp_path: Path) -> None:
    """The params file's ``my_dob`` section, ``-p`` and an unknown name: ``/my_dob.<name>``, never ``dob.<name>``,
    and the table said once at the end. Under its own name the message is as before (no note)."""
    from sea_control.nodes.base import StartupError
    from sea_control.nodes.dob import DOBNode

    renamed = _params_file(tmp_path, "my_dob.yaml", "my_dob:\n  ros__parameters:\n    f_q_hz: 5000.0\n")
    with pytest.raises(StartupError) as e:
        make_node(DOBNode, "--params-file", str(renamed), "-r", "__node:=my_dob")
    assert str(e.value) == f"params file: /my_dob.f_q_hz = 5000.0 {RANGE} {NOTE}"
    with pytest.raises(StartupError) as e:
        make_node(DOBNode, "-r", "__node:=my_dob", "-p", "f_q_hz:=5000.0")
    assert str(e.value) == f"-p: /my_dob.f_q_hz = 5000.0 {RANGE} {NOTE}"
    typo = _params_file(tmp_path, "typo.yaml", "my_dob:\n  ros__parameters:\n    f_q_hzz: 50.0\n")
    with pytest.raises(StartupError) as e:
        make_node(DOBNode, "--params-file", str(typo), "-r", "__node:=my_dob")
    msg = str(e.value)
    assert msg.startswith("params file: /my_dob.f_q_hzz is not a parameter of /my_dob: expected one of "), msg
    assert msg.endswith(NOTE) and msg.count("parameter table") == 1 and " dob." not in msg, msg
    with pytest.raises(StartupError) as e:
        make_node(DOBNode, "-p", "f_q_hz:=5000.0")
    assert str(e.value) == f"-p: dob.f_q_hz = 5000.0 {RANGE}"


def test_a_renamed_node_names_itself_as_it_runs_at_run_time(make_node: Callable[..., Any]) -> None:
    """A refused runtime change of ``/my_dob``: out of range, read-only, unknown name."""
    from rclpy.parameter import Parameter

    from sea_control.nodes.dob import DOBNode

    node = make_node(DOBNode, "-r", "__node:=my_dob")
    assert node.get_fully_qualified_name() == "/my_dob" and node.label == "/my_dob"
    r = node.set_parameters([Parameter("f_q_hz", value=5000.0)])[0]
    assert not r.successful and r.reason == f"/my_dob.f_q_hz = 5000.0 {RANGE} {NOTE}", r.reason
    r = node.set_parameters([Parameter("model", value="rfsea_linkage")])[0]
    assert r.reason == f"/my_dob.model is read-only: set it in the params file before start {NOTE}", r.reason
    r = node.set_parameters([Parameter("f_q_hzz", value=5.0)])[0]
    assert r.reason == f"/my_dob.f_q_hzz is not a parameter of /my_dob (did you mean 'f_q_hz'?): see dob --help {NOTE}", r.reason
    assert node.faults.counts["rejected_parameter"] == 3
    assert node.set_parameters([Parameter("f_q_hz", value=100.0)])[0].successful


def test_a_renamed_executable_says_one_line(ros_domain: int) -> None:
    """``dob --ros-args -r __node:=my_dob -p f_q_hz:=5000.0``: the program's name, then the node as it runs."""
    line = _one_error_line(_run("sea_control.nodes.dob", ["--ros-args", "-r", "__node:=my_dob", "-p", "f_q_hz:=5000.0"]))
    assert line == f"dob: error: -p: /my_dob.f_q_hz = 5000.0 {RANGE} {NOTE}", line


# ---- 3. use_sim_time of another type --------------------------------------------------------------

@pytest.mark.parametrize("module,args,expected", [
    ("sea_control.nodes.dob", ["-p", "use_sim_time:=3"],
     "dob: error: -p: dob.use_sim_time = 3 has the wrong type: expected a bool (true or false), got an integer"),
    ("sea_control.nodes.fsf_controller", ["-p", "use_sim_time:=fast"],
     "fsf_controller: error: -p: fsf_controller.use_sim_time = 'fast' has the wrong type: expected a bool (true or false), "
     "got a string"),
    ("sea_control.nodes.recorder", ["-p", "use_sim_time:=3", "-p", "output:={unwritable}"],
     "recorder: error: -p: recorder.use_sim_time = 3 has the wrong type: expected a bool (true or false), got an integer"),
], ids=["dob-int", "fsf-string", "recorder"])
def test_use_sim_time_of_another_type_is_one_line(ros_domain: int, tmp_path: Path, module: str, args: List[str],
                                                  expected: str) -> None:
    args = [a.format(unwritable=_unwritable(tmp_path)) for a in args]
    assert _one_error_line(_run(module, ["--ros-args", *args])) == expected


def test_rclpys_own_parameters_pass_the_recorders_start_check(ros_domain: int, tmp_path: Path) -> None:
    """``-p start_type_description_service:=false`` (rclpy's own, taken by every node) passes the recorder's
    start-up check as it passes the other nodes' (was "not a parameter of recorder"); the start then fails
    only where it should, on the unwritable output."""
    line = _one_error_line(_run("sea_control.nodes.recorder", ["--ros-args", "-p", "start_type_description_service:=false",
                                                              "-p", f"output:={_unwritable(tmp_path)}"]))
    assert line.startswith(f"recorder: error: cannot create the bag: {tmp_path}"), line


def test_use_sim_time_in_a_params_file_and_renamed(ros_domain: int, tmp_path: Path) -> None:
    """From the node's section of a params file, under another name: where, and the node as it runs."""
    f = _params_file(tmp_path, "p.yaml", "my_dob:\n  ros__parameters:\n    use_sim_time: 'true'\n")
    line = _one_error_line(_run("sea_control.nodes.dob", ["--ros-args", "--params-file", str(f), "-r", "__node:=my_dob"]))
    assert line == ("dob: error: params file: /my_dob.use_sim_time = 'true' has the wrong type: expected a bool "
                    f"(true or false), got a string {NOTE}"), line


def test_use_sim_time_of_another_type_at_run_time(make_node: Callable[..., Any]) -> None:
    """A runtime change gets the same words (rclpy: "Wrong parameter type, expected 'Type.BOOL'...")."""
    from rclpy.parameter import Parameter

    from sea_control.nodes.dob import DOBNode

    node = make_node(DOBNode)
    r = node.set_parameters([Parameter("use_sim_time", value=3)])[0]
    assert not r.successful
    assert r.reason == "dob.use_sim_time = 3 has the wrong type: expected a bool (true or false), got an integer", r.reason
    assert node.set_parameters([Parameter("use_sim_time", value=True)])[0].successful


# ---- 4. the recorder's read-only parameters at run time -------------------------------------------

def test_the_recorder_refuses_a_read_only_change_with_its_reason(recorder_node: Callable[..., Tuple[Any, Any]]) -> None:
    """Each recorder parameter is read-only: the answer names it, says so and what to do instead, as
    the other nodes' answers do (``<node>.<name> is read-only: <why>; set it ...``); an unknown name
    and a wrong type get the nodes' words too. Nothing changes."""
    from rclpy.parameter import Parameter

    node, writer = recorder_node()
    r = node.set_parameters([Parameter("output", value="elsewhere")])[0]
    assert not r.successful
    assert r.reason == ("recorder.output is read-only: the recorder sets up its bag and subscriptions from it at start; "
                        "set it in the params file or with -p output:=... and restart the recorder"), r.reason
    assert node.get_parameter("output").value != "elsewhere"
    r = node.set_parameters_atomically([Parameter("queue_depth", value=5)])
    assert r.reason.startswith("recorder.queue_depth is read-only: "), r.reason
    r = node.set_parameters([Parameter("outptu", value="x")])[0]
    assert r.reason == "recorder.outptu is not a parameter of recorder (did you mean 'output'?): see recorder --help", r.reason
    r = node.set_parameters([Parameter("use_sim_time", value="yes")])[0]
    assert r.reason == ("recorder.use_sim_time = 'yes' has the wrong type: expected a bool (true or false), got a string"), r.reason


def test_a_renamed_recorder_names_itself_as_it_runs(recorder_node: Callable[..., Tuple[Any, Any]]) -> None:
    from rclpy.parameter import Parameter

    node, _writer = recorder_node("-r", "__node:=rec2")
    r = node.set_parameters([Parameter("compression", value="lz4")])[0]
    assert r.reason.startswith("/rec2.compression is read-only: ") and r.reason.endswith(
        "(node /rec2 uses the recorder parameter table)"), r.reason
