"""A dob or fsf_controller started after its peer learns the peer's parameters by asking it
(:class:`sea_control.nodes.peer_params.PeerSnapshot`): it never saw the peer's start-up
``/parameter_events``, and the params files do not hold what the peer was started with (``-p``).
Both nodes are the real rclpy nodes, in this process, each on its own context in the test's
domain, spun here; the answer comes over DDS from the peer's real ``get_parameters`` service."""
from __future__ import annotations

from typing import Any, Callable

from conftest import spin_until
from test_node_params import OSL_PARAMS, PAPER_DOB   # the fixture make_node is conftest.py's

SOFT_FSF = {"K_k": 1.0, "B_k": 6.3}   # stable alone; unstable with the paper's 10 Hz / 0.7 DOB at 4 samples


def test_fsf_controller_asks_a_dob_started_before_it(make_node: Callable[..., Any]):
    """dob first, with the paper's DOB given by -p (not in the params file); fsf_controller second.
    From the file alone the soft FSF is stable with the dob (the old behaviour accepted it); once
    the dob has answered, fsf_controller knows its real values and refuses the soft FSF."""
    from rclpy.parameter import Parameter

    from sea_control.core.dob import dob_table
    from sea_control.core.dob_stability import require_stable_nominal
    from sea_control.nodes.dob import DOBNode
    from sea_control.nodes.fsf_controller import FSFNode

    dob = make_node(DOBNode, *OSL_PARAMS, *PAPER_DOB)
    fsf = make_node(FSFNode, *OSL_PARAMS)
    from_files = dob_table().resolve(base={k: v for k, v in fsf._dob_from_files().items() if k != "model"})
    require_stable_nominal(fsf._core_values({**fsf.values, **SOFT_FSF}), from_files, "dob.latency_samples")
    assert fsf._dob_known.get("f_q_hz") != 10.0 or fsf._dob_known.get("variant") != "paper"
    got = spin_until([dob, fsf], lambda: fsf._dob_snapshot.done and "dob" in fsf.get_node_names())
    assert got, "the dob never answered fsf_controller's get_parameters"
    assert fsf._dob_known["f_q_hz"] == 10.0 and fsf._dob_known["variant"] == "paper"
    assert fsf._dob_known["latency_samples"] == 4 and fsf._dob_known["model"] == "osl_testbed"
    r = fsf.set_parameters_atomically([Parameter(k, value=v) for k, v in SOFT_FSF.items()])
    assert not r.successful, "accepted"
    assert "would make the loop with the running dob predicted unstable (dob: f_q_hz = 10" in r.reason, r.reason
    assert fsf.core.params["K_k"] == 50.0


def test_dob_asks_an_fsf_controller_started_before_it(make_node: Callable[..., Any]):
    """fsf_controller first, with the soft FSF given by -p; the paper's DOB second. The dob starts
    (its check uses the params file's FSF, K_k = 50: stable), asks fsf_controller, learns K_k = 1,
    B_k = 6.3 and switches itself off with an unstable_loop fault naming them."""
    from sea_control.nodes.dob import DOBNode
    from sea_control.nodes.fsf_controller import FSFNode

    fsf = make_node(FSFNode, *OSL_PARAMS, "-p", "K_k:=1.0", "-p", "B_k:=6.3")
    assert fsf.core.params["K_k"] == 1.0
    dob = make_node(DOBNode, *OSL_PARAMS, *PAPER_DOB)
    assert dob.values["enabled"] and dob.faults.counts["unstable_loop"] == 0
    got = spin_until([fsf, dob], lambda: dob.faults.counts["unstable_loop"] > 0)
    assert got, "the dob never learned fsf_controller's K_k = 1, B_k = 6.3"
    why = dob.faults.last["unstable_loop"]
    assert why.startswith("fsf_controller ") and "K_k = 1.0" in why and "B_k = 6.3" in why, why
    assert ": dob: f_q_hz = 10, zeta = 0.7, variant = paper is predicted unstable" in why, why
    assert dob.get_parameter("enabled").value is False and not dob.core._on
    assert dob._fsf_snapshot.done


def test_a_peer_that_is_not_there_is_not_asked(make_node: Callable[..., Any]):
    """No dob in the graph: nothing is asked and the file's values stand."""
    from sea_control.nodes.fsf_controller import FSFNode

    fsf = make_node(FSFNode, *OSL_PARAMS)
    known = dict(fsf._dob_known)
    assert not spin_until([fsf], lambda: fsf._dob_snapshot.done, timeout_s=1.5)
    assert fsf._dob_snapshot._client is None and fsf._dob_known == known
