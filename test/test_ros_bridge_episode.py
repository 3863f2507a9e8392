"""A team without the arena: stand-in bases + referee + obs_bridge + one agent_node per robot (ONNX
policy of a checkpoint trained in the arena in the test's tmp dir), free-running on wall time with
command latency and odometry noise, play whole episodes of cooperative_mission (the static map
from the scenario) and procedural_mission (each episode's map on /world/entities); the referee
reports each result on /arena/episode."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float32MultiArray, Int32MultiArray, String
from test_ros_diagnostics import documented_keys
from visualization_msgs.msg import MarkerArray

import sim
from ivrl_ros.learning.deploy.onnx_export import export_checkpoint
from ivrl_ros.nodes import bridge_contract as bc
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.diagnostics import DIAGNOSTICS, values_of
from ivrl_ros.nodes.probe import Probe

pytestmark = [pytest.mark.timeout(420), pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
SPEED = {"ugv": 2.0, "uav": 4.0}  # the missions' top speeds: agent_node's cmd_vel magnitude
#: scenario, episodes, the bridge's obstacle map, the referee publishes the obstacles
CASES = [
    ("cooperative_mission", 2, "scenario", "false"),
    ("procedural_mission", 1, "world", "true"),
]
SCALE = "4.0"  # robot time runs 4x the wall clock: an 80-step episode takes 10 s


def _train_tiny(tmp: Path, scenario: str) -> Path:
    """A few seconds of the fast trainer in the arena, exported to ONNX (what ivrl_export does)."""
    out = subprocess.run(
        [sys.executable, "-m", "ivrl_ros.learning.train", "--scenario", scenario, "--seed", "1"]
        + ["--set", "total_env_steps=160", "--set", "eval_every=160"]
        + ["--set", "eval_episodes=1", "--set", "batch_episodes=2"],
        cwd=tmp,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    run = tmp / "runs" / f"ivdac_mix_{scenario}_s1"
    export_checkpoint(run, tmp / "policy.onnx")
    return tmp / "policy.onnx"


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def team(request, tmp_path_factory):
    scenario, episodes, obstacles, publish_obstacles = request.param
    info = sim.make_env(scenario).get_env_info()
    names, kinds = info["agent_names"], info["agent_kinds"]
    tmp = tmp_path_factory.mktemp("bridge_episode")
    policy = _train_tiny(tmp, scenario)
    domain = procs.unique_domain_id(os.getpid() + 67 + CASES.index(request.param))
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    nodes = procs.NodeGroup(env, tmp / "logs", cwd=str(REPO))
    probe = Probe("bridge_episode_test", domain_id=domain)
    probe.listen_rosout()
    events = probe.listen(tc.ARENA_EPISODE, String, qos.EVENTS_QOS)
    probe.listen(bc.WORLD_ENTITIES, MarkerArray, qos.VIZ_QOS)
    probe.listen(DIAGNOSTICS, DiagnosticArray, 1000)
    sensor = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)  # a deep queue
    for r in names:
        probe.listen(tc.robot_topic(r, tc.ODOM), Odometry, sensor)
        probe.listen(tc.robot_topic(r, tc.OBS), Float32MultiArray, sensor)
        probe.listen(tc.robot_topic(r, tc.ACTION), Int32MultiArray, sensor)
    ros = "--ros-args"
    scale = ["-p", f"time_scale:={SCALE}", "-p", f"scenario:={scenario}"]
    for r, kind in zip(names, kinds):
        nodes.start(
            f"agent_{r}",
            "agent_node",
            ros,
            "-r",
            f"__ns:=/{r}",
            "-p",
            "backend:=onnx",
            "-p",
            f"checkpoint:={policy}",
            "-p",
            "mode:=free",
            "-p",
            f"max_speed:={SPEED[kind]}",
            "-p",
            "seed:=5",
        )
    nodes.start(
        "standin_base",
        "standin_base",
        ros,
        *scale,
        "-p",
        "latency:=0.1",
        "-p",
        "pos_noise:=0.02",
    )
    nodes.start("obs_bridge", "obs_bridge", ros, *scale, "-p", f"obstacles:={obstacles}")
    nodes.start(
        "standin_referee",
        "standin_referee",
        ros,
        *scale,
        "-p",
        f"episodes:={episodes}",
        "-p",
        "seed:=3",
        "-p",
        f"publish_obstacles:={publish_obstacles}",
        "-p",
        f"episode_readers:={len(names) + 2}",  # the agents, the bridge and this test
    )
    try:
        probe.wait_for(
            lambda: sum(tc.decode_json(m, "ev")["event"] == "end" for m in events) >= episodes,
            300,
            f"{episodes} episodes scored by the referee",
        )
        yield nodes, probe, events, info, episodes, publish_obstacles == "true"
    finally:
        nodes.stop_all()
        probe.close()


def test_the_team_plays_whole_episodes_through_the_bridge_and_the_referee_scores_them(team):
    nodes, probe, events, info, episodes, with_map = team
    names = info["agent_names"]
    evs = [tc.decode_json(m, "ev") for m in events]
    starts = [e for e in evs if e["event"] == "start"]
    ends = [e for e in evs if e["event"] == "end"]
    assert [e["episode"] for e in starts[:episodes]] == list(range(episodes))
    assert [e["episode"] for e in ends] == list(range(episodes))
    for e in ends:
        assert 1 <= e["steps"] <= info["episode_limit"]
        assert e["n_enemies"] == 4 and 0 <= e["enemies_killed"] <= 4
        assert e["episode_limit"] == (not e["battle_won"] and e["steps"] == info["episode_limit"])
        assert np.isfinite(e["return"]) and e["return"] >= 0
    # the agents acted on the bridge's observations of each episode, and the bases moved
    last_seen: dict[int, int] = {}  # the last step any robot's observation was seen, by episode
    for r in names:
        obs = [
            tc.decode_obs(m, info["obs_shape"], info["n_actions"])
            for m in probe.received[f"/{r}/obs"]
        ]
        acts = [tc.decode_action(m) for m in probe.received[f"/{r}/action"]]
        for ep, end in zip(range(episodes), ends):
            steps = [o.step for o in obs if o.episode == ep]
            # published in order (sensor-data QoS, best effort: on a busy 2-core machine this
            # test's reader loses some, as any late reader may; the last ones too)
            assert steps == sorted(steps) and len(steps) >= 0.25 * end["steps"], (r, ep, steps)
            last_seen[ep] = max(last_seen.get(ep, -1), steps[-1])
            assert any(a.episode == ep for a in acts), (r, ep)
        xy = np.array(
            [(m.pose.pose.position.x, m.pose.pose.position.y) for m in probe.received[f"/{r}/odom"]]
        )
        assert np.ptp(xy, axis=0).max() > 1.0, r  # it drove somewhere
    for ep, end in zip(range(episodes), ends):  # the bridge published to each episode's end
        assert last_seen[ep] >= 0.9 * end["steps"] - 1, (ep, last_seen[ep], end["steps"])
    # procedural_mission: each episode's map reaches the bases; no UGV drives into an obstacle
    worlds = [bc.decode_world(m, 4) for m in probe.received[bc.WORLD_ENTITIES]]
    assert worlds and all((w.boxes is not None) == with_map for w in worlds)
    ugvs = [r for r, k in zip(names, info["agent_kinds"]) if k == "ugv"]
    for w in worlds[::5] if with_map else []:
        for r in ugvs:
            later = [
                m
                for m in probe.received[f"/{r}/odom"]
                if bc.stamp_seconds(m.header.stamp) > w.stamp
            ]
            for m in later[:2]:
                x, y = m.pose.pose.position.x, m.pose.pose.position.y
                b = w.boxes + (0.2, 0.2, -0.2, -0.2)  # odometry noise aside
                inside = (b[:, 0] < x) & (x < b[:, 2]) & (b[:, 1] < y) & (y < b[:, 3])
                assert not inside.any(), (r, x, y, w.boxes)
    for name in ["standin_referee", "standin_base", "obs_bridge"] + ["agent"]:
        assert not probe.logs(name, Log.ERROR, "unexpected error"), name
    assert "won" in nodes.log("standin_referee") or "rescued" in nodes.log("standin_referee")
    # every deployment-side node reports on /diagnostics, with the keys docs/topics.md lists
    for name, table in (
        ("/obs_bridge", "`obs_bridge` (WARN"),
        ("/standin_base", "`standin_base` (WARN"),
        ("/standin_referee", "`standin_referee` (WARN"),
    ):
        reports = [v for m in probe.received[DIAGNOSTICS] if (v := values_of(m, name))]
        assert reports, name
        doc = {k for k in documented_keys(table) if "<" not in k}
        assert doc <= set(reports[-1]), (name, doc - set(reports[-1]))
    referee_done = lambda: any(
        (v := values_of(m, "/standin_referee")) and v["phase"] == "finished"
        for m in probe.received[DIAGNOSTICS]
    )
    probe.wait_for(referee_done, 20, "the referee reporting its episodes finished")
    ref = [v for m in probe.received[DIAGNOSTICS] if (v := values_of(m, "/standin_referee"))]
    assert ref[-1]["episodes_done"] == str(episodes), ref[-1]
    assert not probe.logs("obs_bridge", Log.ERROR, "rejected"), [
        m.msg for m in probe.logs("obs_bridge", Log.ERROR, "rejected")
    ][:3]
