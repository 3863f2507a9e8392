"""The robots' policy over DDS is the learner's policy, for the GRU default and for the fast
setting's frame-stacking network (`ivdac_mix_fast`, what `scripts/demo.sh` trains): the
log-probability each real agent_node reports for the action it took equals the one the learner
computes for that action from the episode the trainer assembled from the topics (one
whole-episode sequence pass: the GRU's state, or the frames shifted along time). So the memory an
agent carries from step to step is the memory the learner reconstructs, and V-trace's ratio is 1
on an episode the current policy acted. Real central_trainer, arena_node and five agent_nodes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from std_msgs.msg import String, UInt8MultiArray
from test_ros_arena import make_rig

import sim
from ivrl_ros.learning.acting import Actor, behaviour_log_probs
from ivrl_ros.learning.episodes import batch_from_episodes
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos

pytestmark = pytest.mark.timeout(300)
SCENARIO = "heterogeneous_melee"
INFO = sim.make_env(SCENARIO).get_env_info()


@pytest.mark.parametrize("algorithm, offset", [("ivdac_mix", 101), ("ivdac_mix_fast", 103)])
@pytest.mark.slow
def test_reported_log_probs_equal_the_learners_sequence_pass(tmp_path, algorithm, offset):
    nodes, probe = make_rig(tmp_path, offset)
    dump = tmp_path / "episodes"
    try:
        weights = probe.listen(tc.TRAINER_WEIGHTS, UInt8MultiArray, qos.LATCHED_QOS)
        specs = probe.listen(tc.TRAINER_ACTOR_SPEC, String, qos.LATCHED_QOS)
        # no update during the test (1000 episodes per batch): every action is version 0's
        nodes.start(
            "trainer",
            "central_trainer",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            f"algorithm:={algorithm}",
            "-p",
            "batch_episodes:=1000",
            "-p",
            f"checkpoint_path:={tmp_path / 'ck.pt'}",
            "-p",
            f"episode_dump_dir:={dump}",
            "-p",
            "grace_seconds:=1.0",
        )
        nodes.start(
            "arena",
            "arena_node",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "seed:=5",
            "-p",
            "wait_for_trainer:=true",
            "-p",
            "step_timeout:=2.0",
        )
        for robot in INFO["agent_names"]:
            nodes.start(robot, "agent_node", "--ros-args", "-r", f"__ns:=/{robot}", "-p", "seed:=1")
        try:
            probe.wait_for(
                lambda: weights and specs and any(dump.glob("episode_*.npz")),
                150,
                "the trainer's weights and spec and an assembled episode",
            )
        except TimeoutError as e:
            raise TimeoutError(f"{e}\n--- trainer log ---\n{nodes.log('trainer')[-3000:]}") from e
        spec = tc.decode_json(specs[-1], "actor spec")
        actor = Actor(spec["algo"], spec["env_info"], spec.get("needs_preset"))
        assert actor.config.name == algorithm
        assert actor.load_weights_blob(tc.decode_blob(weights[-1])) == 0
        with np.load(sorted(dump.glob("episode_*.npz"))[0]) as f:
            ep = SimpleNamespace(**{k: f[k] for k in f.files})
    finally:
        nodes.stop_all()
        probe.close()
    T = len(ep.actions)
    live = (ep.versions >= 0) & ep.avail[:T, :, 1:].any(-1)  # a live robot's own action
    assert live.sum() >= 10 and np.all(ep.versions[live] == 0)
    assert np.all(ep.behaviour_logp[live] <= 0) and np.mean(ep.behaviour_logp[live] < 0) > 0.9
    learner = behaviour_log_probs(actor, batch_from_episodes([ep]))[0].numpy()
    np.testing.assert_allclose(learner[live], ep.behaviour_logp[live], atol=2e-5)
