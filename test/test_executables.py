"""The node executables are named once in setup.py (``NODES``); the early signal handlers of
``sea_control.nodes`` recognise the same names (``EXECUTABLES``). Both lists are checked here so
that a node added to one is not forgotten in the other (it would then start without the early
handlers, and a signal during its imports would end in a traceback)."""
from __future__ import annotations

import ast
import importlib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def setup_nodes(text: str) -> list[str]:
    """The literal ``NODES = [...]`` of a setup.py source."""
    for node in ast.parse(text).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "NODES" for t in node.targets):
            return list(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no NODES = [...] list")


def test_setup_nodes_are_the_early_signal_executables() -> None:
    from sea_control.nodes import EXECUTABLES

    nodes = setup_nodes((REPO / "setup.py").read_text(encoding="utf-8"))
    assert len(nodes) >= 7
    assert sorted(nodes) == sorted(EXECUTABLES), (nodes, EXECUTABLES)


def test_every_node_module_has_a_main() -> None:
    for name in setup_nodes((REPO / "setup.py").read_text(encoding="utf-8")):
        mod = importlib.import_module(f"sea_control.nodes.{name}")
        assert callable(getattr(mod, "main", None)), f"sea_control.nodes.{name} has no main()"


def test_the_check_can_fail() -> None:
    assert setup_nodes("X = 1\nNODES = ['a', 'b']\n") == ["a", "b"]
    try:
        setup_nodes("NODE = []\n")
    except AssertionError:
        pass
    else:
        raise AssertionError("a setup.py without NODES was accepted")
