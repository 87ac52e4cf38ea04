"""No unused import, undefined name or dead assignment in the package, its tests and tools.

pyflakes reads the source without running it, so it also covers the bench scripts, the tools
and the launch files, which no other test imports. A name imported on purpose for others to
import from there (a re-export) carries ``# noqa: F401`` on its line, as flake8 spells it; only
the unused-import message is waived there.
"""
from __future__ import annotations

import ast
from pathlib import Path

from pyflakes import checker, messages

REPO = Path(__file__).resolve().parents[1]

#: Every directory of the repository that holds Python source (plus setup.py).
SOURCE_DIRS = ("sea_control", "sea_sim", "test", "bench", "tools", "launch")


def sources() -> list[Path]:
    files = [REPO / "setup.py"]
    for d in SOURCE_DIRS:
        files += sorted(p for p in (REPO / d).rglob("*.py") if "__pycache__" not in p.parts)
    return files


def problems(path: Path, text: str) -> list[str]:
    """pyflakes' findings in ``text`` (the source of ``path``) as ``file:line: message`` lines."""
    rel = path.relative_to(REPO) if path.is_relative_to(REPO) else path
    lines = text.splitlines()
    found = []
    reported = checker.Checker(ast.parse(text, filename=str(path)), filename=str(rel)).messages
    for m in sorted(reported, key=lambda m: (m.lineno, m.col)):
        line = lines[m.lineno - 1] if 0 < m.lineno <= len(lines) else ""
        if isinstance(m, messages.UnusedImport) and "noqa: F401" in line:
            continue
        found.append(f"{rel}:{m.lineno}: {m.message % m.message_args}")
    return found


def test_sources_are_clean() -> None:
    files = sources()
    assert len(files) > 100, f"found only {len(files)} source files under {REPO}"
    found = [p for f in files for p in problems(f, f.read_text(encoding="utf-8"))]
    assert not found, "pyflakes:\n" + "\n".join(found)


def test_the_check_can_fail() -> None:
    """An unused import, an unused local and an undefined name are each reported; noqa waives only the import."""
    src = "import os\nimport sys  # noqa: F401\n\ndef f():\n    x = 1\n    return y\n"
    found = problems(REPO / "probe.py", src)
    assert [s.split(": ", 1)[0] for s in found] == ["probe.py:1", "probe.py:5", "probe.py:6"], found
    assert "'os' imported but unused" in found[0]
    assert "undefined name 'y'" in found[2]
