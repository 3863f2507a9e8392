"""Helpers for the CLI tests: run the installed executables (``<prefix>/lib/ivrl_ros/<exe>``, what
``ros2 run`` runs) as subprocesses and check their one-line errors. Imported as
``from cli_helpers import ...`` (pytest puts ``test/`` on the path)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from ivrl_ros.nodes.procs import ros_env, unique_domain_id

#: the run budget of a training test: a few seconds
TINY = [
    "--set",
    "total_env_steps=100",
    "--set",
    "eval_every=100",
    "--set",
    "eval_episodes=2",
    "--set",
    "batch_episodes=2",
    "--set",
    "log_every=100",
    "--set",
    "checkpoint_every=100",
    "--set",
    "progress=false",
]


def exe(name: str) -> str:
    """The installed executable ``name`` (scripts/setup.sh puts them in lib/ivrl_ros/)."""
    path = Path(get_package_prefix("ivrl_ros")) / "lib" / "ivrl_ros" / name
    assert os.access(path, os.X_OK), f"{path} missing: run bash scripts/setup.sh"
    return str(path)


def run(name: str, *args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run executable ``name`` with ``args`` in ``cwd`` (own ROS domain), output captured."""
    env = ros_env(unique_domain_id(), dict(os.environ, OMP_NUM_THREADS="1"))
    return subprocess.run(
        [exe(name), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


def assert_one_line_error(p: subprocess.CompletedProcess, *hints: str, status: int = 2) -> str:
    """Exit ``status``, no traceback, stderr one line holding every hint; returns that line."""
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == status, (p.returncode, p.stderr)
    assert len(err.splitlines()) == 1, err
    for h in hints:
        assert h in err, (h, err)
    return err
