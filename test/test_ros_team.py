"""team bring-up end to end: arena + 5 agent processes + trainer learn over DDS; a killed agent is
restarted and rejoins with the latched weights; Ctrl-C stops every process group cleanly."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.qos import DurabilityPolicy
from std_msgs.msg import Float32MultiArray, String, UInt8MultiArray

import sim
from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.training_state import TrainingState, new_actor
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(300)
SCENARIO = "heterogeneous_melee"
REPO = Path(__file__).resolve().parents[1]
INFO = sim.make_env(SCENARIO).get_env_info()


def _alive(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
        return True
    except ProcessLookupError:
        return False


def _team_policy_version(out: Path) -> int:
    """The policy version the team's last progress line reports (0 before the first)."""
    found = re.findall(r"policy_version=(\d+)", out.read_text(errors="replace"))
    return int(found[-1]) if found else 0


def _start_team(run: Path, domain: int, *args: str):
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    out = open(run.parent / f"{run.name}.out", "wb")
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ivrl_ros.nodes.team",
            "--scenario",
            SCENARIO,
            "--run-dir",
            str(run),
            "--domain-id",
            str(domain),
            "--progress-every",
            "2",
            *args,
        ],
        env=env,
        cwd=str(REPO),
        stdout=out,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    return p, run.parent / f"{run.name}.out"


@pytest.fixture
def probe_for():
    made = []

    def make(domain):
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        p = Probe("team_test", domain_id=domain)
        p.listen_rosout()
        made.append(p)
        return p

    yield make
    for p in made:
        p.close()


@pytest.mark.slow
def test_team_learns_and_restarts_a_killed_agent(tmp_path, probe_for):
    domain = procs.unique_domain_id(os.getpid() + 61)
    probe = probe_for(domain)
    ends = []
    probe.listen(
        tc.ARENA_EPISODE,
        String,
        qos.EVENTS_QOS,
        lambda m: ends.append(json.loads(m.data)) if '"end"' in m.data else None,
    )
    weights = probe.listen(tc.TRAINER_WEIGHTS, UInt8MultiArray, qos.LATCHED_QOS)
    steps = probe.listen(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
    version = lambda: ckpt.blob_version(tc.decode_blob(weights[-1])) if weights else -1
    run = tmp_path / "run"
    team, out = _start_team(
        run,
        domain,
        "--episodes",
        "16",
        "--duration",
        "200",
        "--batch-episodes",
        "2",
        "--step-timeout",
        "0.5",
    )
    try:
        probe.wait_for(lambda: len(ends) >= 4 and version() >= 1, 150, "episodes and an update")
        errors = [f"{m.name}: {m.msg}" for m in probe.logs(level=Log.ERROR)]
        assert errors == [], (errors, (run / "logs" / "trainer.log").read_text()[-4000:])

        # authenticated by default: a fresh key for this bring-up, given to every node; a blob
        # signed with another key at the highest version is refused (before: loaded, and
        # every later blob of the trainer ignored as older)
        key = run / "weights.key"
        assert key.stat().st_mode & 0o077 == 0 and len(key.read_bytes()) >= 16
        forged = new_actor(SCENARIO, seed=1, version=2**24 - 1).weights_blob(b"x" * 32)
        pub = probe.publisher(tc.TRAINER_WEIGHTS, UInt8MultiArray, qos.LATCHED_QOS)
        probe.publish(tc.TRAINER_WEIGHTS, tc.encode_blob(forged, 2**24 - 1))
        refused = lambda: probe.logs(level=Log.ERROR, contains="signature mismatch (HMAC-SHA256")
        probe.wait_for(lambda: len(refused()) >= len(INFO["agent_names"]), 60, "every refusal")
        probe.node.destroy_publisher(pub)
        assert not probe.logs(contains="hot-swapped to policy version 16777215")

        # kill one robot's agent: the team restarts it, it rejoins with the latched weights
        pids = json.loads((run / "pids.json").read_text())
        os.killpg(pids["ugv_1"], signal.SIGKILL)
        probe.wait_for(lambda: b"ugv_1 exited" in out.read_bytes(), 30, "the team noticing")
        # the restarted agent's own log (team writes each node's output to logs/<node>.log): its
        # second "policy version" line is the restart's. /rosout alone proved racy here: the
        # probe sometimes missed one of the two lines although the node logged both.
        agent_log = run / "logs" / "ugv_1.log"
        loads = lambda: [
            ln for ln in agent_log.read_text().splitlines() if "ugv_1: policy version" in ln
        ]
        probe.wait_for(
            lambda: len(loads()) >= 2, 90, "the restarted agent loading the latched weights"
        )
        joined = loads()[-1].split("]: ", 1)[1]
        assert "from /trainer/weights" in joined and 1 <= int(joined.split()[3]) < 2**24 - 1
        n0 = len(steps)
        probe.wait_for(
            lambda: (
                any(not tc.decode_step(m, 5).fallback.any() for m in steps[n0:])
                and len(steps) > n0 + 5
            ),
            60,
            "steps with ugv_1 acting again",
        )
        assert team.wait(200) == 0, out.read_text()
    finally:
        procs.stop([team])
    text = out.read_text()
    assert "restarting" in text and "policy_version=" in text and "steps/s=" in text
    rows = (run / "episodes.csv").read_text().splitlines()
    assert len(rows) - 1 >= 16
    won = [row.split(",")[3] == "True" for row in rows[1:]][-100:]  # the result line's figure
    assert f"win rate over the last {len(won)} episodes {sum(won) / len(won):.2f}" in text
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert metrics and metrics[-1]["policy_version"] >= 1  # versions only go up (0 at start)
    assert [m["policy_version"] for m in metrics] == sorted(m["policy_version"] for m in metrics)
    assert (run / "learning_curve.png").stat().st_size > 1000
    assert (run / "episode.gif").stat().st_size > 1000, text
    for pid in json.loads((run / "pids.json").read_text()).values():
        assert not _alive(pid), f"process group {pid} still alive"


@pytest.mark.slow
def test_team_ctrl_c_stops_every_process_group(tmp_path, probe_for):
    domain = procs.unique_domain_id(os.getpid() + 73)
    probe = probe_for(domain)
    steps = probe.listen(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
    ck = tmp_path / "policy.pt"
    TrainingState(new_actor(SCENARIO, version=3)).save(ck)
    run = tmp_path / "run"
    team, out = _start_team(
        run, domain, "--no-trainer", "--checkpoint", str(ck), "--duration", "300", "--no-gif"
    )
    try:
        probe.wait_for(lambda: len(steps) > 20, 120, "the team stepping")
        recs = [tc.decode_step(m, INFO["n_agents"]) for m in steps[5:]]
        assert np.mean([not r.fallback.any() for r in recs]) > 0.9
        pids = json.loads((run / "pids.json").read_text())
        os.kill(team.pid, signal.SIGINT)  # what Ctrl-C in the terminal delivers to team
        assert team.wait(40) == 0, out.read_text()
    finally:
        procs.stop([team])
    for name, pid in pids.items():
        assert not _alive(pid), f"{name} (group {pid}) still alive"
    assert "stopping (SIGINT to every process group)" in out.read_text()
    assert (run / "learning_curve.png").exists()


@pytest.mark.timeout(450)
@pytest.mark.slow
def test_two_arenas_feed_one_trainer(tmp_path, probe_for):
    """team --arenas 2: each arena_node in its own world with its own robots; the one trainer
    assembles and learns from both, and nothing is published in the one-arena layout."""
    domain = procs.unique_domain_id(os.getpid() + 97)
    probe = probe_for(domain)
    worlds = ("/arena_0", "/arena_1")
    steps = {
        w: probe.listen(tc.world_topic(w, tc.ARENA_STEP), Float32MultiArray, qos.LOCKSTEP_QOS)
        for w in (*worlds, "")
    }
    updates = probe.listen(tc.TRAINER_METRICS, String, qos.EVENTS_QOS)

    def used() -> dict[str, int]:  # episodes of each arena the updates so far learned from
        ms = [json.loads(m.data) for m in updates]
        return {w: sum(m["episodes_by_arena"][w] for m in ms) for w in worlds}

    run = tmp_path / "run"
    team, out = _start_team(
        run,
        domain,
        "--scenario",
        "homogeneous_long_range",
        "--arenas",
        "2",
        "--duration",
        "280",
        "--batch-episodes",
        "4",
        "--no-gif",
    )
    try:
        probe.wait_for(
            lambda: len(steps["/arena_0"]) > 5 and len(steps["/arena_1"]) > 5,
            150,
            "both arenas stepping",
        )
        topics = {name for name, _ in probe.node.get_topic_names_and_types()}
        assert {
            "/arena_0/ugv_0/obs",
            "/arena_1/ugv_2/action",
            "/arena_1/arena/info",
            "/arena_0/clock",
        } <= topics
        assert [
            probe.node.count_publishers(t)
            for t in ("/ugv_0/obs", "/arena/step", "/clock", "/arena/episode")
        ] == [0, 0, 0, 0]
        probe.wait_for(
            lambda: len(updates) >= 3 and min(used().values()) > 0,
            200,
            "3 updates that learned from both arenas",
        )
        # the team hears them on its own reader, maybe later than ours (its progress line says)
        probe.wait_for(
            lambda: _team_policy_version(out) >= 3, 60, "the team's report to hear 3 updates"
        )
        # the team's report reads them as a late joiner may: the writer keeps its history
        offered = probe.node.get_publishers_info_by_topic(tc.TRAINER_METRICS)
        assert [i.qos_profile.durability for i in offered] == [DurabilityPolicy.TRANSIENT_LOCAL]
        os.kill(team.pid, signal.SIGINT)
        assert team.wait(60) == 0, out.read_text()
    finally:
        procs.stop([team])
    assert steps[""] == []
    assert "2 arenas (/arena_0, /arena_1)" in out.read_text()
    rows = [r.split(",") for r in (run / "episodes.csv").read_text().splitlines()]
    arena = rows[0].index("arena")
    by_arena = {w: sorted(int(r[0]) for r in rows[1:] if r[arena] == w) for w in worlds}
    assert all(eps and eps[0] == 0 for eps in by_arena.values()), by_arena  # own numbering
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert len(metrics) >= 3 and metrics[-1]["policy_version"] >= 3, out.read_text()[-3000:]
    assert all(sum(m["episodes_by_arena"].values()) == 4 for m in metrics)  # a batch each


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_free_running_team_trains_over_best_effort_topics(tmp_path, probe_for):
    """Deployment-style stepping (fixed control rate, sensor-data QoS) still trains: lost or
    late answers only cost dropped episodes, counted in the metrics."""
    domain = procs.unique_domain_id(os.getpid() + 83)
    probe_for(domain)
    run = tmp_path / "run"
    team, out = _start_team(
        run,
        domain,
        "--mode",
        "free",
        "--control-rate",
        "25",
        "--batch-episodes",
        "2",
        "--episodes",
        "16",
        "--duration",
        "400",
        "--no-gif",
    )
    try:
        assert team.wait(450) == 0, out.read_text()
    finally:
        procs.stop([team])
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert metrics and metrics[-1]["policy_version"] >= 2, (metrics[-1:], out.read_text()[-3000:])
    rows = (run / "episodes.csv").read_text().splitlines()[1:]
    steps = sum(int(r.split(",")[1]) for r in rows)
    t = float(rows[-1].split(",")[-1]) - float(rows[0].split(",")[-1])
    # about the control rate: never above it; below it only by skipped late ticks
    assert 10 < steps / max(t, 1e-9) < 40, (steps, t, out.read_text()[-3000:])


@pytest.mark.parametrize(
    "args, line",
    [
        (
            ["--algorithm", "ivdac_mixx"],
            "team: error: unknown --algorithm 'ivdac_mixx' (did you mean 'ivdac_mix'?)",
        ),
        (
            ["--scenario", "heterogenous_melee"],
            "team: error: unknown --scenario 'heterogenous_melee' (did you mean "
            "'heterogeneous_melee'?)",
        ),
        (["--duration", "-5"], "team: error: --duration must be >= 0 seconds (0: no time limit)"),
        (["--algo-overrides", "entropy_coeff=0.1"], "unknown key(s) ['entropy_coeff']"),
    ],
    ids=["algorithm", "scenario", "duration", "override"],
)
def test_team_checks_its_arguments_before_starting_anything(tmp_path, args, line):
    """One clear line and exit code 2; no node is started (before: ``--duration -5`` ran
    forever, an unknown algorithm crash-looped the trainer)."""
    run = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID="0")
    cmd = [sys.executable, "-m", "ivrl_ros.nodes.team", "--run-dir", str(run), *args]
    p = subprocess.run(cmd, env=env, cwd=str(REPO), capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stdout + p.stderr
    assert line in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not (run / "logs").exists() and not (run / "pids.json").exists()


@pytest.mark.parametrize(
    "limits, why",
    [
        (("--max-restarts", "1", "--duration", "200"), "exited with code 1 again; 1 restarts"),
        # a trainer fails ~6 s after each start here (16 restarts in 90 s): 30 s sees >= 2
        (("--max-restarts", "100", "--duration", "30"), "crash-looping: its last"),
    ],
    ids=["restart_budget", "duration_ends_first"],
)
@pytest.mark.slow
def test_team_exits_nonzero_with_the_reason_when_a_node_gives_up(tmp_path, probe_for, limits, why):
    """A trainer that cannot start (a corrupt checkpoint to resume) crash-loops: once its
    restart budget is used up, or when --duration ends while it still crash-loops (before: exit
    0, the reason only in logs/trainer.log), team stops, prints the end of that node's log and
    exits 1."""
    domain = procs.unique_domain_id(os.getpid() + (89 if limits[1] == "1" else 91))
    probe_for(domain)
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"not a checkpoint" * 10)
    team, out = _start_team(run, domain, "--resume", *limits, "--no-gif")
    try:
        assert team.wait(240) == 1, out.read_text()
    finally:
        procs.stop([team])
    text = out.read_text()
    assert f"[team] trainer gave up: {why}" in text, text
    tail = [ln for ln in text.splitlines() if ln.startswith("[team]   ")]
    assert tail and any("checkpoint" in ln for ln in tail), text  # the trainer's own reason
