"""/diagnostics from real node processes: arena_node, central_trainer and one agent_node,
free-running; every key present and documented in docs/topics.md, and the counters move."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from ivrl_ros.learning.training_state import TrainingState, new_actor
from ivrl_ros.nodes import procs
from ivrl_ros.nodes.diagnostics import DIAGNOSTICS, values_of
from ivrl_ros.nodes.probe import Probe

pytestmark = [pytest.mark.timeout(300), pytest.mark.slow]  # a whole team starts
SCENARIO = "heterogeneous_melee"
REPO = Path(__file__).resolve().parents[1]
AGENT, ARENA, TRAINER = "/ugv_0/agent", "/arena", "/central_trainer"


def documented_keys(table_after: str) -> set[str]:
    """The keys of the docs/topics.md diagnostics table that follows ``table_after``."""
    docs = (REPO / "docs" / "topics.md").read_text()
    section = docs.split("\n## Lifecycle, watchdog and diagnostics", 1)[1].split("\n## ", 1)[0]
    rest = section.split(table_after, 1)[1]
    table = rest[rest.index("| key |") :].split("\n\n", 1)[0]
    return {
        k for row in table.splitlines()[2:] for k in re.findall(r"`([^`]+)`", row.split("|")[1])
    }


@pytest.fixture(scope="module")
def team(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("diagnostics")
    domain = procs.unique_domain_id(os.getpid() + 71)
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    nodes = procs.NodeGroup(env, tmp / "logs", cwd=str(REPO))
    probe = Probe("diagnostics_test", domain_id=domain)
    diags = probe.listen(DIAGNOSTICS, DiagnosticArray, 1000)
    ck = tmp / "policy.pt"
    TrainingState(new_actor(SCENARIO, version=3)).save(ck)
    free = ["-p", "mode:=free", "-p", f"scenario:={SCENARIO}"]
    nodes.start(
        "trainer",
        "central_trainer",
        "--ros-args",
        *free,
        "-p",
        "grace_seconds:=0.5",
        "-p",
        f"checkpoint_path:={tmp / 'run' / 'checkpoint.pt'}",
    )
    nodes.start(
        "agent",
        "agent_node",
        *["--ros-args", "-r", "__ns:=/ugv_0", "-p", "mode:=free", "-p", f"checkpoint:={ck}"],
    )
    nodes.start(
        "arena",
        "arena_node",
        "--ros-args",
        *free,
        *["-p", "control_rate:=40", "-p", "wait_for_agents:=1", "-p", "seed:=3"],
    )
    try:
        yield probe, diags, nodes
    finally:
        nodes.stop_all()
        probe.close()


def reports(diags, name: str, since: int = 0) -> list[dict[str, str]]:
    """The values of every status called ``name`` from message ``since`` on."""
    return [v for v in (values_of(m, name) for m in diags[since:]) if v is not None]


def test_every_node_reports_its_documented_keys(team):
    probe, diags, nodes = team
    probe.wait_for(
        lambda: all(reports(diags, n) for n in (AGENT, ARENA, TRAINER)),
        120,
        "a report from the agent, the arena and the trainer",
    )
    for name, table in (
        (AGENT, "`agent_node` (level"),
        (ARENA, "`arena_node` (WARN"),
        (TRAINER, "`central_trainer` (ERROR"),
    ):
        keys = set(reports(diags, name)[-1])
        doc = documented_keys(table)
        assert keys, name
        undocumented = {k for k in keys - doc if not k.startswith("dropped_")}
        assert not undocumented, f"{name}: keys missing in docs/topics.md: {undocumented}"
        missing = {k for k in doc - keys if "<" not in k}
        assert not missing, f"{name}: documented keys not reported: {missing}"
    status = next(s for m in diags for s in m.status if s.name == AGENT)
    assert status.hardware_id == "ugv_0"


def test_counters_move_while_the_team_plays(team):
    """The arena steps and applies fallbacks for the four robots without an agent, the agent
    acts (with latencies), the trainer drops the incomplete episodes it cannot learn from."""
    probe, diags, nodes = team
    n0 = len(diags)
    probe.wait_for(
        lambda: (
            any(int(v["dropped"]) > 0 for v in reports(diags, TRAINER, n0))
            and len(reports(diags, ARENA, n0)) >= 3
            and sum(int(v["latency_samples"]) > 0 for v in reports(diags, AGENT, n0)) >= 2
        ),
        150,
        "the trainer dropping an episode, three arena reports, two of the agent acting",
    )
    a = reports(diags, ARENA, n0)
    assert int(a[-1]["steps_total"]) > int(a[0]["steps_total"])
    assert int(a[-1]["fallbacks"]) > int(a[0]["fallbacks"])
    assert a[-1]["agents_present"] == "1" and int(a[-1]["episodes_done"]) >= 1
    assert float(a[-1]["steps_per_s"]) > 5
    g = reports(diags, AGENT, n0)
    assert int(g[-1]["actions"]) > int(g[0]["actions"]) and g[-1]["policy_version"] == "3"
    busy = [v for v in g if int(v["latency_samples"]) > 0]
    assert busy and 0 < float(busy[-1]["latency_ms_mean"]) <= float(busy[-1]["latency_ms_max"])
    assert g[-1]["lifecycle_state"] == "active" and g[-1]["stale"] == "false"
    t = reports(diags, TRAINER, n0)[-1]
    assert sum(int(v) for k, v in t.items() if k.startswith("dropped_")) == int(t["dropped"])
    for name in ("arena", "trainer", "agent"):
        assert nodes.procs[name].poll() is None, nodes.log(name)
