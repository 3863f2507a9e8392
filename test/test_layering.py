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


def _learning_imports(path: Path) -> set[str]:
    """The ivrl_ros.learning modules a learning source file imports (relative imports resolved;
    imports inside functions included)."""
    module = ".".join(path.relative_to(LEARNING_DIR.parent.parent).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    package = package.removesuffix(".__init__")
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rsplit(".", 1)[0]
            mod = (base + ("." + node.module if node.module else "")) if node.level else node.module
            names = [f"{mod}.{a.name}" for a in node.names] + [mod]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        out |= {
            n.removesuffix(".__init__") for n in names if n in MODULES or n + ".__init__" in MODULES
        }
    return out - {module.removesuffix(".__init__")}


def test_learning_modules_import_no_circle() -> None:
    """The floors import downwards only: no chain of imports leads back to where it started
    (the learners registry is an explicit dict, not filled by the modules it imports)."""
    graph = {}
    for p in LEARNING_DIR.rglob("*.py"):
        name = ".".join(p.relative_to(LEARNING_DIR.parent.parent).with_suffix("").parts)
        graph[name.removesuffix(".__init__")] = _learning_imports(p)
    done: set[str] = set()

    def visit(node: str, path: tuple[str, ...]) -> None:
        assert node not in path, " -> ".join(path[path.index(node) :] + (node,))
        if node in done:
            return
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, path + (node,))
        done.add(node)

    for node in sorted(graph):
        visit(node, ())
    assert graph["ivrl_ros.learning.learners"] >= {"ivrl_ros.learning.learners.ivdac"}
