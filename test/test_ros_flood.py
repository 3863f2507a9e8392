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


def _metrics(msgs) -> list[dict]:
    return [json.loads(m.data) for m in msgs]


@pytest.mark.slow
@pytest.mark.parametrize("world", ["", "/arena_0"], ids=["root", "namespaced"])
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
        refused = probe.logs("central_trainer", Log.ERROR, "which the arena never started")
        assert refused and f"rejected message on {topics[tc.OBS]}" in " ".join(
            m.msg for m in refused
        )
        assert len(refused) < 60, len(refused)  # rate-limited: before, one line per message
        assert "more rejected on this topic" in " ".join(m.msg for m in refused)
        assert nodes.procs["trainer"].poll() is None and nodes.procs["arena"].poll() is None
    finally:
        nodes.stop_all()
        forger.close()
        probe.close()
