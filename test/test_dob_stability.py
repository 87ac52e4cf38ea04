"""Computed stability of the discrete OSL loop (plant, latency, DOB, FSF) against simulation."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_osl import linear_loop_run  # noqa: E402

from sea_control.core.dob import DOBFilter
from sea_control.core.dob_stability import dob_spectral_radius, max_stable_cutoff, spectral_radius
from sea_control.core.fsf import FSFController, fsf_table
from sea_control.core.osl_model import OSLParams
from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params, run_experiment
from sea_control.experiments.osl_loop import OSLLoop
from sea_control.params import ParamError

NOM = OSLParams()
TRUE = NOM.scaled(K_t=-0.03, R=0.04, J=0.05, b=0.05)


def _fsf(d, predictor):
    return FSFController(fsf_table().resolve({"latency_samples": d, "predictor.enable": predictor}))


def test_paper_dob_limit_one_sample_latency():
    """With one sample of latency the paper's DOB (21) is predicted stable far above 10 Hz (~52 Hz)."""
    lim = max_stable_cutoff(TRUE, NOM, 1, _fsf(1, False), 0.7, "paper")
    assert 45.0 < lim < 60.0


def test_limit_is_a_stability_boundary():
    d = 4
    fsf = _fsf(d, False)
    lim = max_stable_cutoff(TRUE, NOM, d, fsf, 0.7, "paper", tol_hz=0.02)
    assert dob_spectral_radius(TRUE, NOM, d, fsf, lim - 0.1, 0.7, "paper") < 1.0
    assert dob_spectral_radius(TRUE, NOM, d, fsf, lim + 0.1, 0.7, "paper") >= 1.0


@pytest.mark.parametrize("d,f_q,variant,predictor,stable", [
    (4, 6.0, "paper", False, True), (4, 14.0, "paper", False, False),
    (4, 40.0, "zpet", True, True), (2, 40.0, "paper", False, False),
    (1, 48.0, "paper", False, True), (1, 56.0, "paper", False, False),
])
def test_prediction_matches_simulation(d: int, f_q: float, variant: str, predictor: bool, stable: bool) -> None:
    """Each case's class is pinned, so a bug shared by the analysis and the simulation (both use DOBFilter)
    that moves a case across the boundary fails too. Measured rho: 0.977, 1.036, 0.850, 1.072; the d = 1
    cases straddle the 51.7 Hz limit of test_paper_dob_limit_one_sample_latency (a code measurement, not
    the paper's) and check it by simulation: 48 Hz rho 0.992, late/early peak 0.009; 56 Hz rho 1.009,
    1.6e4 V (54 Hz, rho 1.005, only reaches 126 V in 3 s: too close to use)."""
    rho, diverged, decay, peak = linear_loop_run(d, f_q, variant, predictor)
    print(f"d={d} f_q={f_q} {variant}: predicted rho={rho:.4f}, peak |V_cmd| {peak:.3g} V, decay {decay:.3g}")
    assert (rho < 1.0) == stable, rho
    if stable:
        assert not diverged and decay < 0.5
    else:
        assert diverged                        # > 100 V commanded (the driver has 48 V): the loop blew up


def test_unstable_setting_rejected_before_simulation(tmp_path):
    with pytest.raises(ParamError, match=r"predicted unstable.*largest closed-loop pole magnitude \d\.\d+ >= 1"):
        run_experiment("osl_frequency_response", {"dob": {"variant": "paper", "f_q_hz": 150.0, "q_dc": 1.0},
                                                  "fsf_controller": {"predictor.enable": False}})


def test_analysis_leaves_running_components_untouched():
    fsf = _fsf(3, True)
    fsf.predictor.push(1.25)
    dob = DOBFilter(NOM, 20.0, 0.7, "zpet", 3)
    dob.x[:] = 0.5
    spectral_radius(TRUE, 3, fsf, dob)
    assert list(fsf.predictor.buffer)[-1] == 1.25 and np.all(dob.x == 0.5)


def test_analysis_independent_of_the_running_state():
    """The predicted poles of a running loop (phi_j history in the predictor) equal those at rest."""
    params = resolve_params(fr.tables(), None, {"fsf_controller": {"predictor.enable": True}})
    loop = OSLLoop.build(fr.configurations(params)["dob_on"])     # designed for the plant's latency
    rho0 = loop.spectral_radius()
    loop.run(0.5, lambda t: 0.05 * np.sin(2 * np.pi * 3.0 * t))
    assert loop.spectral_radius() == pytest.approx(rho0, abs=1e-12)


def _snapshot(loop: OSLLoop) -> list:
    """The complete state of every component (plant, FSF with its predictor, DOB) as bytes."""
    import pickle

    return [pickle.dumps(c) for c in (loop.plant, loop.fsf, loop.dob)]


@pytest.mark.parametrize("predictor", [True, False])
def test_analysis_leaves_every_component_bit_identical(predictor: bool):
    """loop_matrix / spectral_radius / require_stable change no component's state (fresh and mid-run).

    The FSF predictor's phi_j history (_hist, _c23), its command buffer, the DOB
    state and the plant are all compared byte for byte (pickle), so a run that
    follows an analysis starts exactly where a freshly built loop would.
    """
    params = resolve_params(fr.tables(), None, {"fsf_controller": {"predictor.enable": predictor}})
    loop = OSLLoop.build({k: params[k] for k in ("plant_sim", "fsf_controller", "dob")}, check=False)
    s0 = _snapshot(loop)
    loop.spectral_radius()
    try:
        loop.require_stable()
    except ParamError:
        pass
    assert _snapshot(loop) == s0
    loop.run(0.3, lambda t: 0.05 * np.sin(2 * np.pi * 3.0 * t))
    s1 = _snapshot(loop)
    assert s1[1] != s0[1] if predictor else s1[0] != s0[0], "the snapshot sees a run's state change"
    loop.spectral_radius()
    assert _snapshot(loop) == s1
    if predictor:                                          # the snapshot sees one changed history value
        c2, c3 = loop.fsf.predictor._c23
        loop.fsf.predictor._c23 = (np.nextafter(c2, np.inf), c3)
        assert _snapshot(loop)[1] != s1[1]


def test_a_second_run_needs_a_reset():
    """OSLLoop.run went on from the previous run's end state while its time base restarted at 0 (a
    theta_j jump): a second run is refused until reset(), after which it is bit-identical to the first."""
    loop = OSLLoop.build(fr.configurations(resolve_params(fr.tables(), None, {}))["dob_on"])
    f = lambda t: 0.05 * np.sin(2 * np.pi * 3.0 * t)
    r1 = loop.run(0.2, f)
    with pytest.raises(RuntimeError, match="has run already: call reset"):
        loop.run(0.2, f)
    loop.reset()
    r2 = loop.run(0.2, f)
    for k in ("theta_j", "tau_s", "theta_a", "V_cmd", "V_hat"):
        np.testing.assert_array_equal(r2[k], r1[k], err_msg=k)


def test_no_latency_or_mismatch_predicts_the_papers_zeta_1_5_limit():
    """Issue 2, 7.4 (a miss, held here with its reason): the paper met 10 Hz at zeta 0.7 and 5 Hz
    at zeta 1.5 (a ratio of 0.5). In the linear loop of its own DOB (21), every latency d = 1..5,
    +-20 % of K_t and J and motor damping 0 or the calibrated b_g under which 10 Hz / 0.7 is
    stable (as it was on the hardware) puts the zeta 1.5 limit above 10 Hz, with a ratio >= 1.2.
    """
    cases = 0
    for d in range(1, 6):
        fsf = _fsf(d, False)
        for m_K, m_J in ((-0.2, -0.2), (0.0, 0.0), (0.2, 0.2), (-0.2, 0.2), (0.2, -0.2)):
            true = NOM.scaled(K_t=m_K, R=0.04, J=m_J, b=0.05)
            for b_g in (0.0, 4.7e-3):
                lim_07 = max_stable_cutoff(true, NOM, d, fsf, 0.7, "paper", f_hi=400.0, b_extra=b_g)
                if lim_07 < 10.0:  # the paper's 10 Hz / 0.7 would not have run
                    continue
                lim_15 = max_stable_cutoff(true, NOM, d, fsf, 1.5, "paper", f_hi=400.0, b_extra=b_g)
                cases += 1
                assert lim_15 > 10.0 and lim_15 / lim_07 > 1.2, (d, m_K, m_J, b_g, lim_07, lim_15)
    assert cases >= 20  # d = 1..3 always, d = 4 with damping: the sweep is not empty
