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
    assert W > 1e-4                                    # J per 2 cycles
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
    pl.set_params({"v_supply": 40.0})                  # a runtime change keeps the stage's state
    assert pl.truth()["stage_twist"] == tr["stage_twist"]
