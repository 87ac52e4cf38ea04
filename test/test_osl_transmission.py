"""Hysteretic output stage between the motor encoder and the spring (sea_sim/transmission.py)."""
import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sea_sim.osl_testbed import OSLTestbed, plant_table
from sea_sim.transmission import TransmissionStage

ROOT = Path(__file__).resolve().parents[1]
#: last commit of sea_sim/osl_testbed.py before the stage was added
BEFORE = "e7e43086233bc9b4186ea87d2d73163642452756"


def _trapz(y: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def test_elasto_plastic_loop_dissipates_the_analytic_energy() -> None:
    k, F, A = 1000.0, 1.0, 0.004                       # N m/rad, N m, rad (A > F/k: slips)
    st = TransmissionStage(191.0, k, breakaway_nm=F, elements=1, slip_fraction=1.0)
    e = A * np.sin(np.linspace(0.0, 4 * np.pi, 4001))
    T = np.array([st.deflect(x) for x in e])
    W = _trapz(T[2000:], e[2000:])                     # second cycle: steady loop
    assert W == pytest.approx(4 * F * (A - F / k), rel=1e-3)
    assert np.max(np.abs(T)) == pytest.approx(F, abs=1e-12)


def test_series_stage_loop_positive_energy_and_no_chatter() -> None:
    st = TransmissionStage(191.0, 3000.0, breakaway_nm=3.0, elements=3, slip_fraction=0.5, backlash_rad=0.002)
    u = 0.05 * np.sin(np.linspace(0.0, 6 * np.pi, 6001))
    out = np.array([st.solve(x) for x in u])
    delta, tau = out[:, 0], out[:, 1]
    W = _trapz(-tau[2000:], delta[2000:])              # work done on the stage: stage torque -tau, twist delta
    assert 0.03 < W < 0.07                             # J per 2 cycles (measured 0.048; elastic stage: 0)
    assert np.all(np.isfinite(out))
    # the torque reverses only where the input reverses (no chatter): sign changes of d tau = of d u
    dtau, du = np.diff(tau), np.diff(u)
    assert np.all(dtau * du >= -1e-12)
    held = [st.solve(u[-1]) for _ in range(50)]        # a held input gives a held output
    assert max(abs(h[1] - held[0][1]) for h in held) == 0.0


def test_series_elastic_limit_and_backlash_gap() -> None:
    st = TransmissionStage(191.0, 5000.0, breakaway_nm=0.0)
    _, tau = st.solve(0.02)
    assert tau == pytest.approx(191.0 * 5000.0 / 5191.0 * 0.02, rel=1e-12)
    gap = TransmissionStage(191.0, 5000.0, breakaway_nm=0.0, backlash_rad=0.01)
    assert gap.solve(0.004)[1] == pytest.approx(0.0, abs=1e-12)        # inside the 0.01 rad gap from rest
    assert gap.solve(0.02)[1] == pytest.approx(191.0 * 5000.0 / 5191.0 * 0.015, rel=1e-9)


def _gap_and_element(st: TransmissionStage) -> float:
    """The backlash gap g = delta - e of the stage's current state."""
    return st.delta - st.e


def test_an_open_gap_passes_no_torque_after_a_slip() -> None:
    """After the elements slipped, the gap is in series with them: while it is open (|g| < b/2) the
    spring is unloaded (tau == 0, exactly), and a flank in contact only pushes (sign(g) tau <= 0).
    Until session 17 the dead zone acted on the element's twist: inside the gap the elements'
    stored torque still passed (1.3 N m with this stage), and a flank pulled (83 samples)."""
    st = TransmissionStage(191.0, 3000.0, breakaway_nm=3.0, elements=3, slip_fraction=0.5, backlash_rad=0.01)
    hb = 0.005
    u = 0.05 * np.sin(np.linspace(0.0, 6 * np.pi, 6001))
    n_open = n_flank = 0
    for x in u:
        _, tau = st.solve(float(x))
        g = _gap_and_element(st)
        assert abs(g) <= hb * (1 + 1e-12)
        if abs(g) < hb * (1 - 1e-9):
            assert tau == 0.0, (x, g, tau)
            n_open += 1
        else:
            assert math.copysign(1.0, g) * tau <= 1e-12, (x, g, tau)
            n_flank += 1
    assert n_open > 100 and n_flank > 1000                 # both states were visited
    assert st.e != 0.0 and any(z != 0.0 for z in st.z)    # the elements did slip


def test_stage_is_passive_on_a_random_path() -> None:
    """Work done on the stage minus what it stores never goes negative (it only dissipates), with and
    without backlash. Without backlash T(delta) is piecewise linear and the trapezoid rule is exact to
    rounding; with it, a step in which the gap closes is integrated as if the torque had ramped over
    the whole step: about 0.5 x 0.04 N m x 2e-4 rad = 4e-6 J per closing, hence 2e-5 J there."""
    rng = np.random.default_rng(4)
    u = np.cumsum(rng.standard_normal(20000)) * 2e-4
    for b, tol in ((0.0, 1e-9), (0.01, 2e-5)):
        st = TransmissionStage(191.0, 3000.0, breakaway_nm=3.0, elements=3, slip_fraction=0.5, backlash_rad=b)
        W, d0, t0, worst, slipped = 0.0, 0.0, 0.0, 0.0, 0.0
        for x in u:
            d, t = st.solve(float(x))
            W += 0.5 * (t + t0) * -(d - d0)               # stage torque -tau over its twist delta
            d0, t0 = d, t
            stored = 0.5 * st._kp * st.e ** 2 + sum(0.5 * st._k * z * z for z in st.z)
            worst = min(worst, W - stored)
            slipped = max(slipped, abs(st.e) - max(st._zmax))
        assert worst > -tol, (b, worst)
        assert W > 0.005 and slipped > 0.0                 # it slipped and dissipated (0.015 J): a real test


def test_active_set_solves_without_the_bisection_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    """The piecewise-linear equilibrium is solved on its active set; the bisection is only a fallback.
    Until session 17 the exact-float stopping test cycled between two neighbouring floats and bisected
    on 15-22 % of the substeps (0.06 -> 0.6 ms per plant step with the stage on)."""
    calls = []
    orig = TransmissionStage._bisect
    monkeypatch.setattr(TransmissionStage, "_bisect", lambda self, A, B: calls.append(1) or orig(self, A, B))
    st = TransmissionStage(191.0, 3000.0, breakaway_nm=3.0, elements=3, slip_fraction=0.5)
    u = 0.03 * np.sin(2 * np.pi * 0.5 * np.arange(14400) / 3600.0)
    taus = [st.solve(float(x))[1] for x in u]
    assert len(calls) <= 0.001 * len(u), len(calls)
    # each answer is the equilibrium of the stage's own torque: K_s (u + delta) = -(k_p e + k sum z)
    assert taus[-1] == pytest.approx(-(st._kp * st.e + st._k * sum(st.z)), abs=1e-9)
    assert taus[-1] == pytest.approx(st.K_s * (u[-1] + st.delta), abs=1e-9)


def test_bad_input_is_refused_not_absorbed() -> None:
    st = TransmissionStage(191.0, 3000.0, breakaway_nm=3.0)
    st.solve(0.01)
    before = (list(st.z), st.e, st.delta, st.tau)
    for u in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="is not finite: expected a twist in rad"):
            st.solve(u)
    assert (list(st.z), st.e, st.delta, st.tau) == before      # the state is not poisoned
    for kw in ({"stiffness_nm_rad": float("inf")}, {"elements": 2.7}, {"breakaway_nm": float("nan")}):
        with pytest.raises(ValueError, match="invalid parameters"):
            TransmissionStage(**{"K_s": 191.0, "stiffness_nm_rad": 3000.0, "breakaway_nm": 3.0, **kw})


def test_a_parameter_change_keeps_the_element_torques() -> None:
    """take_state (a runtime change of the plant's transmission.*): a stiffer stage keeps each slip
    element's torque k z_i, not its stretch z_i (which would step the torque and add stored energy)."""
    old = TransmissionStage(191.0, 3000.0, breakaway_nm=3.0, elements=3, slip_fraction=0.5)
    old.solve(0.004)
    new = TransmissionStage(191.0, 6000.0, breakaway_nm=3.0, elements=3, slip_fraction=0.5)
    new.take_state(old)
    np.testing.assert_allclose([new._k * z for z in new.z], [old._k * z for z in old.z], rtol=1e-12)
    assert any(abs(old._k * z) > 0.1 for z in old.z)
    with pytest.raises(ValueError, match="elements"):
        TransmissionStage(191.0, 3000.0, breakaway_nm=3.0, elements=2).take_state(old)


def _before_module():
    try:
        src = subprocess.run(["git", "show", f"{BEFORE}:sea_sim/osl_testbed.py"], cwd=ROOT, check=True,
                             capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("git history not available")
    spec = importlib.util.spec_from_loader("osl_testbed_before", loader=None)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["osl_testbed_before"] = mod            # dataclasses resolve their module by name
    try:
        exec(compile(src, "osl_testbed_before", "exec"), mod.__dict__)
    finally:
        del sys.modules["osl_testbed_before"]
    return mod


def test_switch_off_is_bit_identical_to_before() -> None:
    old = _before_module()
    changes = {"friction.coulomb_nm": 0.5, "friction.stiction_nm": 0.6, "latency_samples": 3}
    pa = OSLTestbed(old.plant_table().resolve(changes), seed=2)
    pb = OSLTestbed(plant_table().resolve(changes), seed=2)
    assert set(old.plant_table().defaults()) <= set(plant_table().defaults())
    assert not plant_table().defaults()["enable.transmission_hysteresis"]
    rng = np.random.default_rng(0)
    for k in range(600):
        V, th = 20.0 * rng.standard_normal(), 0.1 * math.sin(2 * math.pi * 2.0 * k * pa.T_s)
        pa.step(V, th)
        pb.step(V, th)
        assert pa.measure() == pb.measure()
        assert pa.truth() == pb.truth()


def test_stage_changes_the_true_torque_not_the_encoder_compliance() -> None:
    """The negative result: a plausible stage leaves the paper's metric within the DC bound (~1 %)."""
    from sea_sim.osl_hysteresis_fit import PLAUSIBLE_STAGE, dc_bound, encoder_vs_true
    bound = dc_bound()["max_mag_change_pct"]
    r = encoder_vs_true(PLAUSIBLE_STAGE)
    assert abs(r["encoder_mag_err_pct"]) < bound + 0.5          # paper DOB off: 28 % at 0.5 Hz
    assert abs(r["encoder_phase_err_deg"]) < 1.0                 # paper DOB off: 15.6 deg
    assert abs(r["true_mag_err_pct"]) > 3.0                      # the stage is active behind the encoders
    assert r["tau_true_peak_nm"] < r["tau_encoder_peak_nm"]


def test_plant_reports_stage_twist() -> None:
    p = plant_table().resolve({"enable.transmission_hysteresis": True, "enable.noise": False})
    pl = OSLTestbed(p)
    for k in range(200):
        pl.step(0.0, 0.05 * math.sin(2 * math.pi * 1.0 * k * pl.T_s))
    tr = pl.truth()
    assert tr["stage_twist"] != 0.0
    assert tr["tau_s"] == pytest.approx(pl.true.K_s * (tr["theta_j"] - tr["theta_a"] + tr["stage_twist"]), rel=1e-9)
    st = pl._stage                                     # and it is the stage's own torque (the equilibrium)
    assert tr["tau_s"] == pytest.approx(-(st._kp * st.e + st._k * sum(st.z)), abs=1e-9)
    pl.set_params({"v_supply": 40.0})                  # a runtime change keeps the stage's state
    assert pl.truth()["stage_twist"] == tr["stage_twist"]


@pytest.mark.parametrize("module, argv, reason", [
    ("sea_control.experiments.osl_calibrate", ["--d", "4", "6"], "sampled FSF loop unstable with latency_samples = 6"),
    ("sea_control.experiments.osl_calibrate", ["--x0", "-1", "0.5", "2e-3"], "expected three positive numbers"),
    ("sea_sim.osl_hysteresis_fit", ["view", "--K-g", "0"], "transmission.stiffness_nm_rad = 0.0 is out of range"),
])
def test_calibration_clis_refuse_bad_arguments_in_one_line(module: str, argv: list, reason: str,
                                                           capsys: pytest.CaptureFixture) -> None:
    """The calibration tools answer a bad argument with status 2 and the table's reason, up front
    (were tracebacks; ``--d 4 6`` failed only after the d = 4 fit, ``--x0 -1`` after a stability scan)."""
    import importlib

    assert importlib.import_module(module).main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert reason in err and len(err.splitlines()) == 1, err
