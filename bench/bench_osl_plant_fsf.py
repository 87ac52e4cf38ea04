"""Per-sample cost of the OSL testbed plant step, the FSF update and the gait reference.

Prints JSON: microseconds per call (median of 5 repetitions), and the closed
plant+FSF loop as a multiple of real time (T_s = 1/450 s), measured in the same run.

    .venv/bin/python bench/bench_osl_plant_fsf.py [--n 4000]
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from typing import Callable

from sea_control.core.fsf import FSFController, fsf_table
from sea_control.core.gait import GaitTrajectory, gait_table
from sea_sim.osl_testbed import OSLMeasurement, OSLTestbed, plant_table


def _per_call_us(fn: Callable[[], object], n: int, reps: int = 5) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        times.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(times)


def _driven(plant: OSLTestbed) -> Callable[[int], None]:
    """One plant step per call k, under a slow voltage and joint-angle sine."""
    return lambda k: plant.step(0.5 * math.sin(0.01 * k), 0.01 * math.sin(0.02 * k))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=4000, help="calls per repetition")
    n = ap.parse_args().n
    out = {"n_calls": n, "T_s_us": 1e6 / 450.0}
    for sub in (10, 40):
        out[f"plant_step_us_substeps_{sub}"] = _per_call_us(_driven(OSLTestbed(plant_table().resolve({"substeps": sub}))), n)
    # the armature inductance (electrical.inductance_h, tau_e ~1 ms): the third-order substep, timed
    # alternately with eq. (2) (11 pairs), so the ratio is of neighbouring measurements
    p2, p3 = (OSLTestbed(plant_table().resolve({"electrical.inductance_h": L})) for L in (0.0, 2.8e-4))
    pairs = [(_per_call_us(_driven(p2), n // 4, 1), _per_call_us(_driven(p3), n // 4, 1)) for _ in range(11)]
    out["plant_step_us_substeps_10_inductance"] = statistics.median(b for _, b in pairs)
    out["plant_step_inductance_cost_ratio"] = statistics.median(b / a for a, b in pairs)
    # the hysteretic output stage (enable.transmission_hysteresis, sea_sim/transmission.py), timed
    # alternately with the stage off in the same way
    p0, p1 = (OSLTestbed(plant_table().resolve({"enable.transmission_hysteresis": on})) for on in (False, True))
    pairs = [(_per_call_us(_driven(p0), n // 4, 1), _per_call_us(_driven(p1), n // 4, 1)) for _ in range(11)]
    out["plant_step_us_substeps_10_transmission"] = statistics.median(b for _, b in pairs)
    out["plant_step_transmission_cost_ratio"] = statistics.median(b / a for a, b in pairs)
    plant = OSLTestbed(plant_table().resolve())
    out["plant_measure_us"] = _per_call_us(lambda k: plant.measure(), n)
    m = OSLMeasurement(0.0, 0.01, 0.02, 0.1, 0.2)
    bl = {"latency_samples": 4, "predictor.enable": True, "predictor.env_model": "bandlimited", "predictor.env_window": 16}
    for label, fx in (("paper", {}), ("predictor_d4", {"latency_samples": 4, "predictor.enable": True}),
                      ("predictor_d4_bandlimited", bl), ("predictor_d4_bandlimited_positions", {**bl, "predictor.env_use_rate": False})):
        fsf = FSFController(fsf_table().resolve(fx))
        out[f"fsf_update_us_{label}"] = _per_call_us(lambda k: fsf.update(m, 0.0, 0.0), n)
    gait = GaitTrajectory(gait_table().resolve())
    out["gait_at_us"] = _per_call_us(lambda k: gait.at(k / 450.0), n)
    plant = OSLTestbed(plant_table().resolve())
    fsf = FSFController(fsf_table().resolve())

    def loop(k: int) -> None:
        plant.step(fsf.update(plant.measure(), 0.0, 0.0), 0.05 * math.sin(0.02 * k))

    loop_us = _per_call_us(loop, n)
    out["closed_loop_sample_us"] = loop_us
    out["closed_loop_x_real_time"] = out["T_s_us"] / loop_us
    print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in out.items()}, indent=2))


if __name__ == "__main__":
    main()
