"""An example ``plant_sim`` adapter written as a hardware user would write one (test_plant_adapter.py).

``ExampleOSLAdapter`` stands for an ActPack on an OSL knee: its internals are a driver-like
``read_encoders()`` / ``write_voltage()`` / ``write_rig_position()``, here backed by
:class:`sea_sim.osl_testbed.OSLTestbed` with other true parameters than the built-in simulated
plant (``hw.friction_scale`` times its Coulomb and stiction friction), and its own small table:
the nominal model the analysis and the controllers share (``nominal.T_s``, ``nominal.N``,
``nominal.K_s``, the specs of the simulated plant's table) and two of its own. It has no
``truth()``: hardware has none. Start it with
``plant_sim --ros-args -p adapter:=_example_adapter:ExampleOSLAdapter`` (this directory on PYTHONPATH).
"""
from __future__ import annotations

from typing import Any, Dict, Mapping, Tuple

from sea_control.params import ParamError, ParamSpec, ParamTable


class ExampleOSLAdapter:
    """A hardware-like OSL knee for ``plant_sim`` (the interface of ``sea_control.nodes.adapters.PlantAdapter``)."""

    model = "osl_testbed"

    @staticmethod
    def table() -> ParamTable:
        from sea_sim.osl_testbed_params import plant_table

        sim = plant_table()
        nominal = [sim[n] for n in ("nominal.T_s", "nominal.N", "nominal.K_s")]
        return ParamTable("plant_sim", nominal + [
            ParamSpec("hw.friction_scale", 3.0, "this knee's gearbox friction over the simulated plant's", "-", 1.0, 20.0,
                      read_only=True),
            ParamSpec("hw.v_limit", 24.0, "driver voltage limit: abs(V_a) above it is clipped and flagged saturated", "V",
                      1.0, 48.0),
        ])

    def __init__(self, values: Mapping[str, Any]) -> None:
        from sea_sim.osl_testbed import OSLTestbed
        from sea_sim.osl_testbed_params import plant_table

        own = self.table()
        v = own.resolve({k: x for k, x in values.items() if k in own})
        d = plant_table().resolve({k: v[k] for k in ("nominal.T_s", "nominal.N", "nominal.K_s")})
        s = float(v["hw.friction_scale"])
        self._dev = OSLTestbed({**{k: v[k] for k in ("nominal.T_s", "nominal.N", "nominal.K_s")},
                                "friction.coulomb_nm": s * d["friction.coulomb_nm"],
                                "friction.stiction_nm": s * d["friction.stiction_nm"]})
        self.T_s = float(v["nominal.T_s"])
        self.v_limit = float(v["hw.v_limit"])
        self.saturated = False
        self.voltages_written = 0
        self.last_written: Tuple[float, float] = (0.0, 0.0)
        self.closed = False

    # ---- the "driver" (an ActPack would talk USB here) ----------------------------------
    def read_encoders(self) -> Tuple[float, float, float, float]:
        """(motor angle, joint angle x N, their rates): the latest values, no wait."""
        m = self._dev.measure()
        return m.phi_a, m.phi_j, m.phi_a_dot, m.phi_j_dot

    def write_voltage(self, V: float, rig_theta: float) -> None:
        """Write the knee motor voltage [V] (clipped to the driver limit) and the test rig's joint angle."""
        if self.closed:
            raise RuntimeError("the device is closed")
        self._dev.step(max(-self.v_limit, min(self.v_limit, V)), rig_theta)
        self.voltages_written += 1
        self.last_written = (V, rig_theta)

    def close(self) -> None:
        """Release the device (the node calls it as it stops, after one safe command)."""
        self.closed = True

    # ---- the adapter interface ------------------------------------------------------------
    def measure(self) -> Dict[str, float]:
        a, j, ad, jd = self.read_encoders()
        return {"phi_a": a, "phi_j": j, "phi_a_dot": ad, "phi_j_dot": jd}

    def step(self, u: Mapping[str, float]) -> None:
        self.saturated = abs(u["V_a"]) > self.v_limit
        self.write_voltage(u["V_a"], u["theta_j_cmd"])

    def safe_command(self, action: str, y: Mapping[str, float], gain: float, last: Mapping[str, float]) -> Dict[str, float]:
        V = 0.0 if action == "zero_voltage" else -gain * y["phi_a_dot"]
        return {"V_a": V, "theta_j_cmd": last.get("theta_j_cmd", 0.0)}

    def set_params(self, changes: Mapping[str, Any]) -> None:
        if "hw.v_limit" in changes:
            v = float(changes["hw.v_limit"])
            if v < 5.0 and self.voltages_written:   # the adapter's own refusal, after the table's range
                raise ParamError(f"plant_sim.hw.v_limit = {v}: below 5 V the knee cannot hold a standing load: expected >= 5")
            self.v_limit = v
