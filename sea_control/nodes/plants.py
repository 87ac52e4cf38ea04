"""Plant adapters for ``plant_sim``: the driver seam of each model, in contract symbols.

Each adapter owns one true plant of :mod:`sea_sim` and maps it to the
contract: :meth:`measure` returns the measurement topic's symbols,
:meth:`step` takes the symbols of the command topics, exactly the floats the
offline loop passes. No rclpy import.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Mapping, Optional

from sea_control.params import ParamSpec, ParamTable

#: Longest run [s] (plant_sim.n_steps x nominal.T_s), as sea_run.duration_s: its stamps [ns] fit in int64
MAX_RUN_S = 1e6


class OSLAdapter:
    """``osl_testbed``: :class:`sea_sim.osl_testbed.OSLTestbed`."""

    model = "osl_testbed"
    measurement = "/osl/measurement"
    commands = ["/osl/motor_command", "/osl/environment_command"]

    @staticmethod
    def table() -> ParamTable:
        from sea_sim.osl_testbed_params import plant_table

        return plant_table()

    def __init__(self, values: Mapping[str, Any]) -> None:
        from sea_sim.osl_testbed import OSLTestbed

        self.plant = OSLTestbed({k: v for k, v in values.items() if k in self.table()})
        self.T_s = float(self.plant.T_s)
        self.saturated = False
        self._vmax = self._limit()

    def _limit(self) -> float:
        """The driver limit [V] of the ``saturated`` flag, from the plant's effective parameters."""
        p = self.plant.params
        return float(p["v_supply"]) if p["enable.saturation"] else float("inf")

    def measure(self) -> Dict[str, float]:
        m = self.plant.measure()
        return {"phi_a": m.phi_a, "phi_j": m.phi_j, "phi_a_dot": m.phi_a_dot, "phi_j_dot": m.phi_j_dot}

    def step(self, u: Mapping[str, float]) -> None:
        self.saturated = abs(u["V_a"]) > self._vmax
        self.plant.step(u["V_a"], u["theta_j_cmd"])

    def safe_command(self, action: str, y: Mapping[str, float], gain: float, last: Mapping[str, float]) -> Dict[str, float]:
        """Watchdog command: ``zero_voltage`` (terminals at 0 V: back-EMF braking only) or
        ``damping`` (V_a = -gain * phi_a_dot [V s/rad], added electrical damping).
        The environment motor keeps its last command (it is the test rig, not the prosthesis)."""
        V = 0.0 if action == "zero_voltage" else -gain * y["phi_a_dot"]
        return {"V_a": V, "theta_j_cmd": last.get("theta_j_cmd", 0.0)}

    def set_params(self, changes: Mapping[str, Any]) -> None:
        self.plant.set_params({k: v for k, v in changes.items() if k in self.table()})
        self._vmax = self._limit()  # v_supply and enable.saturation may change at run time

    def truth(self) -> Dict[str, float]:
        return dict(self.plant.truth())


class RFSEAAdapter:
    """``rfsea_linkage``: :class:`sea_sim.rfsea_linkage.RFSEAPlant`."""

    model = "rfsea_linkage"
    measurement = "/rfsea/measurement"
    commands = ["/rfsea/motor_command"]

    @staticmethod
    def table() -> ParamTable:
        from sea_sim.rfsea_linkage import plant_table

        t = plant_table()
        if "seed" in t:
            return t
        seed = ParamSpec("seed", 0, "noise seed of the plant (RFSEAPlant(seed=...))", "", 0, 2**31 - 1, read_only=True)
        return ParamTable(t.section, list(t.specs) + [seed], t.checks)

    def __init__(self, values: Mapping[str, Any]) -> None:
        from sea_sim.rfsea_linkage import RFSEAPlant, plant_table

        own = plant_table()
        self.plant = RFSEAPlant({k: v for k, v in values.items() if k in own}, seed=int(values.get("seed", 0)))
        self.T_s = float(self.plant.T_s)
        self.saturated = False

    def measure(self) -> Dict[str, float]:
        m = self.plant.measure()
        self.saturated = bool(m.saturated)
        return {"theta_m": m.theta_m, "x_s": m.x_s, "tau_m": m.tau_m, "F_s": m.F_s}

    def step(self, u: Mapping[str, float]) -> None:
        self.plant.step(u["tau_m_cmd"])

    def safe_command(self, action: str, y: Mapping[str, float], gain: float, last: Mapping[str, float]) -> Dict[str, float]:
        """Watchdog: zero motor torque (``zero_voltage``) or motor damping tau = -gain * theta_m_dot is
        not available from one sample, so ``damping`` also commands zero torque here (documented)."""
        return {"tau_m_cmd": 0.0}

    def set_params(self, changes: Mapping[str, Any]) -> None:
        self.plant.set_params({k: v for k, v in changes.items() if k in self.table()})

    def truth(self) -> Dict[str, float]:
        return dict(self.plant.truth())


ADAPTERS = {"osl_testbed": OSLAdapter, "rfsea_linkage": RFSEAAdapter}


def node_specs() -> List[ParamSpec]:
    """plant_sim's own parameters (besides the model's plant table)."""
    S = ParamSpec
    return [
        S("n_steps", 0, f"run length in samples (0: until stopped; at most {MAX_RUN_S:g} s of samples)", "samples", 0,
          int(MAX_RUN_S / 1e-5), read_only=True),   # 1e-5 s: the least nominal.T_s of either plant table
        S("lockstep.timeout_s", 5.0, "lockstep: stop the run if command k is missing this long (wall clock); real time: the same for the commands of sample 0", "s", 0.01, 3600.0),
        S("lockstep.start_timeout_s", 60.0, "before sample 0: stop the run (exit 3, naming them) if what it waits for (nodes, "
          "endpoints) is unchanged this long (wall clock; nodes started by hand one by one need their time)", "s", 0.1, 86400.0),
        S("lockstep.resend_s", 0.25, "lockstep (and real-time priming of sample 0): re-send y_k (same stamp) after this long without command k", "s", 0.01, 60.0),
        S("lockstep.settle_s", 0.25, "lockstep: once every expected node and every per-sample endpoint is seen, hold this long "
          "before sample 0 (the other nodes' outputs wait for their own subscribers to match: SampleNode)", "s", 0.0, 60.0,
          read_only=True),
        S("lockstep.ack_timeout_s", 10.0, "end of the run: keep the process up until every subscriber has acknowledged every "
          "measurement, this long at most (unacknowledged samples of a reliable writer die with its process; a DDS "
          "heartbeat, every 3 s, brings the acknowledgements); best effort (real time): no wait", "s", 0.0, 600.0,
          read_only=True),
        S("watchdog.timeout_s", 0.02, "realtime: command older than this (wall clock) -> watchdog action", "s", 1e-4, 10.0),
        S("watchdog.action", "zero_voltage", "realtime watchdog action: zero_voltage or damping", "", choices=("zero_voltage", "damping")),
        S("watchdog.damping_v_s_per_rad", 0.01, "damping mode: V_a = -gain * phi_a_dot (motor frame)", "V s/rad", 0.0, 10.0),
        S("realtime.settle_s", 1.0, "realtime: after the commands of sample 0 came, hold this long before the timer starts "
          "(DDS discovery of the other endpoints and first calls end first)", "s", 0.0, 60.0, read_only=True),
        S("realtime.clock_every", 9, "realtime: publish /clock every n-th sample (lockstep: every sample; 9 at 450 Hz is "
          "50 Hz); the nodes compute from the message stamps, so /clock only dates logs and diagnostics, and fewer "
          "wake-ups of every node leave the cores to the loop (measured: 99.3-99.7 % fresh vs 98.8-99.7 % at 1)",
          "samples", 1, 1000, read_only=True),
        S("publish_truth", False, "also report the true state in /diagnostics (debug): truth.<key> = the plant's truth() "
          "values at the last published sample", ""),
    ]


def _run_length_ok(v: Mapping[str, Any]) -> Optional[str]:
    """``n_steps`` samples of ``nominal.T_s`` last at most :data:`MAX_RUN_S` (their ns stamps fit in int64).

    >>> _run_length_ok({"n_steps": 10**9, "nominal.T_s": 1 / 450})
    'n_steps = 1000000000 samples is 2.22222e+06 s at nominal.T_s = 0.00222222 s: expected at most 450000000 (1e+06 s, as sea_run.duration_s)'
    """
    if "nominal.T_s" not in v:  # a user's adapter without it: checked against its T_s at start (nodes/adapters.py)
        return None
    return run_length_reason(int(v["n_steps"]), float(v["nominal.T_s"]), "nominal.T_s")


def run_length_reason(n: int, T_s: float, T_name: str) -> Optional[str]:
    """Why ``n`` samples of ``T_s`` [s] (named ``T_name`` in the reason) are too long a run, or None."""
    if n * T_s <= MAX_RUN_S * (1 + 1e-12):
        return None
    return (f"n_steps = {n} samples is {n * T_s:g} s at {T_name} = {T_s:g} s: expected at most "
            f"{int(MAX_RUN_S / T_s)} ({MAX_RUN_S:g} s, as sea_run.duration_s)")


#: plant_sim's own cross-parameter checks (besides the model's plant table's)
NODE_CHECKS = (_run_length_ok,)


def finite(d: Mapping[str, float]) -> List[str]:
    return [k for k, v in d.items() if not math.isfinite(v)]
