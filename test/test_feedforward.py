"""Two-step model-inversion feedforward (paper 001, (13)-(16)) tracking a gait trajectory."""
import math

import numpy as np
import pytest

from sea_control.core.feedforward import ModelInversionFF
from sea_control.core.gait import GaitTrajectory, gait_table
from sea_control.core.osl_model import OSLParams
from sea_sim.osl_testbed import EFFECTS, OSLTestbed, plant_table

OFF = {f"enable.{e}": False for e in EFFECTS}
# Targets (measured: nominal model 7.8e-4 N m / 6.7e-5 deg; testbed 7.6e-4 N m), with margin
TAU_RMSE_NM = 2e-3
ANGLE_RMSE_DEG = 2e-4


@pytest.fixture(scope="module")
def gait_ref():
    p = OSLParams()
    g = GaitTrajectory(gait_table().resolve({"pulse.enable": False}))
    n = int(round(2 * 1.2 / p.T_s)) + 1
    return p, g.sample(np.arange(n) * p.T_s)


def test_two_step_inversion_reaches_y_k2_exactly() -> None:
    ff = ModelInversionFF(OSLParams())
    rng = np.random.default_rng(0)
    y0, y2 = rng.normal(size=4), rng.normal(size=4)
    u0, u1 = ff.voltages(y0, y2)
    x = ff.state(y0)
    x = ff.A_k @ x + ff.B_k @ u0
    x = ff.A_k @ x + ff.B_k @ u1
    assert np.allclose(ff.C @ x, y2, atol=1e-9)


def test_feedforward_alone_tracks_gait_on_nominal_model(gait_ref) -> None:
    p, r = gait_ref
    tr = ModelInversionFF(p).track(r)
    Y, Va, tau_rmse, ang_rmse = tr["Y"], tr["V_a"], tr["tau_rmse_nm"], tr["angle_rmse_deg"]
    assert tau_rmse < TAU_RMSE_NM and ang_rmse < ANGLE_RMSE_DEG, (tau_rmse, ang_rmse)
    assert np.max(np.abs(Y[::2, 0] - r["tau_k"][::2])) < 1e-8      # exact at every second sample
    assert np.max(np.abs(Va)) < 48.0                              # within the assumed supply


@pytest.mark.parametrize("latency", [1, 3])
def test_feedforward_alone_tracks_gait_torque_on_testbed(gait_ref, latency: int) -> None:
    p, r = gait_ref
    ff = ModelInversionFF(p)
    Va, _ = ff.trajectory(r["tau_k"], r["tau_k_dot"], r["theta_j"], r["theta_j_dot"])
    n = len(Va)
    x0 = ff.state([r["tau_k"][0], r["tau_k_dot"][0], r["theta_j"][0], r["theta_j_dot"][0]])
    plant = OSLTestbed(plant_table().resolve({**OFF, "latency_samples": latency}))
    plant.set_state(x0[0], x0[1], r["theta_j"][0], r["theta_j_dot"][0], commands_in_flight=list(Va[:latency]))
    err = []
    for k in range(n - latency):
        err.append(plant.truth()["tau_s"] - r["tau_k"][k])
        plant.step(Va[k + latency], r["theta_j"][k + 1], r["theta_j_dot"][k + 1])   # issued d samples early
    tau_rmse = math.sqrt(np.mean(np.square(err)))
    assert tau_rmse < TAU_RMSE_NM, tau_rmse


def test_feedforward_rejects_bad_reference() -> None:
    ff = ModelInversionFF(OSLParams())
    with pytest.raises(ValueError, match=">= 3 finite samples"):
        ff.trajectory([0.0, float("nan"), 0.0], [0.0] * 3, [0.0] * 3, [0.0] * 3)


def _ff_plus_fsf(gait_ref, lead: float, latency: int = 3) -> float:
    """Torque RMSE of feedforward + predictor FSF on the effect-free testbed, references ``lead`` samples ahead."""
    from sea_control.core.fsf import FSFController, fsf_table
    p, r = gait_ref
    g = GaitTrajectory(gait_table().resolve({"pulse.enable": False}))
    ff = ModelInversionFF(p)
    Va, _ = ff.trajectory(r["tau_k"], r["tau_k_dot"], r["theta_j"], r["theta_j_dot"])
    x0 = ff.state([r["tau_k"][0], r["tau_k_dot"][0], r["theta_j"][0], r["theta_j_dot"][0]])
    plant = OSLTestbed(plant_table().resolve({**OFF, "latency_samples": latency}))
    plant.set_state(x0[0], x0[1], r["theta_j"][0], r["theta_j_dot"][0], commands_in_flight=list(Va[:latency]))
    fsf = FSFController(fsf_table().resolve({"latency_samples": latency, "predictor.enable": True}))
    for v in Va[:latency]:
        fsf.predictor.push(v)
    N, K_s, T = p.N, p.K_s, p.T_s
    err = []
    for k in range(len(Va) - latency - 1):
        s = g.at((k + lead) * T)
        V_ff = Va[k + latency]
        V_c = fsf.update(plant.measure(), N * (s.theta_j - s.tau_k / K_s), N * s.theta_j,
                         N * (s.theta_j_dot - s.tau_k_dot / K_s), N * s.theta_j_dot, V_ff=V_ff)
        err.append(plant.truth()["tau_s"] - r["tau_k"][k])
        plant.step(V_ff + V_c, r["theta_j"][k + 1], r["theta_j_dot"][k + 1])
    return math.sqrt(np.mean(np.square(err)))


def test_predictor_fsf_needs_references_at_its_lead(gait_ref) -> None:
    """With the predictor on, references must be taken fsf.reference_lead_samples ahead (d + 0.5)."""
    from sea_control.core.fsf import FSFController, fsf_table
    lead = FSFController(fsf_table().resolve({"latency_samples": 3, "predictor.enable": True})).reference_lead_samples
    assert lead == 3.5
    good, bad = _ff_plus_fsf(gait_ref, lead), _ff_plus_fsf(gait_ref, 3.0)
    assert good < 0.02 and bad > 10 * good, (good, bad)     # measured 0.0067 vs 0.29 N m
