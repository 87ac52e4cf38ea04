"""A renamed node's messages name its parameters as they are (review_s19_e).

``param_guard.relabel`` replaced every ``dob.`` of a renamed dob's reasons with ``/my_dob.``, also where
``dob.`` begins one of the table's own names: the RFSEA dob's ``dob.f_c_hz`` became ``/my_dob.f_c_hz`` in
the range, the cross-check and the list of names (``expected 0.05 <= /my_dob.f_c_hz <= 200 Hz``: no such
parameter). And a value of another node's spec in a renamed node's section (``FOREIGN_SPECS``) was named
``my_imp.mass_estimator.lam``, neither the section nor the node as it runs (``/my_imp``). In-process nodes.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import pytest

from _helpers_node_params import set_param

RFSEA_DOB = ["--params-file", "config/rfsea_force_step.yaml", "-p", "model:=rfsea_linkage", "-r", "__node:=my_dob"]
NOTE = "(node /my_dob uses the dob parameter table)"


def test_a_renamed_rfsea_dob_keeps_its_own_dob_names(make_node: Callable[..., Any]) -> None:
    from sea_control.nodes.base import StartupError
    from sea_control.nodes.dob import DOBNode

    with pytest.raises(StartupError) as e:
        make_node(DOBNode, *RFSEA_DOB, "-p", "dob.f_c_hz:=300.0")
    assert str(e.value) == f"-p: /my_dob.dob.f_c_hz = 300.0 is out of range: expected 0.05 <= dob.f_c_hz <= 200 Hz {NOTE}"
    with pytest.raises(StartupError) as e:   # a cross-check of the table
        make_node(DOBNode, *RFSEA_DOB, "-p", "dob.f_c_hz:=190.0", "-p", "nominal.T_s:=0.01")
    assert str(e.value).startswith("/my_dob: q_below_nyquist: dob.f_c_hz = 190.0 Hz must be below"), str(e.value)
    with pytest.raises(StartupError) as e:   # the list of the table's names
        make_node(DOBNode, *RFSEA_DOB, "-p", "dob.f_c_hzz:=1.0")
    assert "force.ref_filter_hz, dob.enabled, dob.f_c_hz, dob.delay_samples, dob.d_max " + NOTE in str(e.value), str(e.value)
    assert "/my_dob.enabled" not in str(e.value)
    node = make_node(DOBNode, *RFSEA_DOB)
    r = set_param(node, "dob.f_c_hz", 500.0)
    assert r.reason == f"/my_dob.dob.f_c_hz = 500.0 is out of range: expected 0.05 <= dob.f_c_hz <= 200 Hz {NOTE}", r.reason


def test_a_renamed_node_names_another_nodes_value_in_its_section_as_it_runs(make_node: Callable[..., Any],
                                                                            tmp_path: Path) -> None:
    from sea_control.nodes.base import StartupError
    from sea_control.nodes.impedance_controller import ImpedanceNode

    f = tmp_path / "my_imp.yaml"
    f.write_text("my_imp:\n  ros__parameters:\n    mass_estimator.lam: 5.0\n")
    with pytest.raises(StartupError) as e:
        make_node(ImpedanceNode, "--params-file", str(f), "-r", "__node:=my_imp")
    assert str(e.value) == ("params file: /my_imp.mass_estimator.lam = 5.0 is out of range: expected 0 < mass_estimator.lam "
                            "<= 1 (node /my_imp uses the impedance_controller parameter table)"), str(e.value)
    with pytest.raises(StartupError) as e:   # under its own name, as before
        make_node(ImpedanceNode, "-p", "mass_estimator.lam:=5.0")
    assert str(e.value).startswith("-p: impedance_controller.mass_estimator.lam = 5.0 is out of range"), str(e.value)


def test_a_renamed_recorder_checks_its_own_section_at_start(ros_domain: int, tmp_path: Path) -> None:
    """``recorder --ros-args -r __node:=rec2``: rcl applies the ``rec2`` section, which the recorder's start-up
    check did not read (it read ``recorder``): a value out of range there was rclpy's text ("Invalid parameter
    value (0) for parameter. Reason: ..."), an unknown name was ignored silently. Now the table's reason,
    the node named as it runs. The output path is under a regular file: no bag either way."""
    import subprocess

    from conftest import PY, REPO

    (tmp_path / "a_file").write_text("")
    out = tmp_path / "a_file" / "bag"
    cases = [("queue_depth: 0", "/rec2.queue_depth = 0 is out of range: expected 1 <= queue_depth <= 100000 messages"),
             ("queue_depthh: 5", "/rec2.queue_depthh is not a parameter of /rec2: expected one of output, model, ")]
    for i, (line, reason) in enumerate(cases):
        f = tmp_path / f"rec2_{i}.yaml"
        f.write_text(f"rec2:\n  ros__parameters:\n    {line}\n    output: {out}\n")
        p = subprocess.run([PY, "-m", "sea_control.nodes.recorder", "--ros-args", "-r", "__node:=rec2", "--params-file",
                            str(f)], cwd=REPO, capture_output=True, text=True, timeout=60)
        err = p.stderr.strip()
        assert p.returncode == 2 and len(err.splitlines()) == 1, (p.returncode, err)
        assert err.startswith(f"recorder: error: params file: {reason}") and err.endswith(
            "(node /rec2 uses the recorder parameter table)"), err
