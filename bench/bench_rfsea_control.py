"""Per-sample cost of the RFSEA Kalman, DOB and PID updates and the offline loop speed (paper 000).

Prints JSON: microseconds per ``update`` call of the Kalman estimator (20)-(22)
(both filters + arm kinematics), the low-pass baseline, the force controller
with DOB (8)-(10), the arm PID + gravity feedforward (31), one plant sample
(``substeps`` internal steps), one full loop sample, and the offline closed
loop's speed as a multiple of real time, all measured in the same run.

    .venv/bin/python bench/bench_rfsea_control.py [--n N]
"""
from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from sea_control.core.force_control import ArmPID, ForceController
from sea_control.core.kalman import KalmanEstimator
from sea_control.core.lowpass import LowPassEstimator
from sea_control.experiments.rfsea_loop import RFSEALoop
from sea_sim.rfsea_linkage import RFSEAPlant
from _timing import best_us  # bench/_timing.py (sibling module)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=5000, help="samples per timing")
    n = ap.parse_args().n
    loop = RFSEALoop({"plant_sim": {"load.masses": [2.5]}}, seed=0, m_hat0=2.5)
    t = np.arange(n) * loop.T_s
    ref = 0.3 * (1 - np.cos(2 * np.pi * 0.25 * t))
    t0 = time.perf_counter()
    loop.run(ref)
    wall = time.perf_counter() - t0
    meas = []                                   # the encoder samples of a closed-loop run
    lm = RFSEALoop({"plant_sim": {"load.masses": [2.5]}}, seed=0, m_hat0=2.5)
    for k in range(n):
        lm.step(float(ref[k]))
        meas.append(lm.last_meas)
    kal, lp = KalmanEstimator({}), LowPassEstimator({})
    fc, pid = ForceController({}), ArmPID({})

    def run_kalman() -> None:
        u = kal.update
        for y in meas:
            u(y, y.tau_m, 166712.0 * y.x_s)

    def run_lowpass() -> None:
        u = lp.update
        for y in meas:
            u(y, y.tau_m, 0.0)

    def run_dob() -> None:
        u = fc.update
        for y in meas:
            u(-120.0, y.F_s)

    def run_pid() -> None:
        u = pid.update
        for y in meas:
            u(0.1, y.theta_m * 1e-4, 0.0, 0.0, 2.5)

    p2 = RFSEAPlant({"load.masses": [2.5]}, seed=0)
    tau0 = p2.measure().tau_m

    def run_plant() -> None:
        s = p2.step
        for _ in range(n):
            s(tau0)

    res = {
        "benchmark": "rfsea_control",
        "python": platform.python_version(),
        "samples": n,
        "T_s_s": loop.T_s,
        "plant_substeps": int(loop.plant.params["substeps"]),
        "us_per_update": {
            "kalman": best_us(run_kalman, n),
            "lowpass": best_us(run_lowpass, n),
            "force_dob": best_us(run_dob, n),
            "arm_pid_ff": best_us(run_pid, n),
            "plant_step": best_us(run_plant, n),
            "loop_sample_with_log": 1e6 * wall / n,
        },
        "offline_loop_x_real_time": (n * loop.T_s) / wall,
    }
    res["ratio_kalman_to_lowpass"] = res["us_per_update"]["kalman"] / res["us_per_update"]["lowpass"]
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
