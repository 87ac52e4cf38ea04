"""The parameter changes a node refuses before rclpy does, and the name its messages give the node.

:class:`GuardedParams` is mixed into an ``rclpy.node.Node`` that has a
:class:`~sea_control.params.ParamTable` (:class:`~sea_control.nodes.base.SeaNode`, the
recorder's node): a runtime change that rclpy's descriptor checks would refuse (read-only,
wrong type, an undeclared name) is refused first, with the table's reason, so that the caller
(``ros2 param set``, the ``set_parameters`` services) reads what, where and what to do instead
of rclpy's generic "Trying to set a read-only parameter". rclpy's own parameters
(:data:`ROS_SPECS`: ``use_sim_time``, ...) get the same type check.

A node started under another name (``-r __node:=my_dob``) is named as it runs: the table's
section (``dob``) in a reason becomes the node's fully qualified name (``/my_dob``), and the
reason says once which table the node uses (:func:`relabel`). A node under its own name keeps
the section's name, as before.
"""
from __future__ import annotations

import re
from typing import Any, Collection, List, Optional

from rclpy.parameter import Parameter
from rcl_interfaces.msg import ParameterType, SetParametersResult

from sea_control.params import ParamSpec, ParamTable, did_you_mean, short_repr

#: The parameters rclpy declares on every node itself (checked for their type, never declared by a table).
ROS_SPECS = (
    ParamSpec("use_sim_time", False, "take the time from /clock (rclpy's own parameter)"),
    ParamSpec("start_type_description_service", True, "start the ~/get_type_description service (rclpy's own parameter)",
              read_only=True),
)
_ROS = {s.name: s for s in ROS_SPECS}

PTYPE = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER, float: ParameterType.PARAMETER_DOUBLE,
         str: ParameterType.PARAMETER_STRING}
ATYPE = {bool: ParameterType.PARAMETER_BOOL_ARRAY, int: ParameterType.PARAMETER_INTEGER_ARRAY,
         float: ParameterType.PARAMETER_DOUBLE_ARRAY, str: ParameterType.PARAMETER_STRING_ARRAY}
TYPE_WORD = {ParameterType.PARAMETER_BOOL: "a bool (true or false)", ParameterType.PARAMETER_INTEGER: "an integer",
             ParameterType.PARAMETER_DOUBLE: "a double", ParameterType.PARAMETER_STRING: "a string",
             ParameterType.PARAMETER_BOOL_ARRAY: "a list of bools", ParameterType.PARAMETER_INTEGER_ARRAY: "a list of integers",
             ParameterType.PARAMETER_DOUBLE_ARRAY: "a list of doubles", ParameterType.PARAMETER_STRING_ARRAY: "a list of strings",
             ParameterType.PARAMETER_BYTE_ARRAY: "a byte array"}


def is_ros_own(name: str) -> bool:
    """True for a parameter of rclpy/rcl rather than of a table (``use_sim_time``, ``qos_overrides.*``)."""
    return name in _ROS or name.startswith("qos_overrides.")


def ptype(spec: ParamSpec) -> int:
    """The ROS ``ParameterType`` of one table entry."""
    return ATYPE[spec.element_type or float] if spec.type is list else PTYPE[spec.type]


def node_label(node: Any, section: str) -> str:
    """How messages name ``node``, whose table is ``section``: ``section`` when the node runs under that
    name in the root namespace, else its fully qualified name (``/my_dob``, ``/robot1/dob``)."""
    fq = node.get_fully_qualified_name()
    return section if fq == "/" + section else fq


def relabel(text: str, section: str, label: str, names: Collection[str] = ()) -> str:
    """``text`` with the table's ``section`` as a name (``dob.f_q_hz``, ``dob: ...``, ``of dob:``) replaced
    by the node's ``label``, and once, at the end, which table that node uses; ``text`` itself when they are
    the same. The executable's name (``see dob --help``) and paths (``config/dob.yaml``) stay, and so does
    a parameter name of the table (``names``) that begins with the section: the RFSEA dob's own
    ``dob.f_c_hz`` (in ``expected 0.05 <= dob.f_c_hz <= 200 Hz``) is not the node's ``f_c_hz``.

    >>> relabel("-p: dob.f_q_hz = 500.0 is out of range: expected 0.1 <= f_q_hz <= 200 Hz", "dob", "/my_dob")
    '-p: /my_dob.f_q_hz = 500.0 is out of range: expected 0.1 <= f_q_hz <= 200 Hz (node /my_dob uses the dob parameter table)'
    >>> relabel("dob.x is not a parameter of dob: see dob --help", "dob", "dob")
    'dob.x is not a parameter of dob: see dob --help'
    >>> relabel("dob.dob.f_c_hz = 500.0 is out of range: expected 0.05 <= dob.f_c_hz <= 200 Hz", "dob", "/my_dob",
    ...         ["dob.f_c_hz"])
    '/my_dob.dob.f_c_hz = 500.0 is out of range: expected 0.05 <= dob.f_c_hz <= 200 Hz (node /my_dob uses the dob parameter table)'
    """
    if label == section:
        return text
    own = set(names)

    def sub(m: "re.Match[str]") -> str:   # the dotted name that starts here: a table's own name stays
        token = re.match(r"[\w.]*", text[m.start():]).group(0).rstrip(".")  # type: ignore[union-attr]
        return m.group(0) if token in own else label

    out = re.sub(rf"(?<![\w./'\"-]){re.escape(section)}(?=[.:])", sub, text)
    return f"{out} (node {label} uses the {section} parameter table)"


class GuardedParams:
    """Mixin (before ``rclpy.node.Node``) refusing a runtime change with the table's reason.

    The class using it has ``NODE_NAME`` (its table's section), ``table`` (a ParamTable) and
    ``label`` (:func:`node_label`), and may override :meth:`read_only_reason` and
    :meth:`count_rejected`.
    """

    NODE_NAME = "sea_node"
    table: ParamTable
    label: str

    def read_only_reason(self, name: str) -> str:
        """Why a runtime change of the read-only parameter ``name`` is refused (the answer to the caller,
        logged and counted). Subclasses may say why."""
        return f"{self.NODE_NAME}.{name} is read-only: set it in the params file before start"

    def count_rejected(self, reason: str) -> None:
        """Count a refused change (a node's ``rejected_parameter`` fault); nothing here."""

    def relabel(self, text: str) -> str:
        """:func:`relabel` for this node."""
        table = getattr(self, "table", None)   # not yet built when rclpy refused its own parameter
        return relabel(text, self.NODE_NAME, getattr(self, "label", self.NODE_NAME), table.names() if table is not None else ())

    def refuse(self, reasons: List[str]) -> SetParametersResult:
        """The refusal of a change for ``reasons``: relabelled, counted, logged as a warning."""
        reason = self.relabel("; ".join(reasons))
        self.count_rejected(reason)
        self.get_logger().warning(f"rejected parameter change: {reason}")  # type: ignore[attr-defined]
        return SetParametersResult(successful=False, reason=reason)

    def set_parameters_atomically(self, parameter_list: List[Parameter]) -> SetParametersResult:
        """rclpy's, but an integer for a double parameter is taken (:meth:`_int_as_double`), and a change
        that rclpy's descriptor checks would refuse (read-only, wrong type, out of range, undeclared) is
        refused here first, with the table's reason: the caller (``ros2 param set``, the
        ``set_parameters`` services, :meth:`set_parameters`) reads what and why instead of rclpy's
        generic "Trying to set a read-only parameter". The refusal is logged and counted; nothing changes."""
        parameter_list = [self._int_as_double(p) for p in parameter_list]
        has = self.has_parameter  # type: ignore[attr-defined]
        reasons = [self._undeclared_reason(p.name) for p in parameter_list
                   if p.name not in self.table and not has(p.name)]  # rclpy: "...undeclared parameter(s): []"
        reasons += [r for p in parameter_list if (p.name in self.table or p.name in _ROS) and (r := self._static_reason(p))]
        if reasons:
            return self.refuse(reasons)
        return super().set_parameters_atomically(parameter_list)  # type: ignore[misc]

    def set_parameters(self, parameter_list: List[Parameter]) -> List[SetParametersResult]:
        """rclpy's (each parameter on its own), through :meth:`set_parameters_atomically`."""
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def _int_as_double(self, p: Parameter) -> Parameter:
        """An integer (array) for one of the table's double (array) parameters, as a double (array):
        ``ros2 param set /fsf_controller K_k 60`` and ``-p K_k:=60`` send an integer, which rclpy
        refuses for a double ("Wrong parameter type"). The conversion is exact; anything else is left
        to :meth:`_static_reason`."""
        spec = self.table[p.name] if p.name in self.table else None
        if spec is None:
            return p
        if spec.type is float and p.type_ == Parameter.Type.INTEGER:
            return Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        if spec.type is list and spec.element_type is float and p.type_ == Parameter.Type.INTEGER_ARRAY:
            return Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in p.value])
        return p

    def _undeclared_reason(self, name: str) -> str:
        return (f"{self.NODE_NAME}.{name} is not a parameter of {getattr(self, 'label', self.NODE_NAME)}"
                + did_you_mean(name, self.table.names()) + f": see {self.NODE_NAME} --help")

    def _static_reason(self, p: Parameter) -> Optional[str]:
        """Why parameter ``p`` (of the table or of :data:`ROS_SPECS`) cannot take its new value whatever the
        others are, or None."""
        own = p.name in self.table
        spec = self.table[p.name] if own else _ROS[p.name]
        if spec.read_only:
            return self.read_only_reason(p.name) if own else (
                f"{self.NODE_NAME}.{p.name} is read-only (rclpy's own parameter): set it with -p {p.name}:=... "
                "or in the params file before start")
        want = ptype(spec)
        value = p.value.tolist() if hasattr(p.value, "tolist") else list(p.value) if isinstance(p.value, (list, tuple)) else p.value
        if p.type_ == Parameter.Type.NOT_SET:
            return f"{self.NODE_NAME}.{p.name} cannot be unset: expected a value ({TYPE_WORD[want]})"
        if p.type_.value != want:
            return (f"{self.NODE_NAME}.{p.name} = {short_repr(value)} has the wrong type: expected {TYPE_WORD[want]}, "
                    f"got {TYPE_WORD.get(p.type_.value, p.type_.name.lower())}")
        return self.table.validate_one(p.name, value) if own else None
