"""Issue 2, 7.4: the joint fit of friction, inertia error, dead band and environment motor (``tools/osl_joint_fit.py``).

The fit itself takes about half an hour (``PYTHONPATH=. .venv/bin/python tools/osl_joint_fit.py``);
its stored result is ``docs/readme/data/osl_joint_fit_session8.json``. These tests hold what the
README concludes from it, on the fit's own reduced experiment (about 10 s in all):
- the search stays inside the plausible bounds it claims;
- the best plausible combination leaves the 0.5 Hz cell at a third of the paper's 28 %, and its
  cost is far above the friction-only calibration's;
- a minimal fit (one population, no iterations) runs end to end.
"""
from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("osl_joint_fit", REPO / "tools" / "osl_joint_fit.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("osl_joint_fit", mod)
    spec.loader.exec_module(mod)
    return mod


jf = _tool()
STORED = json.loads((REPO / "docs/readme/data/osl_joint_fit_session8.json").read_text())


@pytest.mark.parametrize("case", ["plausible", "unbounded"])
def test_decode_stays_inside_the_bounds(case: str) -> None:
    b = jf.BOUNDS[case]
    bounds = jf.search_bounds(case, "both")
    rng = np.random.default_rng(0)
    for _ in range(200):
        z = [rng.uniform(lo, hi) for lo, hi in bounds]
        p = jf.decode(z, case)
        assert 1e-3 * 0.999 <= p["friction.coulomb_nm"] <= b["F_c"] * 1.001
        assert p["friction.coulomb_nm"] <= p["friction.stiction_nm"] <= max(b["F_s"], p["friction.coulomb_nm"]) * 1.001
        assert p["friction.viscous_nms"] <= b["b_g"] * 1.001
        assert b["J"][0] - 1e-3 <= p["mismatch.J"] <= b["J"][1] + 1e-3
        assert 0.0 <= p["driver.deadband_v"] <= b["V_db"]
        if p["env.mode"] == "motor":
            assert b["f_env"][0] * 0.999 <= p["env.bandwidth_hz"] <= b["f_env"][1] * 1.001
        else:
            assert "env.bandwidth_hz" not in p


def test_the_best_plausible_combination_misses_the_papers_low_band() -> None:
    """The stored fit's best plausible point (d = 4) re-evaluated: 0.5 Hz magnitude about 9 %
    (paper 28.0 %), cost above the calibration's by more than 1."""
    rows = {(r["case"], r["d"]): r for r in STORED["rows"]}
    best = rows[("plausible", 4)]
    ev = jf.Evaluator(4)
    c, e = ev(best["params"])
    off = e["dob_off"]
    assert not off.get("diverged")
    assert math.isclose(c, best["cost"], rel_tol=0.02), (c, best["cost"])
    assert off["0.5"]["magnitude_rmspe_pct"] < 0.5 * jf.fr.PAPER["dob_off"]["0.5"]["magnitude_rmspe_pct"]
    assert off["0.5-50"]["magnitude_rmspe_pct"] < jf.fr.PAPER["dob_off"]["0.5-50"]["magnitude_rmspe_pct"] - 10.0
    c_cal, _ = ev({})                                   # the calibrated default testbed
    assert c > c_cal + 1.0, (c, c_cal)


def test_a_minimal_fit_runs_end_to_end_inside_the_bounds() -> None:
    """fit_case with the smallest budget (one DE population, no iterations, 2 Nelder-Mead steps):
    it returns a summarised point inside the plausible bounds, with its cells and validation."""
    r = jf.fit_case("plausible", 4, "ideal", popsize=1, maxiter=0, nm_maxfev=2)
    p, b = r["params"], jf.BOUNDS["plausible"]
    assert p["env.mode"] == "ideal" and p["friction.coulomb_nm"] <= b["F_c"] * 1.001
    assert p["driver.deadband_v"] <= b["V_db"] and b["J"][0] - 1e-3 <= p["mismatch.J"] <= b["J"][1] + 1e-3
    assert math.isfinite(r["cost"]) and r["cost"] >= r["cells_cost"] > 0.0
    assert set(r["cells"]) == set(jf.fr.BANDS) and "0.5-50" in r["dob_paper"]
    assert r["n_evaluations"] >= 7 and r["failures"] == 0
