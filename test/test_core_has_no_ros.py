"""The core is plain numpy/scipy: no rclpy and no ROS message package, at import or lazily.

The design card keeps rclpy out of the control core, the simulated plants and the offline
experiments, so that they run (and ``sea_experiment`` works) without any ROS install. Both test
environments of ``make test`` now have the ROS wheels, so nothing else would notice a ROS import
creeping in; these two tests do:

- every ``import`` / ``from ... import`` statement in those packages, also inside functions,
  is read from the source (AST), and a ROS one fails the test with its file and line;
- every module of those packages is imported in a fresh interpreter in which importing rclpy,
  rosidl or a message package raises, so an indirect import (through a helper module) fails too.
"""
from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: Packages and modules that must not touch ROS (the design card's "Core", plants, experiments).
CORE_DIRS = ("sea_control/core", "sea_sim", "sea_control/experiments")
CORE_FILES = ("sea_control/params.py", "sea_control/jsonsafe.py", "sea_control/share.py")

#: Top-level import names that mean ROS: the client library, its middleware, and the message
#: packages the nodes use (``*_msgs`` and ``*_interfaces`` catch the rest).
ROS_NAMES = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rmw", "rpyutils", "ament_index_python")


def is_ros(name: str) -> bool:
    """True if the top-level package of ``name`` is a ROS one (``rclpy.node``, ``sensor_msgs.msg``)."""
    top = name.split(".")[0]
    return top in ROS_NAMES or top.endswith("_msgs") or top.endswith("_interfaces")


def core_sources() -> list[Path]:
    files = [REPO / f for f in CORE_FILES]
    for d in CORE_DIRS:
        files += sorted((REPO / d).rglob("*.py"))
    return files


def ros_imports(path: Path, root: Path = REPO) -> list[str]:
    """``file:line: statement`` for every ROS import in ``path`` (any nesting level)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for n in names:
            if is_ros(n):
                found.append(f"{path.relative_to(root)}:{node.lineno}: imports {n}")
    return found


def test_no_ros_import_statement_in_the_core() -> None:
    files = core_sources()
    assert len(files) > 40, [str(f) for f in files]  # the globs found the packages
    found = [hit for f in files for hit in ros_imports(f)]
    assert not found, "the core must not import ROS:\n" + "\n".join(found)


def test_ros_names() -> None:
    assert [is_ros(n) for n in ("rclpy.node", "sensor_msgs.msg", "rcl_interfaces", "numpy", "rosbags", "mcap")] == \
        [True, True, True, False, False, False]


def test_the_detector_finds_a_lazy_ros_import(tmp_path: Path) -> None:
    """The AST check is able to fail: a function-local ``from rclpy...`` is reported."""
    bad = tmp_path / "lazy.py"
    bad.write_text("import numpy\ndef f():\n    from rclpy.node import Node\n    import std_msgs.msg\n    return Node\n")
    assert ros_imports(bad, tmp_path) == ["lazy.py:3: imports rclpy.node", "lazy.py:4: imports std_msgs.msg"]


_BLOCKED_IMPORT = textwrap.dedent("""
    import importlib, importlib.abc, sys
    sys.path.insert(0, {repo!r})
    sys.path.insert(0, {test_dir!r})
    from test_core_has_no_ros import is_ros

    class NoRos(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if is_ros(name):
                raise ImportError(f"ROS import {{name!r}} blocked: the core must run without ROS")
            return None

    sys.meta_path.insert(0, NoRos())
    bad = []
    for mod in {modules!r}:
        try:
            importlib.import_module(mod)
        except ImportError as e:
            bad.append(f"{{mod}}: {{e}}")
    leaked = sorted(m for m in sys.modules if is_ros(m))
    print("\\n".join(bad + [f"loaded anyway: {{m}}" for m in leaked]))
    sys.exit(1 if bad or leaked else 0)
""")


def _module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def run_blocked(modules: list[str]) -> subprocess.CompletedProcess:
    code = _BLOCKED_IMPORT.format(repo=str(REPO), test_dir=str(REPO / "test"), modules=modules)
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)


def test_every_core_module_imports_with_ros_blocked() -> None:
    modules = [_module_name(p) for p in core_sources()]
    r = run_blocked(modules)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_blocker_stops_a_node_module() -> None:
    """The blocked interpreter is able to fail: a node module (it imports rclpy) is refused."""
    r = run_blocked(["sea_control.nodes.base"])
    assert r.returncode == 1 and "sea_control.nodes.base: ROS import 'rclpy" in r.stdout, r.stdout + r.stderr
