"""Helpers for the OSL tests: the linear loop with a DOB, simulated after a theta_j bump
(test_dob_stability.py, test_osl_inductance.py), an experiment refused up front
(test_osl_experiments_walking.py, test_osl_dob_walking_limit.py), and the shortened
frequency-response run of test_osl_experiments_table3.py and test_osl_experiments_design_variants.py.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any, List, Mapping, Optional, Tuple

import numpy as np

from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params
from sea_control.experiments.osl_loop import OSLLoop

LINEAR = {f"enable.{e}": False for e in ("coulomb", "stiction", "viscous", "quantisation", "saturation")}
#: ``experiment`` values of the short frequency-response run: 0.5, 1.58, 5, 15.8, 50 Hz, 2 repetitions
SHORT = {"per_decade": 2, "repetitions": 2, "pause_s": 1.0, "compare_predictor": False}


def linear_loop_run(d: int, f_q: float, variant: str, predictor: bool, t_end: float = 3.0,
                    plant: Optional[Mapping[str, Any]] = None) -> Tuple[float, bool, float, float]:
    """(predicted spectral radius, blew up, late/early peak |V_cmd|, peak |V_cmd| [V]) of the loop with
    the DOB ``variant`` at ``f_q`` (zeta 0.7) on the linear plant (``plant``: extra plant_sim values).

    Blew up: diverged, or more than 100 V commanded (the driver has 48 V)."""
    params = resolve_params(fr.tables(), None, {
        "plant_sim": dict(LINEAR, latency_samples=d, **dict(plant or {})),
        "fsf_controller": {"latency_samples": d, "predictor.enable": predictor},
        "dob": {"variant": variant, "f_q_hz": f_q, "zeta": 0.7, "latency_samples": d, "v_supply": 5000.0,
                "q_dc": 1.0 if variant == "paper" else 0.9}})
    loop = OSLLoop.build({k: params[k] for k in ("plant_sim", "fsf_controller", "dob")}, check=False)
    rho = loop.spectral_radius()
    # a short theta_j bump excites the loop; noise keeps exciting it
    r = loop.run(t_end, lambda t: 0.02 * np.exp(-((t - 0.1) / 0.02) ** 2), diverge_rad=1e3)
    V = np.abs(r["V_cmd"])
    decay = V[-100:].max() / max(V[:300].max(), 1e-12)
    return rho, bool(r["diverged"]) or V.max() > 100.0, decay, V.max()


def assert_refused_up_front(experiment: str, sets: List[str], reason: str, out: Path, timeout: float = 300.0) -> None:
    """``sea_experiment EXPERIMENT --set ...`` exits non-zero with one line holding ``reason``, no
    traceback and no summary."""
    repo = Path(__file__).resolve().parents[1]
    args = [a for x in sets for a in ("--set", x)]
    r = subprocess.run([sys.executable, "-m", "sea_control.experiments.cli", experiment, *args, "--out", str(out)],
                       cwd=repo, capture_output=True, text=True, timeout=timeout)
    assert r.returncode != 0 and reason in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (out / "summary.json").exists()
