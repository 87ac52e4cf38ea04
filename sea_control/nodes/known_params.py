"""The parameters some sea_control node declares, and the ``/**`` names none does.

A params file's ``/**`` section (ROS's wildcard) applies to every node, so each node takes from
it only the names of its own table and leaves the others to the nodes they belong to. A name no
node declares (a typo, ``q_cuttoff_hz``) was therefore ignored by all of them, silently.
:func:`unknown_shared` finds such names; every node (:class:`~sea_control.nodes.base.SeaNode`,
the recorder) logs each as a warning naming the file, with the closest name any node declares
(:func:`warn_unknown_shared`). Not a failure: the file may be meant for other nodes too. rclpy's
own parameters (``use_sim_time``, ``qos_overrides.*``) are known.

:func:`all_node_param_names` builds every node's table offline (each executable of
:data:`sea_control.nodes.EXECUTABLES`, for every value of the read-only switches its table
depends on: ``model``, ``trajectory``). That imports every node module, 1-3 s on this machine,
which a node that lacks a shipped file's ``/**`` names (the recorder, ``nominal.*``) would pay
at every start; so the names are also written out, :data:`~sea_control.nodes.node_param_names.NAMES`
(``python -m sea_control.nodes.known_params`` writes the module again; test_param_messages.py
checks that it is up to date); the nodes read only that list (a ``/**`` typo built every table at
each start until the session-19 review). A user's plant adapter's names (``plant_sim.adapter``) are
in no list: plant_sim knows them as its own, the other nodes warn of them in a ``/**`` section.
"""
from __future__ import annotations

import functools
import importlib
from typing import Any, Collection, Dict, FrozenSet, List, Sequence, Tuple

from sea_control.nodes.cli_args import params_files
from sea_control.nodes.param_guard import is_ros_own
from sea_control.params import ParamError, did_you_mean, load_params_file


def _table_names(cls: Any) -> set:
    """The names of every table node class ``cls`` builds, over all values of the switches it reads."""
    from sea_control.nodes.runner import offline_table

    names: set = {s.name for s in getattr(cls, "FOREIGN_SPECS", ())}
    todo: List[Dict[str, Any]] = [{}]
    done: List[Dict[str, Any]] = []
    while todo:
        early = todo.pop()
        done.append(early)
        switches: List[Any] = []
        names |= set(offline_table(cls, early, switches).names())
        for spec, _v in switches:
            for choice in spec.choices or ():
                other = {**early, spec.name: choice}
                if other not in done and other not in todo:
                    todo.append(other)
    return names


@functools.lru_cache(maxsize=1)
def all_node_param_names() -> FrozenSet[str]:
    """Every parameter name some sea_control node declares (any model, trajectory), the common ones included."""
    from sea_control.nodes import EXECUTABLES, node_class
    from sea_control.nodes.base import COMMON_SPECS, SeaNode

    names = {s.name for s in COMMON_SPECS}
    for exe in EXECUTABLES:
        cls = node_class(exe)
        if isinstance(cls, type) and issubclass(cls, SeaNode):
            names |= _table_names(cls)
        else:  # the recorder: not a SeaNode, its module's TABLE
            names |= set(importlib.import_module(f"sea_control.nodes.{exe}").TABLE.names())
    return frozenset(names)


def _declared(name: str, own: Collection[str]) -> bool:
    """True if ``name`` is ``own``, rclpy's, or some node's: the written-out names, which
    test_param_messages keeps equal to :func:`all_node_param_names` (building every table would cost a
    node 1-3 s at each start with a ``/**`` typo)."""
    from sea_control.nodes.node_param_names import NAMES

    return name in own or is_ros_own(name) or name in NAMES


def unknown_shared(argv: Sequence[str], own: Collection[str]) -> List[Tuple[str, str]]:
    """``(params file, name)`` of each ``/**`` name of the params files in ``argv`` that no sea_control
    node declares. ``own``: the asking node's names (known without building the other tables). A file
    that cannot be read is skipped: the node's own check reports it."""
    out: List[Tuple[str, str]] = []
    for path in params_files(argv):
        try:
            doc = load_params_file(path)
        except ParamError:
            continue
        for sect in ("**", "*"):
            for name in doc.get(sect, {}):
                if not _declared(name, own):
                    out.append((path, name))
    return out


def warn_unknown_shared(node: Any, argv: Sequence[str], own: Collection[str]) -> List[str]:
    """Log a warning on ``node`` for each name of :func:`unknown_shared`; the warnings."""
    from sea_control.nodes.node_param_names import NAMES

    msgs = [f"params file {path}: /** sets {name}, which no sea_control node declares"
            f"{did_you_mean(name, sorted(NAMES))}: ignored (a /** value applies to each node "
            "that declares the name; see NODE --help)" for path, name in unknown_shared(argv, own)]
    for m in msgs:
        node.get_logger().warning(m)
    return msgs


def names_module() -> str:
    """The text of :mod:`sea_control.nodes.node_param_names` for :func:`all_node_param_names` as it is now."""
    import textwrap

    body = textwrap.fill(" ".join(sorted(all_node_param_names())), 100)
    return ('"""Every parameter name some sea_control node declares (any model, trajectory), for\n'
            ':mod:`sea_control.nodes.known_params`. Written by ``python -m sea_control.nodes.known_params``:\n'
            'do not edit; test_param_messages.py fails when a table changed and this was not written again."""\n'
            f'NAMES = frozenset("""\n{body}\n""".split())\n')


if __name__ == "__main__":
    import sys
    from pathlib import Path

    if sys.argv[1:]:  # --help must not rewrite the module
        print("usage: python -m sea_control.nodes.known_params\n  writes sea_control/nodes/node_param_names.py from the "
              "nodes' parameter tables; takes no arguments", file=sys.stdout if sys.argv[1:] in (["-h"], ["--help"]) else sys.stderr)
        sys.exit(0 if sys.argv[1:] in (["-h"], ["--help"]) else 2)

    target = Path(__file__).with_name("node_param_names.py")
    target.write_text(names_module())
    print(f"wrote {len(all_node_param_names())} names to {target}")
