"""Bad input at the command-line entry points: one line saying what, where and what was expected.

One test per defect of the error-handling review (review_s18_c, items A1, A2, A3, A4, A8, B9, and
a ``sea_experiment NAME | head`` that closed the pipe early): each ran into a Python traceback,
or (B9) a 100 kB error line. Each runs the real entry point (``python -m ...`` in the repository,
or ``main(argv)`` where a failure has to be injected) and checks the exit status, that no
traceback is printed and the key words of the reason.
"""
from __future__ import annotations

import errno
import json
import subprocess
from pathlib import Path
from typing import List

import pytest

from conftest import PY, REPO

#: An integer beyond the largest float (1.8e308): ``float()`` raised OverflowError.
HUGE_INT = "1" + "0" * 400


def _run(module: str, args: List[str], timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", module, *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


def _refused(p: subprocess.CompletedProcess, *words: str, status: int = 2) -> None:
    """``p`` exited with ``status`` and one error line holding ``words``, no traceback."""
    assert "Traceback" not in p.stderr, p.stderr[-2000:]
    assert p.returncode == status, (p.returncode, p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0], p.stderr[-2000:]
    for w in words:
        assert w in lines[0], (w, lines[0][:2000])


# A1: a -p value that is not valid YAML was PyYAML's ParserError (rc 1), even with --help
@pytest.mark.parametrize("module,args", [
    ("sea_control.nodes.dob", ["--ros-args", "-p", "f_q_hz:=[1,2"]),
    ("sea_control.nodes.dob", ["--help", "--ros-args", "-p", "f_q_hz:=[1,2"]),
    ("sea_control.nodes.recorder", ["--ros-args", "-p", "output:=[1,2"]),
], ids=["dob", "dob-help", "recorder"])
def test_malformed_yaml_in_p_is_one_line(ros_domain: int, module: str, args: List[str]) -> None:
    p = _run(module, args)
    _refused(p, "-p '", ":=[1,2'", "is not valid YAML", "expected ',' or ']'", "expected name:=<YAML value>")


# A2: an integer too large for a float was an OverflowError traceback in ParamSpec.coerce
def test_int_too_large_for_float_is_out_of_range(tmp_path: Path) -> None:
    p = _run("sea_control.experiments.cli", ["osl_frequency_response", "--set", f"dob.f_q_hz={HUGE_INT}",
                                             "--out", str(tmp_path / "out")])
    _refused(p, "dob.f_q_hz = 1000", "is out of range: expected", "f_q_hz <=", "Hz")
    assert not (tmp_path / "out").exists()


def test_int_too_large_for_float_in_p_is_out_of_range(ros_domain: int) -> None:
    p = _run("sea_control.nodes.dob", ["--ros-args", "-p", f"f_q_hz:={HUGE_INT}"])
    _refused(p, "-p: dob.f_q_hz = 1000", "is out of range: expected")


# A3: an --out component longer than NAME_MAX was OSError 'File name too long' from Path.exists()
def test_out_name_too_long_is_one_line(tmp_path: Path) -> None:
    p = _run("sea_control.experiments.cli", ["rfsea_force_step", "--out", str(tmp_path / ("a" * 300))])
    _refused(p, "--out ", "cannot be used: File name too long")


# A4: DIR/summary.json a directory was IsADirectoryError after the run; now refused before it
def test_summary_path_a_directory_is_refused_before_the_run(tmp_path: Path) -> None:
    (tmp_path / "summary.json").mkdir()
    p = _run("sea_control.experiments.cli", ["rfsea_force_step", "--out", str(tmp_path)])
    _refused(p, f"--out {tmp_path}", "summary.json is a directory: expected a file name")
    assert p.stdout == ""


def test_summary_write_failure_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture):
    """The write itself failing (a full disk, injected): one line, status 2, no traceback."""
    from sea_control.experiments import cli

    def full(self: Path, *a: object, **k: object) -> int:
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full)
    assert cli.main(["rfsea_force_step", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "cannot write the summary" in err and "No space left on device" in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("module,args", [
    ("sea_control.experiments.osl_calibrate", ["--d", "2", "--maxiter", "1"]),
    ("sea_sim.osl_hysteresis_fit", ["bound"]),
], ids=["osl_calibrate", "osl_hysteresis_fit"])
def test_fit_out_a_directory_is_refused_before_the_fit(tmp_path: Path, module: str, args: List[str]) -> None:
    p = _run(module, [*args, "--out", str(tmp_path)])
    _refused(p, f"--out {tmp_path}: is a directory: expected a file name")
    assert p.stdout == "", "the fit ran before --out was checked"


def test_fit_write_failure_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """The final write of both fit tools failing (injected): one line, status 2, the result printed."""
    from sea_control.experiments import osl_calibrate
    from sea_sim import osl_hysteresis_fit

    def full(self: Path, *a: object, **k: object) -> int:
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full)
    monkeypatch.setattr(osl_calibrate, "fit_latency", lambda d, **kw: {"d": d, "cost": 1.0})
    monkeypatch.setattr(osl_calibrate, "fit_report", lambda best: [f"d = {best['d']}"])
    for main, argv in ((osl_calibrate.main, ["--d", "2"]), (osl_hysteresis_fit.main, ["bound"])):
        assert main([*argv, "--out", str(tmp_path / "r.json")]) == 2
        cap = capsys.readouterr()
        assert cap.out.strip() and "cannot write --out" in cap.err and "No space left on device" in cap.err, cap.err
        assert len(cap.err.splitlines()) == 1, cap.err


# sea_experiment NAME | head: the reader closed the pipe early; it was a BrokenPipeError traceback
def test_closed_stdout_pipe_exits_quietly(tmp_path: Path) -> None:
    out = tmp_path / "out"
    p = subprocess.Popen([PY, "-m", "sea_control.experiments.cli", "rfsea_force_step", "--out", str(out)], cwd=REPO,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.close()   # before the table is printed: every write to stdout is EPIPE
    err = p.stderr.read()
    p.wait(timeout=60)
    p.stderr.close()
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert p.returncode == 0, err
    assert json.loads((out / "summary.json").read_text())["experiment"] == "rfsea_force_step"


# A8: an empty sweep grid ran nothing, wrote its summary, then format_table raised IndexError
@pytest.mark.parametrize("setting,words", [
    ("experiment.zetas=[]", "zetas is empty: expected at least one damping ratio"),
    ("experiment.f_q_grid_hz=[]", "f_q_grid_hz is empty: expected at least one DOB cutoff"),
])
def test_empty_walking_limit_grid_is_refused(tmp_path: Path, setting: str, words: str) -> None:
    p = _run("sea_control.experiments.cli", ["osl_dob_walking_limit", "--set", setting, "--out", str(tmp_path / "o")])
    _refused(p, words)
    assert not (tmp_path / "o").exists()


# B9: a very long value was echoed in full (a 100 kB error line)
def test_long_value_is_cut_in_the_message(tmp_path: Path) -> None:
    p = _run("sea_control.experiments.cli", ["osl_frequency_response", "--set", "dob.f_q_hz=" + "x" * 100_000,
                                             "--out", str(tmp_path / "o")])
    _refused(p, "dob.f_q_hz = 'xxx", "...", "has the wrong type: expected a number")
    assert len(p.stderr) < 400, len(p.stderr)


def test_long_p_value_is_cut_in_the_message(ros_domain: int) -> None:
    p = _run("sea_control.nodes.dob", ["--ros-args", "-p", "model:=" + "x" * 100_000])
    _refused(p, "dob.model = 'xxx", "...", "is not allowed: expected one of")
    assert len(p.stderr) < 600, len(p.stderr)


# (found with A4) osl_calibrate --d 4 6: latency 6 was refused only after the whole fit at d = 4
def test_calibrate_unstable_latency_is_refused_before_any_fit(tmp_path: Path) -> None:
    p = _run("sea_control.experiments.osl_calibrate", ["--d", "4", "6", "--out", str(tmp_path / "c.json")], timeout=300)
    _refused(p, "sampled FSF loop unstable with latency_samples = 6")
    assert p.stdout == "", "a fit ran before the latencies were checked"


# B12, B13: an empty --out / --scenario meant the default, silently; an empty params file was "expected a mapping"
@pytest.mark.parametrize("opt", ["--out", "--scenario"])
def test_an_empty_path_is_refused(opt: str) -> None:
    p = _run("sea_control.experiments.cli", ["rfsea_force_step", opt, ""])
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert f"error: {opt} is empty: expected a path (or leave {opt} out for the default)" in p.stderr, p.stderr


def test_an_empty_params_file_is_said_to_be_empty(tmp_path: Path) -> None:
    f = tmp_path / "empty.yaml"
    f.write_text("# nothing here\n")
    p = _run("sea_control.experiments.cli", ["rfsea_force_step", "--scenario", str(f), "--out", str(tmp_path / "o")])
    _refused(p, f"params file {f} is empty: expected a mapping of node names")


# B10: YAML 1.1 read "--set dob.variant=no" as False; the reason said only "False has the wrong type"
def test_a_yaml_bool_for_a_string_says_to_quote_it(tmp_path: Path) -> None:
    p = _run("sea_control.experiments.cli", ["osl_frequency_response", "--set", "dob.variant=no", "--out", str(tmp_path)])
    _refused(p, "dob.variant = False has the wrong type: expected a string", "quote it, 'no'")
    p = _run("sea_control.experiments.cli", ["osl_frequency_response", "--set", "dob.variant='no'", "--out", str(tmp_path)])
    _refused(p, "dob.variant = 'no' is not allowed: expected one of paper")
