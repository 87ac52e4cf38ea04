"""Params files, ``--set`` arguments and output paths, for :mod:`sea_control.params`.

ROS 2 params files (``node: {ros__parameters: {...}}``) read into flat
``{node: {param: value}}``, ``section.param=value`` arguments parsed by section,
and the checks of an output directory or file made before a long computation.
Every refusal is a :class:`~sea_control.params.ParamError` or a reason string
saying what, where and what was expected. The names are re-exported by
:mod:`sea_control.params`. No rclpy import.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, Iterable, Mapping, Optional, Union

import yaml

from sea_control.param_errors import ParamError, short_repr


def yaml_problem(e: yaml.YAMLError) -> str:
    """PyYAML's error in one line: ``problem (context)`` without the marks (its text spans several lines).

    >>> try:
    ...     yaml.safe_load("[1,2")
    ... except yaml.YAMLError as e:
    ...     print(yaml_problem(e))
    expected ',' or ']', but got '<stream end>' (while parsing a flow sequence)
    """
    what = getattr(e, "problem", None) or " ".join(str(e).split())
    ctx = getattr(e, "context", None)
    return what + (f" ({ctx})" if ctx else "")


def flatten(d: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """Flatten nested dicts with dots, as ROS 2 params files do."""
    out: Dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_params_file(path: Union[str, Path]) -> Dict[str, Dict[str, Any]]:
    """Read a ROS 2 params file into ``{node_name: {param: value}}`` (flattened).

    Accepts the standard layout ``node: {ros__parameters: {...}}`` (``/**`` for
    every node). Raises ParamError naming the file when it is not of that form.
    """
    if str(path) == "":
        raise ParamError("params file: no path given: expected --params-file FILE.yaml")
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParamError(f"params file {path} does not exist") from None
    except IsADirectoryError:
        raise ParamError(f"params file {path} is a directory: expected a YAML file") from None
    except PermissionError:
        raise ParamError(f"params file {path} is not readable (permission denied)") from None
    except UnicodeDecodeError as e:
        raise ParamError(f"params file {path} is not UTF-8 text (byte {e.start}): expected a YAML file") from None
    except yaml.YAMLError as e:   # one line: where, and PyYAML's problem (its text spans several lines)
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ParamError(f"params file {path} is not valid YAML{where}: {yaml_problem(e)}"
                         ": expected a ROS 2 params file (node: {ros__parameters: {...}})") from None
    if doc is None:
        raise ParamError(f"params file {path} is empty: expected a mapping of node names to {{ros__parameters: ...}}")
    if not isinstance(doc, Mapping):
        raise ParamError(f"params file {path}: expected a mapping of node names to {{ros__parameters: ...}}")
    out: Dict[str, Dict[str, Any]] = {}
    for node, body in doc.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ParamError(f"params file {path}: node '{node}' has no 'ros__parameters' mapping")
        params = body["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ParamError(f"params file {path}: '{node}.ros__parameters' must be a mapping")
        out[str(node).lstrip("/")] = flatten(params)
    return out


def parse_set_args(items: Iterable[str]) -> Dict[str, Dict[str, Any]]:
    """Parse ``section.param=value`` strings (values in YAML syntax) by section.

    Raises ParamError for an item without ``=`` or without a section.
    """
    out: Dict[str, Dict[str, Any]] = {}
    for item in items:
        if "=" not in item:
            raise ParamError(f"--set {short_repr(item)}: expected section.param=value")
        key, raw = item.split("=", 1)
        if "." not in key:
            raise ParamError(f"--set {short_repr(item)}: expected section.param=value (no section in {short_repr(key)})")
        section, name = key.split(".", 1)
        try:
            value = yaml.safe_load(raw) if raw != "" else ""
        except (yaml.YAMLError, ValueError):  # ValueError: an integer of more than 4300 digits
            value = raw
        out.setdefault(section, {})[name] = value
    return out


def writable_dir(path: Union[str, Path]) -> Optional[str]:
    """Why output directory ``path`` could not be created or written, or None if it can.

    Nothing is created: an existing ``path`` must be a writable directory, and otherwise its
    nearest existing ancestor must be one (the caller creates the directory when it writes).

    >>> writable_dir("/proc/no/such/dir") is not None, writable_dir("/tmp/" + "a" * 300)
    (True, 'cannot be used: File name too long')
    """
    p = Path(path).absolute()
    try:  # OSError: e.g. a component longer than NAME_MAX (it was a traceback from exists())
        if p.exists():
            if not p.is_dir():
                return "exists and is not a directory: expected a directory to write into"
            return None if os.access(p, os.W_OK | os.X_OK) else "is not writable (permission denied)"
        anc = p.parent
        while not anc.exists():
            anc = anc.parent
        if not anc.is_dir():
            return f"cannot be created: {anc} is not a directory"
        if not os.access(anc, os.W_OK | os.X_OK):
            return f"cannot be created: {anc} is not writable (permission denied)"
        if anc.resolve().is_relative_to(Path("/proc")) or anc.resolve().is_relative_to(Path("/sys")):
            return f"cannot be created under {anc}: a kernel file system"
    except OSError as e:
        return f"cannot be used: {e.strerror or e}"
    return None


def write_file(path: Union[str, Path], text: str) -> Optional[str]:
    """Write ``text`` to file ``path``, its directory created; why that failed (the OS's reason: a full
    disk, a path changed since :func:`writable_file` checked it), or None.

    >>> write_file("/proc/no/such/file.json", "{}")
    'No such file or directory'
    """
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text)
    except OSError as e:
        return e.strerror or str(e)
    return None


def writable_file(path: Union[str, Path]) -> Optional[str]:
    """Why output file ``path`` could not be written, or None if it can (checked before a long computation).

    >>> writable_file("/tmp"), writable_file(""), writable_file("/proc/no/such/file.json") is not None
    ('is a directory: expected a file name', 'is empty: expected a file name', True)
    """
    if str(path) == "":
        return "is empty: expected a file name"
    try:
        if Path(path).is_dir():
            return "is a directory: expected a file name"
    except OSError as e:
        return f"cannot be used: {e.strerror or e}"
    err = writable_dir(Path(path).absolute().parent)
    return None if err is None else f"its directory {Path(path).absolute().parent} {err}"
