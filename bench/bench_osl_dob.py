"""Benchmark: per-sample cost of the DOB update and speed of the offline OSL loop (JSON on stdout).

    .venv/bin/python bench/bench_osl_dob.py

Reports (best of several repetitions, since the machine may be shared), measured in the same run: the DOB update [us/sample] per variant, the
offline closed loop (plant + FSF + DOB, calibrated testbed) as a multiple of
real time, and the cost of one closed-loop stability evaluation [ms].
"""
import json
import time
from typing import Callable

import numpy as np

from sea_control.core.dob import VARIANTS, DOBFilter
from sea_control.core.dob_stability import spectral_radius
from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params
from sea_control.experiments.osl_loop import OSLLoop
from sea_control.params import load_params_file
from sea_control.share import config_path


def per_call_us(fn: Callable[[], object], n: int, repeats: int = 5) -> float:
    """Best of ``repeats`` timings [us/call] (the machine may be shared)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(n):
            fn(i)
        best = min(best, 1e6 * (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    params = resolve_params(fr.tables(), load_params_file(config_path("osl_frequency_response")))
    cfg = fr.configurations(params)["dob_on"]
    loop = OSLLoop.build(cfg)
    p = loop.plant.nominal
    d = int(cfg["plant_sim"]["latency_samples"])
    out = {"latency_samples": d, "dob_update_us": {}}
    rng = np.random.default_rng(0)
    u = rng.standard_normal((5000, 3)) * 1e-3
    for v in VARIANTS:
        f = DOBFilter(p, 30.0, 0.7, v, d)
        out["dob_update_us"][v] = round(per_call_us(lambda i: f.update(u[i, 0], u[i, 1], u[i, 2]), len(u)), 2)
    T_sim = 4.0
    wall = float("inf")
    for _ in range(3):
        loop.reset()
        t0 = time.perf_counter()
        r = loop.run(T_sim, lambda t: 0.1 * np.sin(2 * np.pi * 2.0 * t))
        wall = min(wall, time.perf_counter() - t0)
    out["offline_loop_us_per_sample"] = round(1e6 * wall / len(r["t"]), 1)
    out["offline_loop_x_real_time"] = round(T_sim / wall, 1)
    t0 = time.perf_counter()
    for _ in range(20):
        spectral_radius(loop.plant.true, d, loop.fsf, loop.dob)
    out["stability_evaluation_ms"] = round(1e3 * (time.perf_counter() - t0) / 20, 2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
