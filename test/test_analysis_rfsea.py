"""sea_analyze on the bag of a real shortened lockstep run of the RFSEA mass estimation (``rf_bag``,
conftest.py; a load change included): the bag reproduces the offline run's window-end RLS errors
(1e-9 relative), ``--compare`` of the bag with itself gives two columns and no caveat, and a bag that
ends inside an estimation window counts no window end there.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import RTOL, SHORT_RF, analyze, rewrite_bag  # noqa: E402


def test_rfsea_bag_reproduces_offline_errors_and_compare(rf_bag: Path, tmp_path: Path) -> None:
    from sea_control.experiments import rfsea_mass_estimation as me
    from sea_control.experiments.cli import resolve_params
    from sea_control.experiments.rfsea_scenario import window_end_errors
    from sea_control.params import load_params_file, parse_set_args
    from sea_control.share import config_path

    out = tmp_path / "an"
    r = analyze(str(rf_bag), "--out", str(out), "--format", "markdown")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["experiment"] == "rfsea_mass_estimation" and s["configuration"] == "increasing"
    params = resolve_params(me.tables(), load_params_file(config_path("rfsea_mass_estimation")), parse_set_args(SHORT_RF))
    cfg, imp, ex = me._setup(params)
    sc = me._scenario(ex, list(ex["loads_increasing"]))
    w = me.simulate(params, sc, 0, cfg, imp, estimate=True)
    ref = window_end_errors(w["t"], w["m_hat"], w["m_true"], w["active"], sc.T0 + 0.01)
    assert s["metrics"]["rls_err_pct"] == pytest.approx(ref["mean_pct"], rel=RTOL)
    assert s["metrics"]["window_end"]["rel_pct"] == pytest.approx(ref["rel_pct"], rel=RTOL)
    assert s["paper"]["rls_err_pct"] == 1.726 and "| rls_err_pct |" in r.stdout
    assert (out / "mass.png").exists()
    # compare the bag with itself: two columns, overlaid plots
    cmp_out = tmp_path / "cmp"
    r = analyze("--compare", str(rf_bag), str(rf_bag), "--out", str(cmp_out))
    assert r.returncode == 0, r.stderr
    c = json.loads((cmp_out / "summary.json").read_text())
    assert len(c["runs"]) == 2 and (cmp_out / "mass.svg").exists()
    assert c["caveats"] == [] and "NOTE:" not in r.stdout


def test_a_bag_cut_inside_an_estimation_window_has_no_window_end_there(rf_bag: Path, tmp_path: Path) -> None:
    """A bag that ends inside an estimation window (2.2-2.8 s) counted its last, mid-window estimate as a
    window end and printed it as rls_err_pct beside the paper's (7.07 % against the real first 2.14 %)."""
    full = analyze(str(rf_bag), "--out", str(tmp_path / "full"), "--no-plots")
    assert full.returncode == 0, full.stderr
    ends = json.loads((tmp_path / "full" / "summary.json").read_text())["metrics"]["window_end"]["rel_pct"]
    bag = rewrite_bag(rf_bag, tmp_path / "cut", keep=lambda t, i: t.startswith("/parameter") or i < 2500)   # 2.5 s
    r = analyze(str(bag), "--out", str(tmp_path / "an"), "--no-plots")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "an" / "summary.json").read_text())["metrics"]
    assert len(ends) >= 2 and m["window_cut_dropped"] is True, (ends, m)
    assert m["window_end"]["rel_pct"] == [] and m["rls_err_pct"] is None, m["window_end"]
    assert "ends inside an estimation window" in r.stdout and "window_cut_dropped" not in r.stdout, r.stdout[:2000]
