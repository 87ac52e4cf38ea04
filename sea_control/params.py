"""Parameter tables: every parameter declared once, validated from the table.

In the style of ros2_controllers' ``generate_parameter_library`` YAML: one
:class:`ParamSpec` per parameter (type from its default, description, units,
bounds, read_only), grouped in a :class:`ParamTable`. Checks that involve
several parameters are named functions registered on the table. The same
table serves the offline experiments (``--set section.param=value``) and the
rclpy nodes (converted to ``ParameterDescriptor`` in ``sea_control.nodes``),
so a value is accepted or rejected with the same reason everywhere.

This module has no rclpy import.

Examples
--------
>>> t = ParamTable("dob", [ParamSpec("f_q_hz", 10.0, "Q-filter cutoff", "Hz", 0.1, 200.0)])
>>> t.validate_one("f_q_hz", 500.0)
'dob.f_q_hz = 500.0 is out of range: expected 0.1 <= f_q_hz <= 200 Hz'
"""
from __future__ import annotations

import datetime as _dt
import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import yaml

from sea_control.param_errors import REPR_MAX, ParamError, did_you_mean, short_repr
# params files, --set arguments and output paths: re-exported, callers import them from here
from sea_control.params_files import (flatten, load_params_file, parse_set_args, writable_dir, writable_file, write_file,
                                      yaml_problem)

Scalar = Union[bool, int, float, str]
Value = Union[Scalar, List[float], List[int], List[str]]
#: A named cross-parameter check: takes the full candidate value dict and
#: returns None if consistent, else a reason string.
CrossCheck = Callable[[Mapping[str, Any]], Optional[str]]


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    Parameters
    ----------
    name : str
        Parameter name (may contain dots for ROS namespaces, e.g. ``mismatch.K_t``).
    default : bool, int, float, str or list
        Default value; its Python type is the parameter type.
    description : str
        Physical meaning, with the paper symbol where there is one.
    units : str
        SI units ("" for dimensionless).
    min, max : float, optional
        Inclusive bounds for numeric parameters (each element for lists).
    choices : tuple, optional
        Allowed values for string parameters.
    read_only : bool
        True if unsafe to change while running (ROS descriptor ``read_only``).
    min_exclusive, max_exclusive : bool
        Make the corresponding bound strict (e.g. forgetting factor in (0, 1]).
    step : float, optional
        Allowed values are ``min + k * step`` (ROS descriptor range ``step``; needs ``min``), e.g.
        ``min=-1, max=1, step=2`` allows only -1 and +1.
    """

    name: str
    default: Value
    description: str
    units: str = ""
    min: Optional[float] = None
    max: Optional[float] = None
    choices: Optional[Tuple[str, ...]] = None
    read_only: bool = False
    min_exclusive: bool = False
    max_exclusive: bool = False
    step: Optional[float] = None

    def __post_init__(self) -> None:
        if self.step is not None and (self.min is None or self.max is None or not self.step > 0):
            raise ValueError(f"parameter {self.name}: a step needs both bounds and step > 0")

    @property
    def type(self) -> type:
        return type(self.default)

    @property
    def element_type(self) -> Optional[type]:
        if isinstance(self.default, list):
            return type(self.default[0]) if self.default else float
        return None

    def coerce(self, value: Any) -> Value:
        """Return ``value`` converted to this parameter's type, or raise ParamError."""
        t = self.type
        if t is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ("true", "false"):
                return value.lower() == "true"
            raise ParamError(f"{self.name} = {short_repr(value)} has the wrong type: expected true or false")
        if t is int:
            if isinstance(value, bool) or not isinstance(value, (int, str)):
                if isinstance(value, float) and value.is_integer():
                    return int(value)
                raise ParamError(f"{self.name} = {short_repr(value)} has the wrong type: expected an integer")
            try:
                return int(value)
            except ValueError:
                raise ParamError(f"{self.name} = {short_repr(value)} has the wrong type: expected an integer") from None
        if t is float:
            if isinstance(value, bool):
                raise ParamError(f"{self.name} = {short_repr(value)} has the wrong type: expected a number")
            try:
                return float(value)
            except (TypeError, ValueError):
                raise ParamError(f"{self.name} = {short_repr(value)} has the wrong type: expected a number") from None
            except OverflowError:  # an integer beyond 1.8e308 (it was a traceback)
                expected = self.range_text() if self.min is not None or self.max is not None else "a finite number"
                raise ParamError(f"{self.name} = {short_repr(value)} is out of range: expected {expected}") from None
        if t is str:
            if not isinstance(value, str):  # YAML 1.1 (--set, -p, params files) reads unquoted no/on/2020-01-01 as a bool / date
                hint = (" (YAML reads unquoted no, off, yes, on as a bool and 2020-01-01 as a date: quote it, 'no')"
                        if isinstance(value, (bool, _dt.date)) else "")
                raise ParamError(f"{self.name} = {short_repr(value)} has the wrong type: expected a string{hint}")
            return value
        if t is list:
            if isinstance(value, str):
                try:
                    value = yaml.safe_load(value)
                except (yaml.YAMLError, ValueError):  # ValueError: an integer of more than 4300 digits
                    pass
            if not isinstance(value, (list, tuple)):
                raise ParamError(f"{self.name} = {short_repr(value)} has the wrong type: expected a list")
            et = self.element_type or float
            sub = replace(self, default=et() if et is not str else "", choices=None, step=None)  # bounds: for messages
            return [sub.coerce(v) for v in value]
        raise ParamError(f"{self.name}: unsupported parameter type {t.__name__}")

    def check_range(self, value: Value, prefix: str = "") -> Optional[str]:
        """Reason string if ``value`` (already coerced) violates bounds or choices."""
        full = f"{prefix}{self.name}"
        if self.choices is not None and value not in self.choices:
            return f"{full} = {short_repr(value)} is not allowed: expected one of {', '.join(map(str, self.choices))}"
        values = value if isinstance(value, list) else [value]
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if v != v or v in (float("inf"), float("-inf")):
                return f"{full} = {short_repr(v)} is not finite: expected a finite number{self._unit_suffix()}"
            lo_bad = self.min is not None and (v <= self.min if self.min_exclusive else v < self.min)
            hi_bad = self.max is not None and (v >= self.max if self.max_exclusive else v > self.max)
            if lo_bad or hi_bad:
                return f"{full} = {short_repr(v)} is out of range: expected {self.range_text()}"
            if self.step is not None and not self._on_step(v):
                return f"{full} = {short_repr(v)} is not allowed: expected {self.range_text()}"
        return None

    def _on_step(self, v: float) -> bool:
        assert self.step is not None and self.min is not None
        k = round((v - self.min) / self.step)
        return math.isclose(self.min + k * self.step, v, rel_tol=1e-6, abs_tol=1e-12)

    def _allowed_steps(self) -> Optional[List[float]]:
        """The allowed values of a stepped parameter when there are at most 5 of them."""
        if self.step is None or self.min is None or self.max is None:
            return None
        n = int(math.floor((self.max - self.min) / self.step + 1e-9)) + 1
        return [self.min + k * self.step for k in range(n)] if n <= 5 else None

    def _unit_suffix(self) -> str:
        return f" {self.units}" if self.units else ""

    def range_text(self) -> str:
        allowed = self._allowed_steps()
        if allowed is not None:
            return f"{self.name} in {{{', '.join(f'{a:g}' for a in allowed)}}}{self._unit_suffix()}"
        if self.step is not None:
            return (f"{self.min:g} <= {self.name} <= {self.max:g}{self._unit_suffix()}, "
                    f"in steps of {self.step:g} from {self.min:g}")
        lo = "" if self.min is None else f"{self.min:g} {'<' if self.min_exclusive else '<='} "
        hi = "" if self.max is None else f" {'<' if self.max_exclusive else '<='} {self.max:g}"
        return f"{lo}{self.name}{hi}{self._unit_suffix()}"


@dataclass
class ParamTable:
    """A named group of :class:`ParamSpec` plus named cross-parameter checks.

    Parameters
    ----------
    section : str
        Group name: the node name, or the experiment section (``plant``, ``dob`` ...).
    specs : sequence of ParamSpec
    checks : sequence of callables
        Each takes the candidate value dict and returns a reason or None.
    """

    section: str
    specs: Sequence[ParamSpec]
    checks: Sequence[CrossCheck] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        self._by_name: Dict[str, ParamSpec] = {}
        for s in self.specs:
            if s.name in self._by_name:
                raise ValueError(f"parameter {self.section}.{s.name} declared twice")
            self._by_name[s.name] = s

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> ParamSpec:
        return self._by_name[name]

    def names(self) -> List[str]:
        return list(self._by_name)

    def defaults(self) -> Dict[str, Value]:
        return {s.name: (list(s.default) if isinstance(s.default, list) else s.default) for s in self.specs}

    def validate_one(self, name: str, value: Any) -> Optional[str]:
        """Reason if ``value`` is not acceptable for ``name`` alone, else None."""
        if name not in self._by_name:
            return f"{self.section}.{name} is not a parameter of {self.section}: expected one of {', '.join(self.names())}"
        try:
            v = self._by_name[name].coerce(value)
        except ParamError as e:
            return f"{self.section}.{e}"
        return self._by_name[name].check_range(v, prefix=f"{self.section}.")

    def validate(self, values: Mapping[str, Any]) -> List[str]:
        """All reasons ``values`` (a complete dict) is not acceptable."""
        reasons = [r for n, v in values.items() if (r := self.validate_one(n, v))]
        if reasons:
            return reasons
        for check in self.checks:
            r = check(values)
            if r:   # a public check's name says what it checks; a private one's (_q_dc_applies) is noise
                name = getattr(check, "__name__", "_")
                reasons.append(f"{self.section}: {name}: {r}" if name[:1] not in ("_", "<") else f"{self.section}: {r}")
        return reasons

    def resolve(self, overrides: Optional[Mapping[str, Any]] = None, base: Optional[Mapping[str, Any]] = None) -> Dict[str, Value]:
        """Defaults, then ``base``, then ``overrides``; coerced and validated.

        Raises
        ------
        ParamError
            With every reason, joined by "; ".
        """
        values: Dict[str, Any] = self.defaults()
        for src in (base or {}, overrides or {}):
            for n, v in src.items():
                r = self.validate_one(n, v)
                if r:
                    raise ParamError(r)
                values[n] = self._by_name[n].coerce(v)
        reasons = self.validate(values)
        if reasons:
            raise ParamError("; ".join(reasons))
        return values


def read_only(specs: Iterable[ParamSpec], names: Optional[Iterable[str]] = None, why: str = "") -> List[ParamSpec]:
    """``specs`` with those in ``names`` (every one if None) made read-only, ``why`` appended to their description.

    For a node that reads a parameter only at start (a core may still take it offline).

    >>> s = read_only([ParamSpec("a", 1.0, "gain"), ParamSpec("b", 2.0, "other")], ["a"], " (read at start)")
    >>> [(x.name, x.read_only, x.description) for x in s]
    [('a', True, 'gain (read at start)'), ('b', False, 'other')]
    """
    sel = None if names is None else set(names)
    return [replace(s, read_only=True, description=s.description + why) if sel is None or s.name in sel else s
            for s in specs]


def dataclass_from(cls: Any, values: Mapping[str, Any], prefix: str = "nominal.") -> Any:
    """An instance of the float dataclass ``cls`` with the fields found in ``values`` as
    ``<prefix><field>``; the others keep their defaults (the papers' tables).

    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class P:
    ...     K_s: float = 191.0
    ...     T_s: float = 1 / 450
    >>> dataclass_from(P, {"nominal.K_s": 200, "other.K_s": 1.0}).K_s
    200.0
    """
    d = asdict(cls())
    d.update({k: float(values[prefix + k]) for k in d if prefix + k in values})
    return cls(**d)


__all__ = ["ParamError", "ParamSpec", "ParamTable", "CrossCheck", "REPR_MAX", "short_repr", "did_you_mean", "read_only", "dataclass_from",
           "flatten", "load_params_file", "parse_set_args", "writable_dir", "writable_file", "write_file", "yaml_problem"]
