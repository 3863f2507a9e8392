"""Every node executable answers --help without starting ROS (entry points are module mains)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "module, expect",
    [
        ("agent_node", ["agent_index", "backend", "checkpoint", "greedy", "mode"]),
        ("arena_node", ["scenario", "step_timeout", "control_rate", "wait_for_agents"]),
        (
            "central_trainer",
            ["algorithm", "batch_episodes", "resume", "init_checkpoint", "--resume"],
        ),
        ("team", ["--duration", "--episodes", "--scenario", "--mode", "--backend", "--record"]),
        ("recorder", ["--output", "--topics", "--exclude", "--scenario"]),
        ("replay", ["--rate", "--topics", "--wait-subscribers"]),
    ],
)
def test_help_without_ros(module, expect):
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID="0")
    out = subprocess.run(
        [sys.executable, "-m", f"ivrl_ros.nodes.{module}", "--help"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=str(REPO),
    )
    assert out.returncode == 0, out.stderr
    for word in expect:
        assert word in out.stdout, (word, out.stdout)
    assert "rcl" not in out.stderr  # no ROS start-up messages


def test_entry_points_are_module_mains():
    import importlib

    for module in ("agent_node", "arena_node", "central_trainer", "team"):
        assert callable(importlib.import_module(f"ivrl_ros.nodes.{module}").main)


@pytest.mark.parametrize(
    "module, name",
    [("agent_node", "agent"), ("arena_node", "arena"), ("central_trainer", "central_trainer")],
)
def test_params_files_list_exactly_the_declared_parameters(module, name):
    import importlib

    import yaml

    data = yaml.safe_load((REPO / "config" / "nodes" / f"{name}.yaml").read_text())
    keys = set(data["/**"]["ros__parameters"])
    declared = {p.name for p in importlib.import_module(f"ivrl_ros.nodes.{module}").PARAMS}
    assert keys == declared


def test_unknown_parameter_is_an_error():
    env = dict(
        os.environ,
        PYTHONPATH=str(REPO),
        ROS_DOMAIN_ID="0",
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
    )
    out = subprocess.run(
        [sys.executable, "-m", "ivrl_ros.nodes.arena_node", "--ros-args", "-p", "secnario:=x"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=str(REPO),
    )
    assert out.returncode != 0
    assert "unknown parameter(s) secnario for arena" in out.stderr


# ------------------------------------------------------------------- one source per parameter
NODE_MODULES = {"agent_node": "agent", "arena_node": "arena", "central_trainer": "central_trainer"}


def _params(module: str):
    import importlib

    return importlib.import_module(f"ivrl_ros.nodes.{module}").PARAMS


@pytest.mark.parametrize("module, name", sorted(NODE_MODULES.items()))
def test_params_files_hold_the_declared_defaults(module, name):
    """The shipped params files are the declared defaults written out (PARAMS is the source)."""
    import yaml

    data = yaml.safe_load((REPO / "config" / "nodes" / f"{name}.yaml").read_text())
    values = data["/**"]["ros__parameters"]
    for p in _params(module):
        assert values[p.name] == p.default and type(values[p.name]) is type(p.default), p.name


@pytest.mark.parametrize("module", sorted(NODE_MODULES))
def test_docs_parameter_tables_are_rendered_from_params(module):
    from ivrl_ros.nodes.cli import param_table

    docs = (REPO / "docs" / "topics.md").read_text()
    section = docs.split(f"\n### {module}\n", 1)[1].split("\n### ", 1)[0]
    assert param_table(_params(module)) in section, (
        f"docs/topics.md '### {module}' table differs from {module}.PARAMS; paste:\n"
        + param_table(_params(module))
    )


def test_team_options_mirror_node_params():
    """Every option team forwards to a node has that parameter's default and help, and every
    node that receives it declares the same default (else the team would change one silently)."""
    from ivrl_ros.nodes import team

    actions = {a.option_strings[0]: a for a in team.build_parser()._actions if a.option_strings}
    for f in team.FORWARDED:
        declared = [
            next(p for p in _params(team.NODES[n].executable) if p.name == f.name) for n in f.nodes
        ]
        assert len({repr(p.default) for p in declared}) == 1, (f.name, declared)
        a = actions[declared[0].flag]
        assert a.default == declared[0].default and a.help.startswith(declared[0].help)
    docs = (REPO / "docs" / "topics.md").read_text()
    assert team.forwarded_table() in docs
    own = [o for o in actions if o != "-h" and o not in {f.param().flag for f in team.FORWARDED}]
    section = docs.split("\n### team\n", 1)[1]
    assert [o for o in own if f"`{o}" not in section] == []  # the team's own options, documented


def test_team_help_shows_params_defaults_and_help():
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID="0")
    out = subprocess.run(
        [sys.executable, "-m", "ivrl_ros.nodes.team", "--help"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=str(REPO),
    )
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.split())  # argparse wraps lines
    from ivrl_ros.nodes import team

    for f in team.FORWARDED:
        p = f.param()
        assert f"{p.flag} " in text and " ".join(p.help.split()) in text, p.name
        if not isinstance(p.default, bool):
            assert f"(default: {p.default})" in text, p.name


def test_team_passes_each_option_to_the_nodes_that_declare_it(tmp_path):
    from ivrl_ros.nodes import team

    saved = dict(os.environ)  # Team exports its ROS domain into this process
    try:
        t = team.Team(
            team.build_parser().parse_args(
                [
                    "--run-dir",
                    str(tmp_path),
                    "--domain-id",
                    "7",
                    "--seed",
                    "3",
                    "--mode",
                    "free",
                    "--step-timeout",
                    "0.25",
                    "--greedy",
                    "--batch-episodes",
                    "2",
                ]
            )
        )
        arena, agent, trainer = t.cmd("arena"), t.cmd("ugv_0"), t.cmd("trainer", resume=True)
    finally:
        os.environ.clear()
        os.environ.update(saved)
    assert {"seed:=3", "mode:=free", "step_timeout:=0.25", "first_episode:=0"} <= set(arena)
    assert {"seed:=3", "mode:=free", "batch_episodes:=2", "resume:=true"} <= set(trainer)
    assert {"mode:=free", "greedy:=true", "__ns:=/ugv_0"} <= set(agent)
    assert not any(a.startswith(("seed:=", "checkpoint:=")) for a in agent)  # not its options
    assert not any(a.startswith("greedy:=") for a in arena + trainer)


def test_a_value_outside_the_declared_choices_is_an_error():
    env = dict(
        os.environ,
        PYTHONPATH=str(REPO),
        ROS_DOMAIN_ID="0",
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
    )
    out = subprocess.run(
        [sys.executable, "-m", "ivrl_ros.nodes.arena_node", "--ros-args", "-p", "mode:=fast"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=str(REPO),
    )
    assert out.returncode != 0
    assert "parameter mode must be one of ('lockstep', 'free'), got 'fast'" in out.stderr


def test_rejection_log_says_what_a_burst_held_back_without_waiting_for_more():
    """One line at once, the rest of a burst counted; once the quiet second has passed, the
    node's timer logs the latest held-back reason with the count (before: only the next
    rejection did, so a burst's last second went unsaid)."""
    from rcl_interfaces.msg import Log

    from ivrl_ros.nodes import procs
    from ivrl_ros.nodes.cli import RejectionLog
    from ivrl_ros.nodes.probe import Probe

    probe = Probe("rejection_log_test", domain_id=procs.unique_domain_id(os.getpid() + 143))
    try:
        probe.listen_rosout()
        rejections = RejectionLog(probe.node.get_logger(), every_s=0.3, node=probe.node)
        for k in range(5):
            rejections.reject("/t", ValueError(f"bad value {k}"))
        lines = lambda: [m.msg for m in probe.logs("rejection_log_test", Log.ERROR, "/t")]
        probe.wait_for(lambda: len(lines()) >= 2, 10, "the held-back line")
        assert lines()[0] == "rejected message on /t: bad value 0"
        assert lines()[1] == (
            "rejected message on /t: bad value 4 (+3 more rejected on this topic since the last line)"
        )
        probe.spin(1.0)  # nothing more held back: nothing more logged
        assert len(lines()) == 2, lines()
    finally:
        probe.close()
