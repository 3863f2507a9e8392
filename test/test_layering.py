"""The architecture stays visible: the learning core imports no ROS (sim/'s own check is in
test_sim_api.py). Checked both by importing every learning module in a fresh interpreter and by
reading the sources, so a lazily imported rclpy inside a function is caught too."""

from __future__ import annotations

import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import ivrl_ros.learning

LEARNING_DIR = Path(ivrl_ros.learning.__file__).parent
MODULES = sorted(f"ivrl_ros.learning.{m.name}" for m in pkgutil.iter_modules([str(LEARNING_DIR)]))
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
    offenders = [str(p) for p in LEARNING_DIR.glob("*.py") if ROS_IMPORT.search(p.read_text())]
    assert offenders == []
    assert len(MODULES) >= 8  # the check really read the package
