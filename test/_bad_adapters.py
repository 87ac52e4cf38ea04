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
