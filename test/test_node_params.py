"""Runtime parameter changes that the nodes accepted without applying them: each test builds the real
rclpy node in this process (its own context, the ``ros_domain`` fixture's domain), calls
``node.set_parameters`` (which runs the node's real pre-set and on-set callbacks) and inspects the
answer and the node's core objects. No node is spun: nothing is exchanged over DDS. (``make_node`` is
conftest.py's fixture.)

Here: read-only parameters refused with their reason, the caller told what and why, the changes that
are taken reaching the core (saturation, publish_truth), and how start-up values are read (an integer
for a double, -p over the params file, the sections checked). The DOB loop's cross-checks are in
test_node_params_dob_loop.py, the input faults in test_node_input_faults.py.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, List, Tuple

import pytest

from _helpers_node_params import OSL_PARAMS, RFSEA_PARAMS, refusal, set_param
from _helpers_node_params import PAPER_DOB  # noqa: F401  (imported from here by test_peer_params.py)


# ---- 1. gait_trajectory: its schedule is computed at start ---------------------------------------
def test_gait_trajectory_parameters_are_read_only(make_node: Callable[..., Any]):
    """Every parameter of gait_trajectory's own table is read-only, for every trajectory (the common
    node parameters keep their flags); a runtime change is refused with the reason, nothing changes."""
    from sea_control.nodes.base import COMMON_SPECS
    from sea_control.nodes.gait_trajectory import GaitNode
    from sea_control.nodes.runner import offline_table
    from sea_control.nodes.sources import TRAJECTORIES

    common = {s.name: s.read_only for s in COMMON_SPECS}
    for traj in TRAJECTORIES:
        t = offline_table(GaitNode, {"trajectory": traj})
        writable = [s.name for s in t.specs if not s.read_only and s.name not in common]
        assert writable == [], (traj, writable)
        assert {s.name: s.read_only for s in t.specs if s.name in common} == common, traj
    node = make_node(GaitNode, *OSL_PARAMS, "-p", "fade_in_s:=0.5")
    ref = node.source.at(300)
    for name, value in (("fade_in_s", 1.0), ("stride_period_s", 1.5), ("pulse.amplitude_deg", 3.0)):
        before = node.get_parameter(name).value
        r = set_param(node, name, value)
        assert not r.successful, name
        assert (f"gait_trajectory.{name} is read-only: gait_trajectory computes its schedule" in refusal(node)
                and "set it in the params file" in refusal(node)), refusal(node)
        assert node.get_parameter(name).value == before and node.values[name] == before
    assert node.source.at(300) == ref
    assert node.faults.counts["rejected_parameter"] == 3
    assert set_param(node, "stale_timeout_s", 0.1).successful  # a common parameter keeps its own flag


# ---- 2. fsf_controller: gait_trajectory leads its references by these ----------------------------
def test_fsf_reference_lead_parameters_are_read_only(make_node: Callable[..., Any]):
    """latency_samples, predictor.enable and predictor.offset_samples are read-only in the node (the
    description says why); the core keeps them; the FSF's other parameters still change at run time."""
    from sea_control.nodes.fsf_controller import FSFNode

    node = make_node(FSFNode, *OSL_PARAMS)
    lead = node.core.reference_lead_samples
    for name, value in (("latency_samples", 2), ("predictor.enable", not node.values["predictor.enable"]),
                        ("predictor.offset_samples", 0.25)):
        d = node.describe_parameter(name)
        assert d.read_only and "gait_trajectory leads its references by it" in d.description, (name, d)
        before = node.core.params[name]
        r = set_param(node, name, value)
        assert not r.successful, name
        assert f"fsf_controller.{name} is read-only: gait_trajectory leads its references" in refusal(node), refusal(node)
        assert node.core.params[name] == before
    assert node.core.reference_lead_samples == lead
    K_k = float(node.values["K_k"])
    r = set_param(node, "K_k", 0.9 * K_k)
    assert r.successful, r.reason
    assert node.core.params["K_k"] == pytest.approx(0.9 * K_k)


# ---- 3./4. state_estimator: kind, and the inactive filter's parameters ---------------------------
def test_state_estimator_kind_is_read_only(make_node: Callable[..., Any]):
    """kind cannot change at run time (the filter state cannot carry over): refused with that reason,
    the Kalman estimator stays."""
    from sea_control.core.kalman import KalmanEstimator
    from sea_control.nodes.state_estimator import StateEstimatorNode

    node = make_node(StateEstimatorNode, *RFSEA_PARAMS)
    est = node.core["est"]
    assert isinstance(est, KalmanEstimator)
    r = set_param(node, "kind", "lowpass")
    assert not r.successful
    assert "state_estimator.kind is read-only: the filter state cannot carry over" in refusal(node), refusal(node)
    assert node.core["est"] is est and node.values["kind"] == "kalman"


@pytest.mark.parametrize("kind,active,inactive", [
    ("kalman", ("motor.noise", 1e-4), ("lowpass.f_c_vel_hz", 30.0)),
    ("lowpass", ("lowpass.f_c_vel_hz", 30.0), ("motor.noise", 1e-4))])
def test_state_estimator_refuses_the_other_filters_parameters(make_node: Callable[..., Any], kind: str,
                                                              active: Tuple[str, float], inactive: Tuple[str, float]):
    """A change of the inactive filter's parameter is refused with the true reason (not "is not a
    parameter of state_estimator"); the active filter's reaches its set_params."""
    from sea_control.nodes.state_estimator import StateEstimatorNode

    node = make_node(StateEstimatorNode, *RFSEA_PARAMS, "-p", f"kind:={kind}")
    est = node.core["est"]
    name, value = inactive
    r = set_param(node, name, value)
    other = "lowpass" if kind == "kalman" else "kalman"
    assert not r.successful
    assert r.reason == f"state_estimator.{name} is used only with kind = {other}; this node runs kind = {kind} (read-only)", r.reason
    assert node.values[name] != value
    name, value = active
    r = set_param(node, name, value)
    assert r.successful, r.reason
    assert node.core["est"] is est and est.params[name] == value


# ---- 5. plant_sim: the OSL saturation flag follows v_supply and enable.saturation ----------------
def test_osl_saturation_flag_follows_runtime_changes(make_node: Callable[..., Any]):
    from sea_control.nodes.plant_sim import PlantSim

    node = make_node(PlantSim, *OSL_PARAMS)
    adapter = node.plant

    def saturated(V_a: float) -> bool:
        adapter.step({"V_a": V_a, "theta_j_cmd": 0.0})
        return adapter.saturated

    v = float(node.values["v_supply"])
    assert not saturated(0.9 * v) and saturated(1.1 * v)
    assert set_param(node, "v_supply", 10.0).successful
    assert saturated(12.0) and not saturated(9.0)
    assert set_param(node, "enable.saturation", False).successful
    assert not saturated(1.1 * v)
    assert set_param(node, "enable.saturation", True).successful
    assert saturated(12.0)


# ---- 6. plant_sim: publish_truth -------------------------------------------------------------
@pytest.mark.parametrize("model,args", [("osl_testbed", OSL_PARAMS), ("rfsea_linkage", RFSEA_PARAMS)])
def test_publish_truth_adds_the_true_state_to_diagnostics(make_node: Callable[..., Any], model: str, args: List[str]):
    from sea_control.nodes.plant_sim import PlantSim

    node = make_node(PlantSim, *args, "-p", f"model:={model}")
    assert not any(kv.key.startswith("truth.") for kv in node.extra_status())
    assert set_param(node, "publish_truth", True).successful
    truth = node.plant.truth()
    got = {kv.key: kv.value for kv in node.extra_status() if kv.key.startswith("truth.")}
    assert got == {f"truth.{k}": repr(float(v)) for k, v in truth.items()} and len(got) >= 5, got
    assert all(math.isfinite(float(v)) for v in got.values())
    assert {kv.key for kv in node.extra_status()} >= {"model", "k", "fresh_fraction"}


# ---- impedance_controller: a parameter with two allowed values -----------------------------------
def test_contact_sign_descriptor_allows_only_plus_and_minus_one(make_node: Callable[..., Any]):
    """impedance.contact_sign is +1 or -1: the descriptor says so (range [-1, 1], step 2, which
    ``ros2 param describe`` shows and rclpy enforces), and 0 or 0.5 is refused with that reason."""
    from sea_control.nodes.impedance_controller import ImpedanceNode

    node = make_node(ImpedanceNode, *RFSEA_PARAMS)
    d = node.describe_parameter("impedance.contact_sign")
    (rng,) = d.floating_point_range
    assert (rng.from_value, rng.to_value, rng.step) == (-1.0, 1.0, 2.0), rng
    assert "impedance.contact_sign in {-1, 1}" in d.description, d.description
    for bad in (0.0, 0.5):
        r = set_param(node, "impedance.contact_sign", bad)
        assert not r.successful, bad
        assert r.reason == f"impedance_controller.impedance.contact_sign = {bad!r} is not allowed: expected impedance.contact_sign in {{-1, 1}}", r.reason
        assert node.model.cfg.contact_sign == -1.0
    r = set_param(node, "impedance.contact_sign", 1.0)
    assert r.successful, r.reason
    assert node.model.cfg.contact_sign == 1.0


# ---- every node: the caller reads the table's reason, not rclpy's generic one --------------------
def test_a_refused_change_answers_the_caller_with_what_and_why(make_node: Callable[..., Any]):
    """Read-only, wrong type (an integer for a double, as ``ros2 param set /fsf_controller K_k 5``
    sends it), unset and out of range: the SetParametersResult carries the node's reason (rclpy's own
    would be "Trying to set a read-only parameter", "Wrong parameter type, expected 'Type.DOUBLE' got
    'Type.INTEGER'", "Parameter K_k out of range Min: ..."); each refusal is counted once and
    changes nothing."""
    from rclpy.parameter import Parameter
    from sea_control.nodes.fsf_controller import FSFNode

    node = make_node(FSFNode, *OSL_PARAMS)
    K_k = node.values["K_k"]
    cases = [("latency_samples", 2, "fsf_controller.latency_samples is read-only: gait_trajectory leads its references"),
             ("K_k", True, "fsf_controller.K_k = True has the wrong type: expected a double, got a bool (true or false)"),
             ("K_k", "stiff", "fsf_controller.K_k = 'stiff' has the wrong type: expected a double, got a string"),
             ("K_k", -5.0, "fsf_controller.K_k = -5.0 is out of range: expected 0 < K_k <= 10000 N m/rad")]
    for i, (name, value, reason) in enumerate(cases, 1):
        r = set_param(node, name, value)
        assert not r.successful and r.reason.startswith(reason), (name, value, r.reason)
        assert refusal(node) == r.reason
        assert node.faults.counts["rejected_parameter"] == i
    r = node.set_parameters_atomically([Parameter("K_k", Parameter.Type.NOT_SET)])
    assert not r.successful and r.reason == "fsf_controller.K_k cannot be unset: expected a value (a double)", r.reason
    assert node.faults.counts["rejected_parameter"] == 5
    # a name the node does not have: named (rclpy answered "Invalid access to undeclared parameter(s): []"),
    # and an array for a double shown as a list (it was "array('d', [1.0, 2.0])"); session 18 bad-input review
    import array

    r = node.set_parameters_atomically([Parameter("K_kk", Parameter.Type.DOUBLE, 5.0)])
    assert not r.successful and r.reason == ("fsf_controller.K_kk is not a parameter of fsf_controller (did you mean "
                                             "'K_k'?): see fsf_controller --help"), r.reason
    r = node.set_parameters_atomically([Parameter("K_k", Parameter.Type.DOUBLE_ARRAY, array.array("d", [1.0, 2.0]))])
    assert not r.successful and r.reason.startswith("fsf_controller.K_k = [1.0, 2.0] has the wrong type"), r.reason
    assert node.faults.counts["rejected_parameter"] == 7
    assert node.values["K_k"] == K_k and node.get_parameter("K_k").value == K_k
    r = set_param(node, "K_k", 0.9 * K_k)
    assert r.successful, r.reason
    assert node.get_parameter("K_k").value == pytest.approx(0.9 * K_k)
    # an integer for a double (what `ros2 param set /fsf_controller K_k 60` sends): taken as 60.0
    r = set_param(node, "K_k", 60)
    assert r.successful, r.reason
    assert node.get_parameter("K_k").value == 60.0 and isinstance(node.get_parameter("K_k").value, float)
    assert node.core.params["K_k"] == 60.0 and node.faults.counts["rejected_parameter"] == 7


def test_an_integer_override_of_a_double_is_taken_at_start(make_node: Callable[..., Any]):
    """``-p K_k:=60`` failed at start: "Trying to set parameter 'K_k' to '60' of type 'INTEGER', expecting
    type 'DOUBLE'" (rclpy). Taken as 60.0; an integer for an integer parameter stays one."""
    from sea_control.nodes.fsf_controller import FSFNode

    node = make_node(FSFNode, "-p", "K_k:=60", "-p", "predictor.env_window:=16")
    assert node.get_parameter("K_k").value == 60.0 and node.values["K_k"] == 60.0
    assert node.get_parameter("predictor.env_window").value == 16


def test_a_command_line_value_wins_over_the_params_file(make_node: Callable[..., Any]):
    """rcl lets a params file's node section win over ``-p`` (it files -p under /**):
    ``--params-file config/osl_testbed.yaml -p K_k:=60.0`` ran with the file's 50 silently."""
    from sea_control.nodes.fsf_controller import FSFNode

    node = make_node(FSFNode, *OSL_PARAMS, "-p", "K_k:=60.0")
    assert node.get_parameter("K_k").value == 60.0 and node.core.params["K_k"] == 60.0
    node = make_node(FSFNode, *OSL_PARAMS)
    assert node.get_parameter("K_k").value == 50.0     # the file's value without -p


def test_params_file_sections_a_node_reads_are_checked_and_a_missing_one_is_said(make_node: Callable[..., Any],
                                                                                  tmp_path: Path):
    """The table checks every params-file value rcl gives the node (bad-input review, session 18): a
    node renamed with ``-r __node:=dob2`` reads section ``dob2`` (only ``dob`` was checked: a typo there
    ran silently), ``/**`` values of the node's own names (rclpy's generic message, no file named),
    and a file with no section for the node at all is said in a warning (it ran on the defaults)."""
    from sea_control.nodes.base import StartupError
    from sea_control.nodes.dob import DOBNode

    renamed = tmp_path / "dob2.yaml"
    renamed.write_text("dob2:\n  ros__parameters:\n    f_q_hzz: 50.0\n")
    with pytest.raises(StartupError, match=r"^params file: /dob2\.f_q_hzz is not a parameter of /dob2: .*"
                                           r"\(node /dob2 uses the dob parameter table\)$"):  # named as it runs
        make_node(DOBNode, "--params-file", str(renamed), "-r", "__node:=dob2")
    shared = tmp_path / "shared.yaml"
    shared.write_text("/**:\n  ros__parameters:\n    f_q_hz: 5000.0\n")
    with pytest.raises(StartupError, match=r"^params file /\*\*: dob\.f_q_hz = 5000\.0 is out of range"):
        make_node(DOBNode, "--params-file", str(shared))
    other = tmp_path / "plant_only.yaml"
    other.write_text("plant_sim:\n  ros__parameters:\n    v_supply: 48.0\n")
    logged: List[str] = []
    orig = DOBNode.get_logger

    def spy(self: Any) -> Any:
        lg = orig(self)

        class L:
            def __getattr__(self, k: str) -> Any:
                return getattr(lg, k)

            def warning(self, msg: str, *a: Any, **kw: Any) -> Any:
                logged.append(msg)
                return lg.warning(msg, *a, **kw)
        return L()

    DOBNode.get_logger = spy  # type: ignore[method-assign]
    try:
        node = make_node(DOBNode, "--params-file", str(other))
    finally:
        DOBNode.get_logger = orig  # type: ignore[method-assign]
    assert node.values["f_q_hz"] == 120.0
    assert any(f"params file(s) {other} hold no section for node 'dob' (nor /**)" in m for m in logged), logged
