"""Issue 2, 2.8: the testbed's internal integration has converged at its default of 10 substeps.

Friction and stiction are nonlinear, so ``sea_sim.osl_testbed`` integrates them at
``substeps`` x 450 Hz (default 10, 4.5 kHz) while the controller sees held inputs and sampled
outputs. This test holds the convergence on the calibrated testbed (its 4 N m friction,
stiction, latency, quantisation, noise and mismatch all on), DOB off, where the friction acts
undiminished, and checks that the comparison can fail: a single substep (friction evaluated at the
controller's rate only) moves the same compliance by far more.

Measured (session 13), largest change of the identified compliance against 320 substeps at 0.5 /
5 / 10 Hz: 1 substep 0.31 / 0.10 / 0.86 %; 10 substeps 0.010 / 0.012 / 0.043 %; 160 substeps
0.001 / 0.000 / 0.000 %. Convergence is about first order (the stick-slip switching instants are
resolved to one substep). 0.05 % is below the 0.1-point resolution of the Table III results.
"""
from __future__ import annotations

from typing import Dict

import numpy as np
import pytest

from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params

#: 0.5, 5 and 10 Hz, one wavelet each: the low band, where friction dominates, and above it.
GRID = {"spacing": "linear", "f_lo_hz": 0.5, "f_hi_hz": 10.0, "step_hz": 5.0, "repetitions": 1,
        "pause_s": 1.0, "compare_predictor": False}


def compliance(substeps: int) -> Dict[float, complex]:
    """Identified theta_j / tau_s [rad/(N m)] per wavelet frequency, DOB off, seed 0."""
    params = resolve_params(fr.tables(), None, {"plant_sim": {"substeps": substeps}, "experiment": GRID})
    run = fr.frequency_response(fr.configurations(params)["dob_off"], seed=0, check=False)
    assert not run["diverged"]
    b = run["bode"]
    return {f: m * np.exp(1j * np.radians(p)) for f, m, p in zip(b["f_hz"], b["mag_ratio"], b["phase_err_deg"])}


@pytest.fixture(scope="module")
def runs() -> Dict[int, Dict[float, complex]]:
    return {n: compliance(n) for n in (1, 10, 160)}


def _rel_change(a: Dict[float, complex], b: Dict[float, complex]) -> float:
    assert sorted(a) == sorted(b) == [0.5, 5.0, 10.0]
    return max(abs(a[f] - b[f]) / abs(b[f]) for f in a)


def test_ten_substeps_have_converged(runs: Dict[int, Dict[float, complex]]) -> None:
    change = _rel_change(runs[10], runs[160])
    print(f"\n10 vs 160 substeps: largest relative change of the compliance {100 * change:.4f} %")
    assert change < 1e-3, change  # measured 4.3e-4 (10 Hz)


def test_one_substep_has_not(runs: Dict[int, Dict[float, complex]]) -> None:
    change = _rel_change(runs[1], runs[160])
    print(f"\n1 vs 160 substeps: largest relative change of the compliance {100 * change:.4f} %")
    assert change > 5 * _rel_change(runs[10], runs[160]) and change > 3e-3, change  # measured 8.6e-3
