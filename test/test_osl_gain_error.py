"""Issue 2, 7.4 (session 11): a voltage-to-torque gain error of the FSF's own size.

The f/99 argument (docs/readme/osl_transmission.md) says that only a disturbance of the FSF's own
size can give the paper's 28 % DOB-off error at 0.5 Hz with plausible friction. A gain error is
one: if the driver's volt is not Table II's volt (phase against line-to-line resistance, the
sqrt(3/2) between phase and q-axis constants), the true K_t / R is g times the nominal one and the
FSF's stiffness at the motor node is g times the designed one. ``mismatch.R`` = 1.5 (g = 0.4)
stands for it here: the 0.5 Hz cell then needs F_c = 1.71 N m instead of 4.15 N m.

These tests hold the negative result on the calibration's run (d = 4): the gain error trades for
friction at 0.5 Hz, but the DOB-off high band stays more than 10 points below the paper's, and the
paper's own DOB (10 Hz, zeta 0.7), which ran on the hardware, is then predicted unstable and
measures about twice the paper's DOB-on magnitude error over [0.5, 5] Hz (the median of three
seeds; one run is chaotic there). The last test does the same for the torque constant the
opensourceleg library uses for the ActPack (K_t 20 % below Table II's).
"""
from __future__ import annotations

import statistics
from typing import Any, Dict, Tuple

import pytest

from sea_control.experiments import osl_calibrate as oc
from sea_control.experiments import osl_frequency_response as fr

#: Coulomb friction [N m, motor frame] that brings the 0.5 Hz cell to 28 % at mismatch.R = 1.5
#: (bisection, session 11; breakaway 1.12 F_c as in the calibration).
F_C_AT_G_04 = 1.71


def _configs(mismatch: Dict[str, float], F_c: float) -> Dict[str, Dict[str, Dict[str, Any]]]:
    """The calibration's configurations (d = 4) with the given mismatch and friction (breakaway 1.12 F_c)."""
    return fr.configurations(oc.base_params(4, {**mismatch, "friction.coulomb_nm": F_c, "friction.stiction_nm": 1.12 * F_c}))


def _run(mismatch: Dict[str, float], F_c: float, loops: Tuple[str, ...] = ("dob_off", "dob_paper")
         ) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """The calibration's run (d = 4, seed 0) of ``loops`` with the given mismatch and friction, and
    the paper DOB's linear limits."""
    cfgs = _configs(mismatch, F_c)
    runs = {w: fr.frequency_response(cfgs[w], seed=0, check=False) for w in loops}
    return runs, fr.stability_limits(cfgs)["paper"]


@pytest.fixture(scope="module")
def gain_error() -> Tuple[Dict[str, Any], Dict[str, Any]]:
    return _run({"mismatch.R": 1.5}, F_C_AT_G_04)


def test_a_gain_error_lowers_the_friction_the_low_band_needs(gain_error: Tuple[Dict[str, Any], Dict[str, Any]]) -> None:
    """Same friction, nominal gain (the default 4 % R mismatch): 0.5 Hz magnitude 10.8 %, well below
    the paper's 28.0; with g = 0.4: 28.0 %.

    The second check is a calibration-drift guard, not evidence: F_C_AT_G_04 was bisected to bring
    exactly this cell to 28 %. The content is the first: the same friction without the gain error
    leaves the cell far below the paper's."""
    nominal, _ = _run({"mismatch.R": 0.04}, F_C_AT_G_04, ("dob_off",))
    paper = fr.PAPER["dob_off"]["0.5"]["magnitude_rmspe_pct"]
    m_nominal = nominal["dob_off"]["0.5"]["magnitude_rmspe_pct"]
    m_error = gain_error[0]["dob_off"]["0.5"]["magnitude_rmspe_pct"]
    assert m_nominal < paper - 5.0, (m_nominal, paper)
    assert abs(m_error - paper) < 2.0, (m_error, paper)


#: Seeds whose median carries the paper DOB's [0.5, 5] Hz cell under the gain error (see below);
#: the first is the fixture's (``_run``: seed 0).
SEEDS = (0, 1, 2)


def test_a_gain_error_does_not_reach_the_high_band_and_breaks_the_papers_dob(
        gain_error: Tuple[Dict[str, Any], Dict[str, Any]]) -> None:
    """Measured: high band 33.2 % (paper 46.2); the paper's DOB limit at zeta 0.7 8.60 Hz (it ran at
    10 Hz; the calibrated testbed: 10.34 Hz), so its 10 Hz loop has a closed-loop pole of magnitude
    1.0107 (calibrated testbed 0.9969): both deterministic, from the linear loop (dob_stability).

    The paper's DOB over [0.5, 5] Hz (paper 11.8 %; the calibrated testbed on this run, seeds 0-2:
    12.1-12.4 %) is not asserted on one run: 10 Hz lies beyond the predicted limit, only the friction and the supply bound
    the loop, and the cell is chaotic. Measured for seeds 0 / 1 / 2 (session 17): 34.4 / 24.3 / 28.6 %
    at F_c = 1.71 N m, 20.3 / 27.1 / 32.4 at 1.7087, 28.6 / 17.9 / 27.8 at 1.72, 30.9 / 31.0 / 28.2
    at 1.70; the single-run check "> 2 x 11.8" failed in 2 of these 12. Their medians over the three
    seeds are 27.1-30.9 %, about twice the paper's: asserted, the median of seeds 0-2 above 1.5 x 11.8
    (17.7 %), which no single run went below (two extra runs, about 3 s).
    """
    runs, limits = gain_error
    off, paper_dob = runs["dob_off"], runs["dob_paper"]
    assert not off.get("diverged") and not paper_dob.get("diverged")
    P = fr.PAPER
    assert off["0.5-50"]["magnitude_rmspe_pct"] < P["dob_off"]["0.5-50"]["magnitude_rmspe_pct"] - 10.0
    assert limits["0.7"] < 10.0, limits
    assert paper_dob["spectral_radius"] > 1.0, paper_dob["spectral_radius"]        # 10 Hz predicted unstable
    cfg = _configs({"mismatch.R": 1.5}, F_C_AT_G_04)["dob_paper"]
    cells = [paper_dob["0.5-5"]["magnitude_rmspe_pct"]] + [
        fr.frequency_response(cfg, seed=s, check=False)["0.5-5"]["magnitude_rmspe_pct"] for s in SEEDS[1:]]
    assert statistics.median(cells) > 1.5 * P["dob_paper"]["0.5-5"]["magnitude_rmspe_pct"], cells


def test_the_opensourceleg_torque_constant_would_make_the_papers_dob_unstable() -> None:
    """The opensourceleg library takes 0.1133 N m/A for the ActPack (Table II: 0.14; the ratio is
    sqrt(3/2) within 1 %). With the true K_t 20 % below Table II's and friction refitted to 3.32 N m,
    the DOB-off cells fit as well as the calibration (cost 0.380 against 0.396), but the paper's
    DOB limit at zeta 0.7 falls to 7.2 Hz: its 10 Hz, which ran on the hardware, would be unstable."""
    runs, limits = _run({"mismatch.K_t": -0.2}, 3.32, ("dob_off",))
    off = runs["dob_off"]
    assert not off.get("diverged")
    assert oc.cell_cost(off) < 0.45, oc.cell_cost(off)
    assert limits["0.7"] < 8.0, limits
