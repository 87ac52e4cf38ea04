"""What a node's ``--ros-args`` say: its params files, their sections and its ``-p`` values.

rcl applies ``--params-file`` and ``-p`` itself; the nodes read them again here for three things
rcl does not do:

- :func:`check_overrides` validates a node's section and its ``-p`` values against its
  :class:`~sea_control.params.ParamTable` before any parameter is declared, so a bad value exits
  with one line saying what, where and what was expected (rcl's own error names neither file nor
  range);
- :func:`prefer_command_line` makes ``-p`` win over the node's params-file section;
- :func:`node_section` gives another node's values from the same files (the dob checks its loop
  with the fsf_controller's gains, the gait trajectory reads the FSF's latency);
- :func:`typed_reason` says where a value rclpy refused for its type came from (``-p
  use_sim_time:=3``: rclpy's own exception named neither the source nor what was expected).

No rclpy import at module level: ``--help`` and the offline tools use it without ROS.
"""
from __future__ import annotations

from typing import Any, Collection, Dict, Iterator, List, Optional, Sequence, Tuple

from sea_control.params import ParamError, ParamSpec, ParamTable, load_params_file, short_repr, yaml_problem


def _ros_options(argv: Sequence[str]) -> Iterator[Tuple[str, str]]:
    """``(option, value)`` of each ``--params-file`` and ``-p``/``--param`` of the ``--ros-args`` part of ``argv``."""
    in_ros = False
    it = iter(list(argv))
    for a in it:
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a in ("--params-file", "-p", "--param"):
            yield a, next(it, "")


def params_files(argv: Sequence[str]) -> List[str]:
    """The ``--params-file`` paths of the ``--ros-args`` part of ``argv``, in order.

    >>> params_files(["x", "--ros-args", "--params-file", "a.yaml", "-p", "k:=1", "--", "--params-file", "b"])
    ['a.yaml']
    """
    return [v for a, v in _ros_options(argv) if a == "--params-file"]


def ros_args_overrides(argv: Sequence[str], node_name: str) -> Dict[str, Dict[str, Any]]:
    """``{'node': {...}, '**': {...}, '-p': {...}}`` from ``--params-file`` and ``-p`` in ``argv``.

    ``node``: the section of ``node_name`` in the params files (later files win), ``**``: the
    sections for every node, ``-p``: the command-line values (YAML syntax, as rcl reads them).
    Raises ParamError naming the file for an unreadable or malformed params file, and naming the
    argument for a ``-p`` without ``:=`` or with a value that is not valid YAML.

    >>> ros_args_overrides(["--ros-args", "-p", "K_k:=60"], "fsf_controller")["-p"]
    {'K_k': 60}
    """
    import yaml

    out: Dict[str, Dict[str, Any]] = {"node": {}, "**": {}, "-p": {}}
    for a, value in _ros_options(argv):
        if a == "--params-file":
            for sect, vals in load_params_file(value).items():
                if sect == node_name:
                    out["node"].update(vals)
                elif sect in ("**", "*"):
                    out["**"].update(vals)
        else:
            if ":=" not in value:
                raise ParamError(f"-p {short_repr(value)}: expected name:=value")
            k, v = value.split(":=", 1)
            try:
                out["-p"][k] = yaml.safe_load(v) if v else ""
            except yaml.YAMLError as e:  # one line, not PyYAML's trace (it was one, even with --help)
                raise ParamError(f"-p {short_repr(value)}: the value is not valid YAML: {yaml_problem(e)}: "
                                 "expected name:=<YAML value>") from None
            except ValueError as e:  # PyYAML's int() of more than 4300 digits
                raise ParamError(f"-p {short_repr(value)}: {str(e).split(':')[0]}: "
                                 "expected an integer of at most 4300 digits") from None
    return out


def node_section(argv: Sequence[str], node_name: str, keys: Optional[Collection[str]] = None) -> Dict[str, Any]:
    """Raw values of node ``node_name`` from the params files in ``argv``: ``/**`` first, then its
    own section; only ``keys`` when given. (Another node's ``-p`` values are not in this argv.)"""
    ov = ros_args_overrides(argv, node_name)
    out = dict(ov["**"])
    out.update(ov["node"])
    return out if keys is None else {k: v for k, v in out.items() if k in keys}


def prefer_command_line(node: Any, argv: Sequence[str]) -> None:
    """Make ``-p name:=value`` win over a params file's section for this node, as a user expects.

    rcl files ``-p`` under ``/**`` and lets a node-specific section of a ``--params-file`` win over
    it, whatever the order on the command line: ``fsf_controller --ros-args --params-file
    config/osl_testbed.yaml -p K_k:=60.0`` ran with the file's K_k = 50, silently. The values are
    the ones :func:`ros_args_overrides` parsed (and :func:`check_overrides` checked) from ``argv``;
    ``node`` is an ``rclpy.node.Node`` (its private ``_parameter_overrides`` are rewritten).
    """
    from rclpy.parameter import Parameter

    try:
        cli = ros_args_overrides(argv, node.get_name())["-p"]
    except ParamError:  # reported by check_overrides
        return
    for name, value in cli.items():
        try:
            node._parameter_overrides[name] = Parameter(name, value=value)
        except (TypeError, ValueError):  # a value rclpy cannot type (a mixed list): rcl's own override stays
            continue


def value_reason(name: str, table: ParamTable, k: str, v: Any, foreign: Sequence[ParamSpec] = ()) -> Optional[str]:
    """Why node ``name`` would refuse value ``v`` for ``k`` at start, or None: ``table``'s reason (unknown name,
    type, range), or for a name of ``foreign`` (:attr:`SeaNode.FOREIGN_SPECS`, another node's value in this
    node's section) that ``table`` lacks, that spec's type and range."""
    spec = next((s for s in foreign if s.name == k), None) if k not in table else None
    if spec is None:
        return table.validate_one(k, v)
    section = table.section   # as the table's own reasons name it (a renamed node relabels it, param_guard.relabel)
    try:
        return spec.check_range(spec.coerce(v), prefix=f"{section}.")
    except ParamError as e:
        return f"{section}.{e}"


#: What rcl types a value as, by its Python type after YAML parsing (the words of the node's messages).
_PY_TYPE_WORD = {bool: "a bool (true or false)", int: "an integer", float: "a double", str: "a string", list: "a list"}


def type_word(value: Any) -> str:
    """``"an integer"`` for ``3``: the words for ``value``'s type in a message (``"a mapping"`` for a dict).

    >>> type_word(True), type_word(3), type_word("yes please"), type_word([1])
    ('a bool (true or false)', 'an integer', 'a string', 'a list')
    """
    return _PY_TYPE_WORD.get(type(value), "a mapping" if isinstance(value, dict) else type(value).__name__)


def typed_reason(node_name: str, label: str, spec: ParamSpec, argv: Sequence[str]) -> Optional[str]:
    """Why a value of parameter ``spec`` in ``argv`` has a type rclpy refuses for it, or None.

    For parameters that rclpy declares before the node's own checks run (``use_sim_time``) or that
    a node declares first (a read-only ``model``): rcl types each value from its YAML text and rclpy
    refuses one of another type than the default's, so the check here is as strict (``'true'``
    quoted is a string). ``node_name``: the section the node reads (its name after remapping);
    ``label``: the node as its messages name it. Looked at in the order ``check_overrides`` takes:
    the ``/**`` section, the node's section, ``-p``.

    >>> typed_reason("dob", "dob", ParamSpec("use_sim_time", False, "sim"), ["--ros-args", "-p", "use_sim_time:=3"])
    '-p: dob.use_sim_time = 3 has the wrong type: expected a bool (true or false), got an integer'
    """
    try:
        ov = ros_args_overrides(argv, node_name)
    except ParamError:
        return None
    want = list if spec.type is list else spec.type
    for src, vals in (("params file /**", ov["**"]), ("params file", ov["node"]), ("-p", ov["-p"])):
        if spec.name not in vals:
            continue
        v = vals[spec.name]
        ok = isinstance(v, want) and not (want is int and isinstance(v, bool))
        if want is float and isinstance(v, int) and not isinstance(v, bool):
            ok = True   # an integer for a double: the node takes it as the double
        if not ok:
            return (f"{src}: {label}.{spec.name} = {short_repr(v)} has the wrong type: expected "
                    f"{_PY_TYPE_WORD[want]}, got {type_word(v)}")
    return None


def check_overrides(name: str, table: ParamTable, argv: Sequence[str], skip: Collection[str] = ("use_sim_time",),
                    foreign: Sequence[ParamSpec] = (), hint: Optional[str] = None) -> Dict[str, Dict[str, Any]]:
    """Validate the params-file section of node ``name`` and its ``-p`` values against ``table``.

    Names in ``skip`` and ``qos_overrides.*`` are not checked. ``foreign``: specs of
    parameters another node uses (:attr:`SeaNode.FOREIGN_SPECS`), checked for type and
    range when ``table`` lacks them. ``hint``: appended to the reason for a params-file
    name ``table`` does not have. The ``/**`` section's values are checked where ``table`` has
    the name (a shared file may hold other nodes' parameters there).
    Raises ParamError with the table's reason (unknown name, type, range) and where it came from;
    returns the :func:`ros_args_overrides` it checked.
    """
    ov = ros_args_overrides(argv, name)
    shared = {k: v for k, v in ov["**"].items() if k in table and k not in ov["node"]}
    for src, vals in (("params file /**", shared), ("params file", ov["node"]), ("-p", ov["-p"])):
        for k, v in vals.items():
            if k in skip or k.startswith("qos_overrides."):
                continue
            r = value_reason(name, table, k, v, foreign)
            if r and hint is not None and k not in table and src == "params file" and not any(s.name == k for s in foreign):
                r += hint
            if r:
                raise ParamError(f"{src}: {r}")
    return ov
