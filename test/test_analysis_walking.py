"""sea_analyze on the bag of a real lockstep run of the OSL walking perturbation (4 strides): the
offline impedance RMSE (34)-(37) and tracking RMSEs (1e-9 relative); a gap in the samples, a bag cut
after 3 strides and a run without the perturbation are each said.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import RTOL, analyze, rewrite_bag, sea_run_bag  # noqa: E402


def test_walking_bag_reproduces_offline_impedance_rmse(tmp_path: Path) -> None:
    from sea_control.experiments import osl_walking_perturbation as mod
    from sea_control.experiments.cli import resolve_params
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    sets = ["experiment.strides=4"]   # the default: strides 2 and 3 compared
    bag = sea_run_bag("config/run_osl_walking_perturbation.yaml", sets, tmp_path)
    out = tmp_path / "an"
    r = analyze(str(bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["experiment"] == "osl_walking_perturbation" and s["paper"]["impedance_rmse_nm"] == 4.17
    params = resolve_params(mod.tables(), load_params_file(config_path("osl_walking_perturbation")), parse_set_args(sets))
    off = mod.walking_run(mod.configurations(params)["dob_on"], seed=0)
    for k in ("impedance_rmse_nm", "angle_tracking_rmse_deg", "torque_tracking_rmse_nm"):
        assert s["metrics"][k] == pytest.approx(off[k], rel=RTOL, abs=1e-12), k
    assert s["metrics"]["strides_used"] == [2, 3] and "caveats" not in s["metrics"]
    # a gap (lost or damaged samples) is named; it said "holds 3 complete strides ...: expected at least 2"
    spn = int(round(1.2 / (1 / 450)))
    gap = rewrite_bag(bag, tmp_path / "gap", keep=lambda t, i: not (t == "/osl/measurement" and 1380 <= i <= 1383))
    r = analyze(str(gap), "--out", str(tmp_path / "gap_an"), "--no-plots")   # run statistics only, status 3
    assert r.returncode == 3 and "Traceback" not in r.stderr, (r.returncode, r.stderr[-2000:])
    why = "misses 4 samples of /osl/measurement (the first gap k = "   # k = i + the samples before
    assert why in r.stderr and f"NO osl_walking_perturbation METRICS: the walking bag {why}" in r.stdout, r.stdout[:1500]
    g = json.loads((tmp_path / "gap_an" / "summary.json").read_text())
    assert why in g["metrics_unavailable"] and g["metrics"] == {} and g["topics"]["/osl/measurement"]["k_missing"] == 4
    # a bag cut after 3 strides compares strides 0 and 1 (the start-up): said in the header
    cut = rewrite_bag(bag, tmp_path / "cut", keep=lambda t, i: not t.startswith("/osl/") or i < 3 * spn + 10)
    r = analyze(str(cut), "--out", str(tmp_path / "cut_an"), "--no-plots")
    assert r.returncode == 0, r.stderr
    assert "the bag holds 3 of the run's 4 strides: strides [0, 1] compared, not the run's [2, 3]" in r.stdout, r.stdout[:1500]
    # ... and stride 0 is the fade-in from rest: not an impedance measurement, said
    assert "not an impedance measurement: gait_trajectory.fade_in_s = 0.6 s reaches into stride 0" in r.stdout, r.stdout[:1500]
    assert (out / "time.png").exists()
    # a run without the perturbation: (37) compares two unperturbed strides; no impedance figure
    nop = rewrite_bag(bag, tmp_path / "nopulse", params={"gait_trajectory": {"pulse.enable": False}})
    r = analyze(str(nop), "--out", str(tmp_path / "nop_an"), "--no-plots")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "nop_an" / "summary.json").read_text())["metrics"]
    assert m["impedance_rmse_nm"] is None and m["angle_tracking_rmse_deg"] == s["metrics"]["angle_tracking_rmse_deg"]
    assert any("not an impedance measurement: gait_trajectory.pulse.enable = false" in c for c in m["caveats"]), m
