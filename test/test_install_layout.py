"""The install is laid out the way a ROS 2 install expects, so `ros2 run ivrl_ros <exe>` works.

`ros2 run pkg exe` = get_package_prefix(pkg), then the executable file named exe under
<prefix>/lib/pkg/, run with the remaining arguments. We do exactly that here.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

EXECUTABLES = [
    "agent_node",
    "arena_node",
    "central_trainer",
    "team",
    "ivrl_train",
    "ivrl_arena_demo",
    "ivrl_export",
    "ivrl_record",
    "ivrl_replay",
]


def ros2_run_path(package: str, executable: str) -> Path:
    """Resolve an executable the way `ros2 run` does (ros2run.api.get_executable_path)."""
    base = Path(get_package_prefix(package)) / "lib" / package
    for dirpath, _dirs, files in os.walk(base):
        if executable in files:
            path = Path(dirpath) / executable
            if os.access(path, os.X_OK):
                return path
    raise FileNotFoundError(f"no executable {executable!r} under {base}")


def test_ament_index_marker_and_package_xml() -> None:
    prefix = Path(get_package_prefix("ivrl_ros"))
    assert (prefix / "share/ament_index/resource_index/packages/ivrl_ros").is_file()
    share = Path(get_package_share_directory("ivrl_ros"))
    assert "<name>ivrl_ros</name>" in (share / "package.xml").read_text()


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_ros2_run_finds_and_runs_executable(executable: str) -> None:
    path = ros2_run_path("ivrl_ros", executable)
    done = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "usage" in done.stdout.lower(), done.stdout
