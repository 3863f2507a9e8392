"""The architecture stays visible: the learning core imports no ROS (sim/'s own check is in
test_sim_api.py). Checked both by importing every learning module in a fresh interpreter and by
reading the sources, so a lazily imported rclpy inside a function is caught too."""

from __future__ import annotations

import ast
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import ivrl_ros.learning

LEARNING_DIR = Path(ivrl_ros.learning.__file__).parent
MODULES = sorted(
    m.name for m in pkgutil.walk_packages([str(LEARNING_DIR)], prefix="ivrl_ros.learning.")
)
ROS_IMPORT = re.compile(
    r"^\s*(import|from)\s+(rclpy|std_msgs|geometry_msgs|nav_msgs|rosgraph_msgs|"
    r"visualization_msgs|ament_index_python|ivrl_ros\.nodes)\b",
    re.M,
)


def test_learning_modules_import_without_ros() -> None:
    code = (
        "import importlib, sys\n"
        f"for m in {MODULES!r}: importlib.import_module(m)\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs')\n"
        "       or m.startswith('ivrl_ros.nodes')]\n"
        "print(bad); sys.exit(bool(bad))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_learning_sources_have_no_ros_imports() -> None:
    offenders = [str(p) for p in LEARNING_DIR.rglob("*.py") if ROS_IMPORT.search(p.read_text())]
    assert offenders == []
    assert len(MODULES) >= 8  # the check really read the package
    assert {"ivrl_ros.learning.learners.ivdac", "ivrl_ros.learning.deploy.onnx_policy"} <= set(
        MODULES
    )  # and its wings


def _import_nodes(tree: ast.AST, lazy: bool):
    """The import statements of a module: all of them (``lazy``), or those that run when it is
    imported (not inside a function)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        if lazy or not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            stack.extend(ast.iter_child_nodes(node))


def _learning_imports(path: Path, lazy: bool) -> set[str]:
    """The ivrl_ros.learning modules a learning source file imports (relative imports
    resolved; with ``lazy`` also the imports inside functions)."""
    module = ".".join(path.relative_to(LEARNING_DIR.parent.parent).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    package = package.removesuffix(".__init__")
    out = set()
    for node in _import_nodes(ast.parse(path.read_text()), lazy):
        if isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rsplit(".", 1)[0]
            mod = (base + ("." + node.module if node.module else "")) if node.level else node.module
            names = [f"{mod}.{a.name}" for a in node.names] + [mod]
        else:
            names = [a.name for a in node.names]
        out |= {
            n.removesuffix(".__init__") for n in names if n in MODULES or n + ".__init__" in MODULES
        }
    return out - {module.removesuffix(".__init__")}


def _circles(lazy: bool) -> list[tuple[str, ...]]:
    """Every chain of learning-module imports that leads back to where it started."""
    graph = {}
    for p in LEARNING_DIR.rglob("*.py"):
        name = ".".join(p.relative_to(LEARNING_DIR.parent.parent).with_suffix("").parts)
        graph[name.removesuffix(".__init__")] = _learning_imports(p, lazy)
    found, done = [], set()

    def visit(node: str, path: tuple[str, ...]) -> None:
        if node in path:
            found.append(path[path.index(node) :] + (node,))
            return
        if node in done:
            return
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, path + (node,))
        done.add(node)

    for node in sorted(graph):
        visit(node, ())
    return found


def test_learning_modules_import_no_circle() -> None:
    """The floors import downwards only: no import chain leads back to where it started, and
    none through the learners, the deployment wing or the configs even with the imports inside
    functions (the learners registry is an explicit dict, not filled by the modules it imports;
    the one lazy circle left is train's entry points delegating to train_cli)."""
    assert _circles(lazy=False) == []
    wings = ("ivrl_ros.learning.learners", "ivrl_ros.learning.deploy", "ivrl_ros.learning.algo")
    assert [c for c in _circles(lazy=True) if any(m.startswith(wings) for m in c)] == []
    registry = LEARNING_DIR / "learners" / "__init__.py"
    assert "ivrl_ros.learning.learners.ivdac" in _learning_imports(registry, lazy=False)
