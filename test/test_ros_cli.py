"""Every node executable answers --help without starting ROS (entry points are module mains)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module, expect", [
    ("agent_node", ["agent_index", "checkpoint", "greedy", "mode"]),
    ("arena_node", ["scenario", "step_timeout", "control_rate", "wait_for_agents"]),
    ("central_trainer", ["algorithm", "batch_episodes", "resume", "init_checkpoint", "--resume"]),
    ("team", ["--duration", "--episodes", "--scenario", "--mode"]),
])
def test_help_without_ros(module, expect):
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID="0")
    out = subprocess.run([sys.executable, "-m", f"ivrl_ros.nodes.{module}", "--help"], env=env,
                         capture_output=True, text=True, timeout=60, cwd=str(REPO))
    assert out.returncode == 0, out.stderr
    for word in expect:
        assert word in out.stdout, (word, out.stdout)
    assert "rcl" not in out.stderr  # no ROS start-up messages


def test_entry_points_are_module_mains():
    import importlib
    for module in ("agent_node", "arena_node", "central_trainer", "team"):
        assert callable(importlib.import_module(f"ivrl_ros.nodes.{module}").main)


@pytest.mark.parametrize("module, name", [("agent_node", "agent"), ("arena_node", "arena"),
                                          ("central_trainer", "central_trainer")])
def test_params_files_list_exactly_the_declared_parameters(module, name):
    import importlib
    import yaml
    data = yaml.safe_load((REPO / "config" / "nodes" / f"{name}.yaml").read_text())
    keys = set(data["/**"]["ros__parameters"])
    declared = {p.name for p in importlib.import_module(f"ivrl_ros.nodes.{module}").PARAMS}
    assert keys == declared


def test_unknown_parameter_is_an_error():
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID="0",
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    out = subprocess.run([sys.executable, "-m", "ivrl_ros.nodes.arena_node", "--ros-args",
                          "-p", "secnario:=x"], env=env, capture_output=True, text=True,
                         timeout=60, cwd=str(REPO))
    assert out.returncode != 0
    assert "unknown parameter(s) secnario for arena" in out.stderr
