"""A flood of forged episode ids against a real central_trainer learning from a real arena_node
(the test node plays the robots): ~5,000 obs / action / needs messages on one robot's topics
with episode ids from 1,000,000 up, sent within a few seconds. Before, the assembler's overflow
dropped the real open episode and raised its floor above the forged ids: the trainer took no
update again, without a word. Now they are refused as bad input (counted, a rate-limited log
line) and the trainer goes on learning, in the one-arena layout and in a namespaced arena."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from scripted_team import ScriptedTeam
from std_msgs.msg import Float32MultiArray, Int32MultiArray, String

import sim
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(300)
SCENARIO = "heterogeneous_melee"
REPO = Path(__file__).resolve().parents[1]
INFO = sim.make_env(SCENARIO).get_env_info()
FIRST_FORGED, N_FORGED_IDS = 1_000_000, 1_700  # x 3 topics: 5,100 messages
DEEP = "[" * 100_000 + "]" * 100_000  # before: RecursionError inside the JSON decoder


def _metrics(msgs) -> list[dict]:
    return [json.loads(m.data) for m in msgs]


@pytest.mark.parametrize("world", ["", "/arena_0"], ids=["root", "namespaced"])
@pytest.mark.slow
def test_a_flood_of_forged_episode_ids_does_not_stop_learning(tmp_path, world):
    domain = procs.unique_domain_id(os.getpid() + (131 if world else 137))
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    nodes = procs.NodeGroup(env, tmp_path / "logs", cwd=str(REPO))
    probe = Probe("flood_test", domain_id=domain)
    forger = Probe("forger", domain_id=domain)  # another process would do the same
    try:
        probe.listen_rosout()
        team = ScriptedTeam(
            probe, INFO["obs_shape"], INFO["n_actions"], INFO["n_needs"], world=world
        )
        for r in INFO["agent_names"]:
            team.join(r)
        metrics = probe.listen(tc.TRAINER_METRICS, String, qos.EVENTS_QOS)
        ns = ["-r", f"__ns:={world}"] if world else []
        arenas = ["-p", f"arenas:={world}"] if world else []
        nodes.start(
            "trainer",
            "central_trainer",
            "--ros-args",
            *[
                a
                for q in (
                    f"scenario:={SCENARIO}",
                    "batch_episodes:=2",
                    f"checkpoint_path:={tmp_path / 'ck.pt'}",
                    "grace_seconds:=1.0",
                )
                for a in ("-p", q)
            ],
            *arenas,
        )
        nodes.start(
            "arena",
            "arena_node",
            "--ros-args",
            *ns,
            *[
                a
                for q in (
                    f"scenario:={SCENARIO}",
                    "wait_for_trainer:=true",
                    "step_timeout:=2.0",
                )
                for a in ("-p", q)
            ],
        )
        probe.wait_for(lambda: len(metrics) >= 1, 180, "the first update")
        robot = INFO["agent_names"][0]
        topics = {
            name: tc.robot_topic(robot, name, world) for name in (tc.OBS, tc.ACTION, tc.NEEDS)
        }
        forger.publisher(topics[tc.OBS], Float32MultiArray, qos.LOCKSTEP_QOS)
        forger.publisher(topics[tc.ACTION], Int32MultiArray, qos.LOCKSTEP_QOS)
        forger.publisher(topics[tc.NEEDS], Float32MultiArray, qos.LOCKSTEP_QOS)
        for name, n in ((tc.OBS, 2), (tc.ACTION, 2), (tc.NEEDS, 1)):  # trainer (+ team, arena)
            forger.wait_subscribed(topics[name], n, 30)
        obs = np.zeros(INFO["obs_shape"], np.float32)
        avail = np.ones(INFO["n_actions"], np.float32)
        w = np.full(INFO["n_needs"], 1.0 / INFO["n_needs"], np.float32)
        before = _metrics(metrics)[-1]
        for e in range(FIRST_FORGED, FIRST_FORGED + N_FORGED_IDS):
            forger.publish(topics[tc.OBS], tc.encode_obs(e, 0, False, obs, avail))
            forger.publish(topics[tc.ACTION], tc.encode_action(e, 0, 1, 0))
            forger.publish(topics[tc.NEEDS], tc.encode_needs(e, 0, 0, w))
        # the trainer keeps learning from the real arena: more updates, more episodes used
        probe.wait_for(
            lambda: _metrics(metrics)[-1]["updates"] >= before["updates"] + 3,
            150,
            "3 more updates after the flood",
        )
        after = _metrics(metrics)[-1]
        assert after["episodes_used"] >= before["episodes_used"] + 6
        assert after["rejected_unannounced"] >= 1000, after  # refused and counted
        assert after["bad_input"] >= after["rejected_unannounced"]
        assert "overflow" not in after["dropped"], after["dropped"]
        line = lambda: probe.logs("central_trainer", Log.ERROR, "which the arena never started")
        probe.wait_for(line, 20, "a line refusing the forged ids")  # /rosout is its own topic
        refused = line()
        assert f"rejected message on {topics[tc.OBS]}" in " ".join(m.msg for m in refused)
        assert len(refused) < 60, len(refused)  # rate-limited: before, one line per message
        # a 100,000-deep array on the trainer's JSON topics: a specific error, no guard line
        forger.publisher(tc.world_topic(world, tc.ARENA_EPISODE), String, qos.EVENTS_QOS)
        forger.publisher(tc.world_topic(world, tc.ARENA_INFO), String, qos.LATCHED_QOS)
        for name in (tc.ARENA_EPISODE, tc.ARENA_INFO):
            forger.wait_subscribed(tc.world_topic(world, name), 1, 30)
            forger.publish(tc.world_topic(world, name), String(data=DEEP))
            probe.wait_for(
                lambda name=name: probe.logs(
                    "central_trainer",
                    Log.ERROR,
                    f"rejected message on {tc.world_topic(world, name)}: ",
                ),
                20,
                f"the deep JSON on {name} refused",
            )
        deep = probe.logs("central_trainer", Log.ERROR, "JSON nested")
        assert len(deep) == 2 and all("exceeds the limit of 32" in m.msg for m in deep)
        assert not probe.logs("central_trainer", Log.ERROR, "unexpected error")
        assert nodes.procs["trainer"].poll() is None and nodes.procs["arena"].poll() is None
    finally:
        nodes.stop_all()
        forger.close()
        probe.close()


def test_a_deep_recorder_ready_or_actor_spec_is_a_specific_error(tmp_path):
    """arena_node with wait_for_recorder reads /recorder/ready, an agent_node waiting for its
    policy reads /trainer/actor_spec: a 100,000-deep array there is refused with the decoder's
    own error (before: the callback guard's RecursionError line)."""
    domain = procs.unique_domain_id(os.getpid() + 139)
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    nodes = procs.NodeGroup(env, tmp_path / "logs", cwd=str(REPO))
    probe = Probe("deep_ready", domain_id=domain)
    try:
        probe.listen_rosout()
        probe.publisher(tc.RECORDER_READY, String, qos.LATCHED_QOS)
        probe.publisher(tc.TRAINER_ACTOR_SPEC, String, qos.LATCHED_QOS)
        nodes.start("agent", "agent_node", "--ros-args", "-r", "__ns:=/ugv_0")
        nodes.start(
            "arena",
            "arena_node",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "wait_for_recorder:=true",
            "-p",
            "wait_for_agents:=5.0",
        )
        probe.wait_subscribed(tc.RECORDER_READY, 1, 90)
        probe.publish(tc.RECORDER_READY, String(data=DEEP))
        probe.wait_for(
            lambda: probe.logs("arena", Log.ERROR, "rejected /recorder/ready"), 30, "refusal"
        )
        line = probe.logs("arena", Log.ERROR, "rejected /recorder/ready")[-1].msg
        assert "recorder ready: JSON nested" in line and "exceeds the limit of 32" in line
        probe.wait_subscribed(tc.TRAINER_ACTOR_SPEC, 1, 90)
        probe.publish(tc.TRAINER_ACTOR_SPEC, String(data=DEEP))
        line = "ugv_0: bad actor spec on /trainer/actor_spec: actor spec: JSON nested"
        probe.wait_for(lambda: probe.logs("agent", Log.ERROR, line), 30, "the agent's refusal")
        assert not probe.logs(None, Log.ERROR, "unexpected error")
        assert nodes.procs["arena"].poll() is None and nodes.procs["agent"].poll() is None
    finally:
        nodes.stop_all()
        probe.close()
