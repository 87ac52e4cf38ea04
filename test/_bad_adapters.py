"""Broken ``plant_sim`` adapters, one fault each (test_plant_adapter.py's start-error cases)."""
from __future__ import annotations

import math
from typing import Any, Dict, Mapping

from sea_control.params import ParamTable

from _example_adapter import ExampleOSLAdapter


def not_a_class(values: Mapping[str, Any]) -> None:
    """A factory function, not the class."""


class NoStep:
    """Lacks step and safe_command."""

    @staticmethod
    def table() -> ParamTable:
        return ParamTable("plant_sim", [])

    def measure(self) -> Dict[str, float]:
        return {}

    def set_params(self, changes: Mapping[str, Any]) -> None:
        pass


class TableNotATable(ExampleOSLAdapter):
    @staticmethod
    def table() -> Any:  # type: ignore[override]
        return {"hw.v_limit": 24.0}


class TableOtherSection(ExampleOSLAdapter):
    @staticmethod
    def table() -> ParamTable:
        return ParamTable("dob", list(ExampleOSLAdapter.table().specs))


class ZeroPeriod(ExampleOSLAdapter):
    def __init__(self, values: Mapping[str, Any]) -> None:
        super().__init__(values)
        self.T_s = 0.0


class NanPeriod(ExampleOSLAdapter):
    def __init__(self, values: Mapping[str, Any]) -> None:
        super().__init__(values)
        self.T_s = math.nan


class WrongKeys(ExampleOSLAdapter):
    def measure(self) -> Dict[str, float]:
        y = super().measure()
        y["theta_a"] = y.pop("phi_a")
        return y


class ForTheOtherModel(ExampleOSLAdapter):
    model = "rfsea_linkage"


# ---- faults at run time (after the start checks): test_plant_adapter.py's one-line status-3 cases ----------
class MeasureRaisesMidRun(ExampleOSLAdapter):
    """The encoder read fails at the 50th call (the start check's is the first)."""

    calls = 0

    def measure(self) -> Dict[str, float]:
        self.calls += 1
        if self.calls > 50:
            raise OSError("USB read failed")
        return super().measure()


class MeasureNanMidRun(ExampleOSLAdapter):
    """A NaN encoder value from the 50th call on."""

    calls = 0

    def measure(self) -> Dict[str, float]:
        self.calls += 1
        y = super().measure()
        if self.calls > 50:
            y["phi_a"] = math.nan
        return y


class StepRaisesMidRun(ExampleOSLAdapter):
    """The driver write fails after 50 steps."""

    def step(self, u: Mapping[str, float]) -> None:
        if self.voltages_written >= 50:
            raise OSError("USB write failed")
        super().step(u)


class SafeCommandRaises(ExampleOSLAdapter):
    def safe_command(self, action: str, y: Mapping[str, float], gain: float, last: Mapping[str, float]) -> Dict[str, float]:
        raise RuntimeError("no safe command")


class SafeCommandNan(ExampleOSLAdapter):
    def safe_command(self, action: str, y: Mapping[str, float], gain: float, last: Mapping[str, float]) -> Dict[str, float]:
        return {"V_a": math.nan, "theta_j_cmd": 0.0}


class SetParamsRaises(ExampleOSLAdapter):
    """Its set_params fails with another exception than ParamError."""

    def set_params(self, changes: Mapping[str, Any]) -> None:
        raise ValueError("device busy")
