"""Time-domain stability limit of the paper's DOB (21) on the calibrated testbed (osl_dob_walking_limit).

The full sweep (docs/readme/osl_dob_walking_limit.md, seed 0, 18 cutoffs) gives:
walking 11 Hz at zeta 0.7 (first unstable 12), 20 Hz at zeta 1.5 (first unstable
25); frequency test 12 / 25 Hz; linear prediction 10.3 / 14.1 Hz (regression values
of dob_stability, checked here against the loop's spectral radius); paper 5 Hz at
zeta 1.5 in walking (not reproduced: a recorded negative result). These tests run a
few grid points on each side of the measured limits (fixed seed), so each assertion
can fail if the behaviour moves.
"""
from __future__ import annotations

import copy
from typing import Any, Dict, List

import pytest

from sea_control.experiments import osl_dob_walking_limit as L
from sea_control.experiments.cli import resolve_params
from sea_control.experiments.osl_loop import OSLLoop


def _params(**ex: Any) -> Dict[str, Dict[str, Any]]:
    base = {"tests": [], "ablations": [], "fr_ablations": [], "supply_scan_v": []}
    base.update(ex)
    return resolve_params(L.tables(), {}, {"experiment": base})


def _sweep(test: str, zetas: List[float], grid: List[float], plant: Dict[str, Any] = None, **ex: Any) -> Dict[str, Any]:
    return L.sweep(_params(zetas=zetas, f_q_grid_hz=grid, **ex), test, plant or {})


@pytest.fixture(scope="module")
def walking() -> Dict[str, Any]:
    return _sweep("walking", [0.7, 1.5], [5.0, 9.0, 14.0, 16.0, 30.0])


def _spectral_radius(zeta: float, f_q: float) -> float:
    """Largest closed-loop pole magnitude (OSLLoop.spectral_radius, i.e. dob_stability.spectral_radius) of
    the walking test's paper-DOB loop at (f_q, zeta), the configuration the sweep uses."""
    cfg = copy.deepcopy(L._configs(_params(), {})["dob_paper"])
    cfg["dob"].update(f_q_hz=float(f_q), zeta=float(zeta))
    return OSLLoop.build(cfg, check=False).spectral_radius()


def _row(s: Dict[str, Any], zeta: float, f: float) -> Dict[str, Any]:
    return next(r for r in s["by_zeta"][str(zeta)]["rows"] if r["f_q_hz"] == f)


def test_criterion_separates_stable_and_unstable(walking: Dict[str, Any]) -> None:
    base = walking["dob_off"]["osc_nm"]
    assert 1.0 < base < 1.8                                        # measured 1.35 N m
    ok, bad = _row(walking, 0.7, 5.0), _row(walking, 0.7, 14.0)
    assert not ok["unstable"] and ok["osc_nm"] < 1.5 * base        # measured 1.52 (1.13 x)
    assert bad["unstable"] and bad["osc_nm"] > 4.0 * base          # measured 8.27 (6.1 x), V^_d clamped
    print(f"\nwalking band RMS: DOB off {base:.2f}, zeta 0.7 5 Hz {ok['osc_nm']:.2f}, 14 Hz {bad['osc_nm']:.2f} N m")


def test_walking_limits_where_the_full_run_puts_them(walking: Dict[str, Any]) -> None:
    z07, z15 = walking["by_zeta"]["0.7"], walking["by_zeta"]["1.5"]
    # zeta 0.7: full run 11 Hz (first unstable 12); here 9 stable, 14 unstable
    assert z07["limit_hz"] == 9.0 and z07["first_unstable_hz"] == 14.0
    # zeta 1.5: full run 20 Hz (first unstable 25); here 16 stable, 30 unstable
    assert z15["limit_hz"] == 16.0 and z15["first_unstable_hz"] == 30.0
    # the paper's ~5 Hz at zeta 1.5 is NOT reproduced: the simulated limit is >= 3x it
    assert z15["limit_hz"] >= 3.0 * L.PAPER["limit_hz"]["walking"]["1.5"]
    # linear prediction of the same loop: regression values of dob_stability.max_stable_cutoff
    # (10.34 / 14.06 Hz, session 17; the README prints 10.3 / 14.1), and the core's closed-loop
    # spectral radius of this configuration puts the pole on the unit circle there
    for z, f_lin in (("0.7", 10.34), ("1.5", 14.06)):
        f = walking["by_zeta"][z]["linear_limit_hz"]
        assert f == pytest.approx(f_lin, abs=0.1), (z, f)
        assert _spectral_radius(float(z), f) < 1.0 <= _spectral_radius(float(z), f + 0.1), (z, f)
    # zeta 1.5 between its linear limit and 20 Hz: linearly unstable, but bounded by friction
    assert _row(walking, 1.5, 16.0)["spectral_radius"] > 1.0


def test_frequency_test_limits() -> None:
    s = _sweep("frequency", [0.7, 1.5], [10.0, 14.0, 30.0])
    z07, z15 = s["by_zeta"]["0.7"], s["by_zeta"]["1.5"]
    assert not _row(s, 0.7, 10.0)["unstable"] and _row(s, 0.7, 14.0)["unstable"]   # full run: 12 / 13 Hz
    assert _row(s, 0.7, 14.0)["osc_nm"] > 2.0 and _row(s, 0.7, 10.0)["osc_nm"] < 0.3  # 7.03 / 0.11 N m
    assert z07["limit_hz"] == 10.0
    assert z15["limit_hz"] == 14.0 and z15["first_unstable_hz"] == 30.0              # full run: 25 / 30 Hz


def test_mechanism_latency_friction_supply() -> None:
    # latency is the root: with the 1-sample minimum, zeta 0.7 at 14 Hz is stable (0.99 vs 8.27 N m)
    lat = _sweep("walking", [0.7], [14.0], {"latency_samples": 1})
    assert not lat["by_zeta"]["0.7"]["rows"][0]["unstable"]
    # dry friction holds zeta 1.5 stable past its linear limit: without it 16 Hz is unstable (4.71 / 0.80 N m)
    fr = _sweep("walking", [1.5], [16.0], {"enable.coulomb": False, "enable.stiction": False})
    assert fr["by_zeta"]["1.5"]["rows"][0]["unstable"]
    # supply headroom: at 42 V (the gait needs about 42 V of back-EMF) zeta 1.5 winds up from 11-12 Hz
    v42 = _sweep("walking", [1.5], [8.0, 12.0], {"v_supply": 42.0})
    rows = v42["by_zeta"]["1.5"]["rows"]
    assert not rows[0]["unstable"] and rows[1]["unstable"] and rows[1]["clamp_frac"] > 0.01


def test_windup_is_triggered_by_the_driver_clipping() -> None:
    # at 42 V zeta 0.7 / 6 Hz (linearly very stable, rho 0.967) winds up: V^_d at its bound 5.6 % of samples;
    # the same plant without the voltage limit stays stable and V^_d never reaches the bound
    on = _sweep("walking", [0.7], [6.0], {"v_supply": 42.0})["by_zeta"]["0.7"]["rows"][0]
    off = _sweep("walking", [0.7], [6.0], {"v_supply": 42.0, "enable.saturation": False})["by_zeta"]["0.7"]["rows"][0]
    assert on["spectral_radius"] < 0.98 and on["unstable"] and on["clamp_frac"] > 0.02
    assert not off["unstable"] and off["clamp_frac"] == 0.0


@pytest.mark.parametrize("sets, reason", [
    (["experiment.band_lo_hz=100", "experiment.band_hi_hz=50"],
     "experiment.band_lo_hz = 100 Hz, band_hi_hz = 50 Hz: expected band_lo_hz < band_hi_hz"),
    (["experiment.band_hi_hz=210"], "experiment.band_hi_hz = 210 Hz is above 0.45 of the sample rate (202.5 Hz"),
])
def test_a_band_that_cannot_be_filtered_is_refused_before_simulating(tmp_path, sets, reason) -> None:
    """lo >= hi was scipy's "Wn[0] must be less than Wn[1]" traceback after 54 s of simulation; hi above
    0.45 f_s was clipped silently. Refused up front, one line, no summary."""
    from conftest_osl import assert_refused_up_front

    assert_refused_up_front("osl_dob_walking_limit", sets, reason, tmp_path / "o", timeout=120)
