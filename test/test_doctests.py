"""Run the numpydoc examples of every module as tests, so that they stay true.

Every module of ``sea_control`` and ``sea_sim`` whose source holds an example (``>>>``) is
collected; until session 14 a fixed list left out two stale ones (contract, nodes.diag).
"""
import doctest
import importlib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _modules() -> list:
    out = []
    for pkg in ("sea_control", "sea_sim"):
        for f in sorted((REPO / pkg).rglob("*.py")):
            if "__pycache__" in f.parts or ">>>" not in f.read_text(encoding="utf-8"):
                continue
            rel = f.relative_to(REPO).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out.append(".".join(parts))
    return out


MODULES = _modules()


def test_examples_are_collected() -> None:
    assert len(MODULES) > 40 and "sea_control.contract" in MODULES and "sea_control.bagio" in MODULES, MODULES


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} docstring example(s) failed in {name}"
