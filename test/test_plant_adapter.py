"""The driver seam: ``plant_sim -p adapter:=package.module:ClassName`` runs a user's plant adapter.

test/_example_adapter.py is written as a hardware user would write one (read_encoders()/write_voltage()
over an OSLTestbed with three times the friction, its own table, no truth()); test/_bad_adapters.py
holds one fault per class. Real rclpy nodes and processes; test/ reaches the subprocesses on PYTHONPATH.
The default plant (no adapter) is test_equivalence.py's, unchanged.
"""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import List

import pytest

from conftest import PY, REPO, start_node

EXAMPLE = "_example_adapter:ExampleOSLAdapter"
#: what a hardware user sets with an adapter: the design for the adapter's own latency (1 sample, as its
#: OSLTestbed) and driver limit (hw.v_limit, 24 V), not the simulated plant's (sea_run refuses the default)
HW_DESIGN = ["experiment.design_for_plant_latency=false", "dob.latency_samples=1", "fsf_controller.latency_samples=1",
             "dob.v_supply=24"]
TEST_DIR = str(Path(__file__).resolve().parent)


@pytest.fixture
def test_dir_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """test/ on the PYTHONPATH of every subprocess (as a user puts their adapter's package there)."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([TEST_DIR] + [p for p in [os.environ.get("PYTHONPATH", "")] if p]))


#: (adapter, more -p arguments, the reason the node gives)
BAD = [
    ("_no_such_module:X", [], "plant_sim.adapter = '_no_such_module:X': module '_no_such_module' is not importable: "
                              "ModuleNotFoundError: No module named '_no_such_module'"),
    ("_bad_adapters:Missing", [], "module '_bad_adapters' (" + TEST_DIR + "/_bad_adapters.py) has no 'Missing': expected a class"),
    ("_bad_adapters:not_a_class", [], "'not_a_class' is a function, not a class: expected the adapter class"),
    ("_bad_adapters:NoStep", [], "class NoStep lacks step, safe_command: expected the members table, measure, step, "
                                 "safe_command, set_params"),
    ("_bad_adapters:TableNotATable", [], "TableNotATable.table() returned a dict: expected a sea_control.params.ParamTable "
                                         "of section 'plant_sim'"),
    ("_bad_adapters:TableOtherSection", [], "TableOtherSection.table() has section 'dob': expected 'plant_sim'"),
    ("_bad_adapters:ZeroPeriod", [], "ZeroPeriod.T_s = 0.0: expected a positive finite sample period [s]"),
    ("_bad_adapters:NanPeriod", [], "NanPeriod.T_s = nan: expected a positive finite sample period [s]"),
    ("_bad_adapters:WrongKeys", [], "the first WrongKeys.measure() returned keys phi_j, phi_a_dot, phi_j_dot, theta_a: "
                                    "expected a dict of the /osl/measurement symbols phi_a, phi_j, phi_a_dot, phi_j_dot"),
    ("_bad_adapters:ForTheOtherModel", [], "class ForTheOtherModel is written for model 'rfsea_linkage', the node runs "
                                           "plant_sim.model = 'osl_testbed'"),
    (EXAMPLE, ["-p", "model:=rfsea_linkage"], "class ExampleOSLAdapter is written for model 'osl_testbed', the node runs "
                                              "plant_sim.model = 'rfsea_linkage'"),
    ("sea_control.nodes.plants", [], "not an import path: expected package.module:ClassName"),
    (EXAMPLE, ["-p", "publish_truth:=true"], "plant_sim.publish_truth = True: the adapter " + EXAMPLE
                                             + " (ExampleOSLAdapter) has no truth()"),
    # the adapter's own table, not the simulated plant's: its ranges, and no simulated-plant name
    (EXAMPLE, ["-p", "hw.v_limit:=100.0"], "plant_sim.hw.v_limit = 100.0 is out of range: expected 1 <= hw.v_limit <= 48 V"),
    (EXAMPLE, ["-p", "mismatch.b:=0.1"], "plant_sim.mismatch.b is not a parameter of plant_sim"),
]


@pytest.mark.parametrize("adapter,args,reason", BAD, ids=[f"{b[0].split(':')[-1]}-{i}" for i, b in enumerate(BAD)])
def test_bad_adapter_is_a_one_line_start_error(ros_domain: int, test_dir_on_path: None, adapter: str, args: List[str],
                                               reason: str) -> None:
    p = start_node("plant_sim", ["-p", f"adapter:={adapter}"] + args)
    out = p.communicate(timeout=60)[0]
    assert p.returncode == 2, out
    lines = [ln for ln in out.splitlines() if reason in ln]
    assert len(lines) == 1 and lines[0].startswith("plant_sim: error: "), out
    assert "Traceback" not in out, out


@pytest.mark.parametrize("sets,reason", [
    (["plant_sim.adapter=_bad_adapters:NoStep"], "class NoStep lacks step, safe_command"),
    (["plant_sim.adapter=_no_such_module:X"], "module '_no_such_module' is not importable: ModuleNotFoundError"),
    ([f"plant_sim.adapter={EXAMPLE}", "plant_sim.mismatch.b=0.1"],
     f"plant_sim.mismatch.b is a parameter of the simulated osl_testbed plant, not of the adapter {EXAMPLE}"),
    ([f"plant_sim.adapter={EXAMPLE}", "plant_sim.hw.v_limit=100", *HW_DESIGN], "plant_sim.hw.v_limit = 100.0 is out of range"),
    ([f"plant_sim.adapter={EXAMPLE}"], f"plant_sim.adapter = '{EXAMPLE}' with experiment.design_for_plant_latency = true: "
     "the dob and FSF would be designed for the simulated plant's latency_samples and v_supply, not your hardware's"),
])
def test_sea_run_refuses_a_bad_adapter_at_resolve_time(tmp_path: Path, test_dir_on_path: None, sets: List[str],
                                                       reason: str) -> None:
    """``sea_run --write-params`` resolves the scenario only: the same reason, status 2, nothing started."""
    args = [a for s in sets for a in ("--set", s)]
    r = subprocess.run([PY, "-m", "sea_control.bringup", "config/run_osl_frequency_response.yaml", "--out", str(tmp_path / "o"),
                        "--write-params"] + args, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert reason in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_write_params_takes_the_adapters_table(tmp_path: Path, test_dir_on_path: None) -> None:
    """The written plant_sim section holds the adapter and its parameters, none of the simulated plant's others."""
    import yaml

    r = subprocess.run([PY, "-m", "sea_control.bringup", "config/run_osl_frequency_response.yaml", "--out", str(tmp_path / "o"),
                        "--write-params", "--set", f"plant_sim.adapter={EXAMPLE}", "--set", "plant_sim.hw.v_limit=30",
                        *[a for s in HW_DESIGN for a in ("--set", s)]],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    ps = yaml.safe_load((tmp_path / "o" / "params.yaml").read_text())["plant_sim"]["ros__parameters"]
    assert ps["adapter"] == EXAMPLE and ps["hw.v_limit"] == 30, ps
    assert {"nominal.T_s", "nominal.N", "nominal.K_s"} <= set(ps) and not [k for k in ps if k.startswith(("mismatch.", "friction."))], ps


@pytest.mark.parametrize("action,sampled,V_expected", [("zero_voltage", True, 0.0), ("damping", True, -0.5 * 40.0),
                                                        ("damping", False, 0.0)], ids=["zero", "damping", "before-sample-0"])
def test_the_node_stops_the_adapter_safely(make_node, action: str, sampled: bool, V_expected: float) -> None:
    """However the run ends, plant_sim's shutdown steps the adapter once with its safe command (zero_voltage
    before any sample, as damping needs a rate) and closes it: the driver does not keep the last command.
    (Until session 19 nothing was called on the adapter at the end.)"""
    from sea_control.nodes.plant_sim import PlantSim

    node = make_node(PlantSim, "-p", f"adapter:={EXAMPLE}", "-p", f"watchdog.action:={action}",
                     "-p", "watchdog.damping_v_s_per_rad:=0.5")
    if sampled:
        node.y = {"phi_a": 0.0, "phi_j": 0.0, "phi_a_dot": 40.0, "phi_j_dot": 0.0}
        node.plant.step({"V_a": 9.0, "theta_j_cmd": 0.1})
        node.last_u = {"V_a": 9.0, "theta_j_cmd": 0.1}
    node.shutdown()
    assert node.plant.closed and node.plant.last_written == (pytest.approx(V_expected), 0.1 if sampled else 0.0), \
        node.plant.last_written


def test_a_failing_stop_is_one_error_line(make_node, capfd: pytest.CaptureFixture) -> None:
    """A device that fails at the stop (here: closed already) is said, the other half still tried."""
    from sea_control.nodes.plant_sim import PlantSim

    node = make_node(PlantSim, "-p", f"adapter:={EXAMPLE}")
    node.plant.close()
    node.shutdown()
    err = capfd.readouterr().err
    assert "the safe command at stop failed" in err and "RuntimeError: the device is closed" in err, err


def test_runtime_change_of_the_adapters_parameter_reaches_it(make_node) -> None:
    """A real PlantSim node on the example adapter: its table replaces the simulated plant's; hw.v_limit set at
    run time reaches the adapter; range, read-only, the adapter's own refusal and publish_truth are refused."""
    from rclpy.parameter import Parameter

    from sea_control.nodes.plant_sim import PlantSim

    node = make_node(PlantSim, "-p", f"adapter:={EXAMPLE}", "-p", "hw.v_limit:=20.0")
    assert type(node.plant).__name__ == "ExampleOSLAdapter" and node.plant.v_limit == 20.0
    assert node.has_parameter("hw.friction_scale") and not node.has_parameter("mismatch.b")
    assert node.plant._dev.params["friction.coulomb_nm"] == pytest.approx(3 * 0.02)   # its own true plant
    r = node.set_parameters([Parameter("hw.v_limit", value=12.5)])[0]
    assert r.successful and node.plant.v_limit == 12.5, r.reason
    node.plant.step({"V_a": 13.0, "theta_j_cmd": 0.0})
    assert node.plant.saturated
    for name, value, why in [("hw.v_limit", 100.0, "out of range"), ("hw.friction_scale", 2.0, "read-only"),
                             ("hw.v_limit", 3.0, "below 5 V the knee cannot hold a standing load"),
                             ("publish_truth", True, "has no truth()")]:
        r = node.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and why in r.reason, (name, r.reason)
    assert node.plant.v_limit == 12.5 and not node.values["publish_truth"]


def test_default_node_has_an_empty_adapter_and_the_simulated_plant(make_node) -> None:
    from sea_control.nodes.plants import OSLAdapter
    from sea_control.nodes.plant_sim import PlantSim

    node = make_node(PlantSim)
    assert node.values["adapter"] == "" and type(node.plant) is OSLAdapter and node.has_parameter("mismatch.b")


def test_analysis_says_which_plant_parameters_an_adapter_lacks() -> None:
    """A bag of an adapter without nominal.*: the OSL metrics are unavailable with the reason, not a KeyError."""
    from sea_control.analysis import experiments as X

    P = {"plant_sim": {"adapter": "my_knee:Knee", "nominal.T_s": 1 / 450}}
    with pytest.raises(X.MetricsUnavailable, match=r"lack nominal.N, nominal.K_s \(plant_sim.adapter = 'my_knee:Knee'\)"):
        X._osl_common({}, P)


def test_lockstep_run_through_the_graph_and_analysis(tmp_path: Path, ros_domain: int, test_dir_on_path: None) -> None:
    """sea_run, lockstep, 8 s: plant_sim on the example adapter, the real dob, fsf_controller, gait_trajectory and
    recorder; the bag records which adapter ran, and sea_analyze identifies the response from it."""
    from sea_control.bagio import BagReader

    out = tmp_path / "run"
    r = subprocess.run([PY, "-m", "sea_control.bringup", "config/run_osl_frequency_response.yaml", "--out", str(out),
                        "--set", f"plant_sim.adapter={EXAMPLE}", *[a for s in HW_DESIGN for a in ("--set", s)],
                        # as test_bringup's run: the first wavelet (0.5 Hz, 3 cycles) ends within the 8 s
                        "--set", "sea_run.duration_s=8.0", "--set", "experiment.cycles=3.0",
                        "--set", "experiment.min_wavelet_s=0.0", "--set", "experiment.pause_s=0.3",
                        "--set", "sea_run.timeout_s=240"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    bag = Path(r.stdout.strip().splitlines()[-1])
    ps = BagReader(bag).parameters["plant_sim"]
    assert ps["adapter"] == EXAMPLE and ps["hw.friction_scale"] == 3.0 and "mismatch.b" not in ps, ps
    an = subprocess.run([PY, "-m", "sea_control.analysis.cli", str(bag), "--out", str(tmp_path / "an"), "--no-plots"],
                        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert an.returncode == 0, an.stderr[-3000:]
    s = json.loads((tmp_path / "an" / "summary.json").read_text())
    assert s["experiment"] == "osl_frequency_response" and "metrics_unavailable" not in s, s.get("metrics_unavailable")
    assert s["metrics"]["frequencies_hz"] and s["coverage"]["complete"], (s["metrics"], s["coverage"])
    assert s["parameters"]["plant_sim"]["adapter"] == EXAMPLE


#: (adapter, the reason the node gives at run time): a lone real-time plant_sim steps on the watchdog's command
RUNTIME_BAD = [
    ("MeasureRaisesMidRun", "sample 49: plant_sim.adapter = '_bad_adapters:MeasureRaisesMidRun': "
                            "MeasureRaisesMidRun.measure() raised OSError: USB read failed"),
    ("MeasureNanMidRun", "MeasureNanMidRun.measure() returned phi_a = nan: expected finite floats"),
    ("StepRaisesMidRun", "sample 50: plant_sim.adapter = '_bad_adapters:StepRaisesMidRun': StepRaisesMidRun.step() "
                         "raised OSError: USB write failed"),
    ("SafeCommandRaises", "sample 0: plant_sim.adapter = '_bad_adapters:SafeCommandRaises': "
                          "SafeCommandRaises.safe_command() raised RuntimeError: no safe command"),
    ("SafeCommandNan", "SafeCommandNan.safe_command('zero_voltage', ...) returned V_a = nan: expected finite floats"),
]


@pytest.mark.parametrize("cls,reason", RUNTIME_BAD, ids=[b[0] for b in RUNTIME_BAD])
def test_adapter_failing_mid_run_ends_the_run_with_one_line(ros_domain: int, test_dir_on_path: None, cls: str,
                                                            reason: str) -> None:
    """An exception or a non-finite value of a user's measure()/step()/safe_command() at run time: the run ends,
    status 3, with one error line (was: a traceback and status 1; a NaN measurement was published and a NaN
    watchdog command written to the driver)."""
    p = start_node("plant_sim", ["-p", f"adapter:=_bad_adapters:{cls}", "-p", "mode:=realtime", "-p", "n_steps:=300"])
    out = p.communicate(timeout=60)[0]
    assert p.returncode == 3, out
    # (a broken safe_command fails once more at the stop, where the node tries it again: its own line)
    lines = [ln for ln in out.splitlines() if reason in ln and "the safe command at stop failed" not in ln]
    assert len(lines) == 1 and "[ERROR]" in lines[0], out
    assert "Traceback" not in out, out


def test_adapter_set_params_raising_another_exception_is_a_refusal(make_node) -> None:
    """A user's set_params raising ValueError (not ParamError): the change is refused with its reason (was: the
    ValueError out of set_parameters, through the executor: a traceback that ended the node)."""
    from rclpy.parameter import Parameter

    from sea_control.nodes.plant_sim import PlantSim

    node = make_node(PlantSim, "-p", "adapter:=_bad_adapters:SetParamsRaises")
    r = node.set_parameters([Parameter("hw.v_limit", value=12.5)])[0]
    assert not r.successful and "SetParamsRaises.set_params({'hw.v_limit': 12.5}) raised ValueError: device busy" in r.reason, r.reason
    assert node.values["hw.v_limit"] == 24.0
