"""``python -m sea_sim.osl_hysteresis_fit``: its messages name the options the user typed.

Session 19 (review s18_c, B15): a refused value named the internal parameter
(``plant_sim.transmission.slip_fraction = 5.0 is out of range: expected 0 <=
transmission.slip_fraction <= 1`` for ``--alpha 5``), ``scan --per-decade 0`` printed
the scan's header first, ``--maxiter 0`` and an option the mode ignores (``bound --K-g 5``)
ran silently, ``--out DIR/`` wrote a file named DIR, and the result lines named the stage
``K_g=3000 F_b=3 b=0`` and the plant ``"plant"`` / ``"d"`` / ``"limits"``. Each case fails
on the old code. In process (``main``), real computations, no mocks.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import List

import pytest

from sea_sim import osl_hysteresis_fit as hf


def _refused(argv: List[str], capsys: pytest.CaptureFixture) -> str:
    """The one stderr line of a refused command line (status 2, nothing on stdout)."""
    assert hf.main(argv) == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert cap.out == "", f"it ran (or printed) before refusing: {cap.out[:300]}"
    assert err.startswith("osl_hysteresis_fit: error: "), err
    return err[len("osl_hysteresis_fit: error: "):]


@pytest.mark.parametrize("argv, reason", [
    (["view", "--K-g", "-5"], "--K-g -5: plant_sim.transmission.stiffness_nm_rad = -5.0 is out of range: "
                              "expected 1 <= --K-g <= 1e+07 N m/rad"),
    (["view", "--F-b", "3", "600"], "--F-b 600: plant_sim.transmission.breakaway_nm = 600.0 is out of range: "
                                    "expected 0 <= --F-b <= 500 N m"),
    (["scan", "--alpha", "5"], "--alpha 5: plant_sim.transmission.slip_fraction = 5.0 is out of range: "
                               "expected 0 <= --alpha <= 1"),
    (["scan", "--backlash", "0.5"], "--backlash 0.5: plant_sim.transmission.backlash_rad = 0.5 is out of range: "
                                    "expected 0 <= --backlash <= 0.2 rad"),
    (["view", "--K-g", "nan"], "--K-g nan: plant_sim.transmission.stiffness_nm_rad = nan is not finite"),
    (["scan", "--per-decade", "0"], "--per-decade 0: experiment.per_decade = 0 is out of range: "
                                    "expected 1 <= --per-decade <= 50"),
    (["fit", "--per-decade", "51"], "--per-decade 51: experiment.per_decade = 51 is out of range"),
])
def test_a_refused_value_names_the_option_and_its_table_key(argv: List[str], reason: str,
                                                            capsys: pytest.CaptureFixture) -> None:
    """The option typed, its value, the params-table key it sets and the range in the option's name
    (it named ``transmission.<param>`` alone; ``scan --per-decade 0`` printed the scan header first)."""
    err = _refused(argv, capsys)
    assert err.startswith(reason), err


@pytest.mark.parametrize("argv, reason", [
    (["fit", "--maxiter", "0"], "--maxiter 0 is out of range: expected an integer >= 1"),
    (["fit", "--maxiter", "-3"], "--maxiter -3 is out of range: expected an integer >= 1"),
    (["bound", "--K-g", "5"], "--K-g has no effect in mode bound: expected it only with scan or view"),
    (["fit", "--alpha", "0.5"], "--alpha has no effect in mode fit: expected it only with scan or view"),
    (["view", "--per-decade", "2"], "--per-decade has no effect in mode view: expected it only with scan or fit"),
    (["scan", "--maxiter", "3"], "--maxiter has no effect in mode scan: expected it only with fit"),
])
def test_an_option_that_would_do_nothing_is_refused(argv: List[str], reason: str, capsys: pytest.CaptureFixture) -> None:
    """``--maxiter 0`` / ``-3`` ran a fit anyway, and an option the mode ignores ran the mode without it."""
    assert _refused(argv, capsys).startswith(reason)


def test_out_empty_or_a_directory_name_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """``--out ''`` said ``--out : is empty``; ``--out DIR/`` (a directory, by its slash) wrote a file DIR."""
    assert _refused(["bound", "--out", ""], capsys).startswith("--out is empty: expected a file name")
    d = f"{tmp_path / 'results'}/"
    assert _refused(["bound", "--out", d], capsys) == f"--out {d}: ends with '/', a directory: expected a file name"
    assert not (tmp_path / "results").exists()


def test_scan_rows_and_result_name_the_options_and_table_keys(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A scan row is labelled by the options that give it, and the --out JSON names the plant values
    by their params-table keys (was ``K_g=3000 F_b=3 b=0``, ``"plant"`` without its section and ``"d"``)."""
    out = tmp_path / "scan.json"
    assert hf.main(["scan", "--K-g", "3000", "--F-b", "3", "--per-decade", "1", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("cells: mag 0.5") and lines[0].endswith("(--alpha 1)"), lines[0]
    assert lines[1].startswith("stage off") and lines[2].startswith("--K-g 3000 --F-b 3 --backlash 0 cost="), lines
    rows = json.loads(out.read_text())
    assert [sorted(r) for r in rows] == [["cost", "dob_off", "plant_sim"]] * 2
    assert rows[0]["plant_sim"] == {"latency_samples": 4, **hf.PLAUSIBLE_MOTOR_FRICTION}
    assert rows[1]["plant_sim"]["transmission.stiffness_nm_rad"] == 3000.0
    assert rows[1]["plant_sim"]["transmission.breakaway_nm"] == 3.0 and rows[1]["plant_sim"]["transmission.slip_fraction"] == 1.0


def test_fit_summary_names_the_table_keys(capsys: pytest.CaptureFixture) -> None:
    """The fit's printed summary: ``plant_sim`` (params-table keys) and sea_experiment's
    ``dob_max_stable_cutoff_hz`` (was ``plant``, ``limits``), then the cells under their header."""
    assert hf.main(["fit", "--per-decade", "1", "--maxiter", "1"]) == 0
    out = capsys.readouterr().out
    head, cells_line = out.rsplit("}\n", 1)
    doc = json.loads(head + "}")
    assert list(doc) == ["plant_sim", "cost", "dob_max_stable_cutoff_hz", "n_evaluations"], list(doc)
    assert doc["plant_sim"]["enable.transmission_hysteresis"] is True and doc["plant_sim"]["latency_samples"] == 4
    assert set(doc["dob_max_stable_cutoff_hz"]["paper"]) == {"0.7", "1.5"}
    header, ours = cells_line.strip().splitlines()
    assert header == hf.CELLS_HEADER and ours.startswith("ours: ") and len(ours.split()) == 10, cells_line
