"""Per-sample cost of the RFSEA load-mass estimators and the impedance update (paper 000).

Prints JSON: microseconds per ``update`` call of RLS (24)-(30), LMS, NLMS and
of the impedance model (13) with the compensation (32)-(33), measured on the
same synthetic sinusoidal signals in one run, plus each as a ratio to RLS.

    .venv/bin/python bench/bench_rfsea_estimation.py [--n N]
"""
from __future__ import annotations

import argparse
import json
import math
import platform
from typing import Any, Callable, List, Tuple

import numpy as np

from sea_control.core.impedance import ImpedanceModel
from sea_control.core.mass_estimation import EstimatorConfig, LMSMassEstimator, RLSMassEstimator
from _timing import best_us  # bench/_timing.py (sibling module)


def _signals(n: int, seed: int = 0) -> Tuple[List[float], List[float], List[float]]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    th = 0.35 * np.cos(2 * math.pi * 0.7 * t)
    thdd = -0.35 * (2 * math.pi * 0.7) ** 2 * np.cos(2 * math.pi * 0.7 * t)
    tau = 0.1 * thdd - 5.0 * 9.81 * 0.25 * np.cos(th) + 0.05 * rng.standard_normal(n)
    return [float(x) for x in th], [float(x) for x in thdd], [float(x) for x in tau]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=20000, help="samples per timing")
    n = ap.parse_args().n
    th, thdd, tau = _signals(n)
    cfg = EstimatorConfig(r=0.25, r_I=0.25, J_a0=0.02)

    def run_est(est: Any) -> Callable[[], None]:
        def f() -> None:
            u = est.update
            for a, b, c in zip(th, thdd, tau):
                u(a, b, c, True)
        return f

    imp = ImpedanceModel(r=0.25, J_a=0.02)

    def run_imp() -> None:
        comp, upd = imp.compensate, imp.update
        for a, b, c in zip(th, thdd, tau):
            upd(comp(c, 5.0, a, b, b))

    res = {
        "rls_update_us": best_us(run_est(RLSMassEstimator(cfg)), n, repeats=5),
        "lms_update_us": best_us(run_est(LMSMassEstimator(cfg, mu=1e-4)), n, repeats=5),
        "nlms_update_us": best_us(run_est(LMSMassEstimator(cfg, mu=0.05, normalized=True)), n, repeats=5),
        "impedance_compensate_plus_update_us": best_us(run_imp, n, repeats=5),
    }
    out = {
        "benchmark": "rfsea_estimation",
        "samples": n,
        "python": platform.python_version(),
        "numpy": np.__version__,
        **{k: round(v, 3) for k, v in res.items()},
        "ratio_to_rls": {k: round(v / res["rls_update_us"], 3) for k, v in res.items()},
        "sample_period_us": 1000.0,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
