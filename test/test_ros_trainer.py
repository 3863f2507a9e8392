"""central_trainer as a real process: episodes assembled from topics alone equal a direct sim
replay, updates publish higher versions, bad input is rejected, a killed trainer resumes, and a
fast-trainer checkpoint warm-starts it. The test node plays the robots; arena_node is real."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from scripted_team import ScriptedTeam
from std_msgs.msg import Float32MultiArray, String, UInt8MultiArray

import sim
from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.training_state import TrainingState, new_actor
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(300)
SCENARIO = "heterogeneous_melee"
SEED = 4
REPO = Path(__file__).resolve().parents[1]
INFO = sim.make_env(SCENARIO).get_env_info()


class Rig:
    def __init__(self, tmp: Path):
        self.tmp = tmp
        domain = procs.unique_domain_id(os.getpid() + 37)
        env = procs.ros_env(domain)
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.nodes = procs.NodeGroup(env, tmp / "logs", cwd=str(REPO))
        self.probe = p = Probe("trainer_test", domain_id=domain)
        p.listen_rosout()
        self.team = ScriptedTeam(p, INFO["obs_shape"], INFO["n_actions"], INFO["n_needs"])
        for r in INFO["agent_names"]:
            self.team.join(r)
        self.weights = p.listen(
            tc.TRAINER_WEIGHTS, UInt8MultiArray, qos.LATCHED_QOS, self.on_weights
        )
        self.metrics = p.listen(tc.TRAINER_METRICS, String, qos.EVENTS_QOS)
        # every step the arena applied, from its first: an episode is replayed after the ones
        # before it (the physics remembers contacts across episodes: sim/arena.py)
        self.steps = p.listen(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
        self.ck = tmp / "trainer.pt"
        self.dump = tmp / "episodes"

    def on_weights(self, msg):
        self.team.version = ckpt.blob_version(tc.decode_blob(msg))  # the robots hot-swap

    @property
    def version(self) -> int:
        return ckpt.blob_version(tc.decode_blob(self.weights[-1])) if self.weights else -1

    def kill_trainers(self) -> None:
        """SIGKILL every central_trainer of the rig, whichever test started it (any order)."""
        for name in [n for n in self.nodes.procs if n.startswith("trainer")]:
            self.nodes.kill(name)

    def start_trainer(self, name="trainer", *extra: str):
        self.nodes.start(
            name,
            "central_trainer",
            *extra,
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "batch_episodes:=2",
            "-p",
            f"checkpoint_path:={self.ck}",
            "-p",
            f"episode_dump_dir:={self.dump}",
            "-p",
            "grace_seconds:=1.0",
        )

    def close(self):
        self.nodes.stop_all()
        self.probe.close()


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = Rig(tmp_path_factory.mktemp("trainer"))
    try:
        r.start_trainer()
        try:
            r.probe.wait_for(lambda: r.weights, 90, "the trainer's initial weights")
        except TimeoutError as e:
            raise TimeoutError(f"{e}\n--- trainer log ---\n{r.nodes.log('trainer')[-4000:]}") from e
        assert r.version == 0
        r.nodes.start(
            "arena",
            "arena_node",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            f"seed:={SEED}",
            "-p",
            "wait_for_trainer:=true",
            "-p",
            "step_timeout:=2.0",
        )
        yield r
    finally:
        r.close()


def test_episode_assembled_from_topics_equals_direct_sim_replay(rig):
    rig.probe.wait_for(lambda: any(rig.dump.glob("episode_*.npz")), 120, "an assembled episode")
    path = sorted(rig.dump.glob("episode_*.npz"))[0]
    e = int(path.stem.split("_")[1])
    ep = np.load(path)
    applied: dict[int, list] = {}
    for m in rig.steps:
        try:
            rec = tc.decode_step(m, INFO["n_agents"])
        except tc.ContractError:  # the junk test_bad_input_... sends (this node reads it too)
            continue
        applied.setdefault(rec.episode, []).append(rec)
    missing = [k for k in range(e) if k not in applied or not applied[k][-1].done]
    assert not missing and all(
        [r.step for r in applied[k]] == list(range(len(applied[k]))) for k in range(e)
    ), f"the probe missed steps of episodes {missing} before episode {e}"
    env = sim.make_env(SCENARIO, seed=0)
    for k in range(e):  # the arena's env played these first
        env.reset(seed=sim.episode_seed(SEED, k))
        for r in applied[k]:
            env.step(r.actions)
    obs, state = env.reset(seed=sim.episode_seed(SEED, e))
    T = len(ep["actions"])
    assert T >= 1 and ep["obs"].shape == (T + 1, INFO["n_agents"], INFO["obs_shape"])
    for t in range(T):
        np.testing.assert_array_equal(ep["obs"][t], env.get_obs(), err_msg=f"obs step {t}")
        np.testing.assert_array_equal(ep["state"][t], env.get_state(), err_msg=f"state {t}")
        np.testing.assert_array_equal(ep["avail"][t], env.get_avail_actions(), err_msg=f"avail {t}")
        r, done, info = env.step(ep["actions"][t])
        np.testing.assert_array_equal(ep["utilities"][t], env.get_utilities())
        assert ep["extrinsic"][t] == np.float32(r)
        assert done == (t == T - 1)
        assert ep["terminated"][t] == (1.0 if done and not info["episode_limit"] else 0.0)
    np.testing.assert_array_equal(ep["obs"][T], env.get_obs())
    np.testing.assert_array_equal(ep["state"][T], env.get_state())
    # needs weights and versions are the robots' own records
    alive = ep["avail"][:T, :, 1:].any(-1)
    np.testing.assert_allclose(ep["needs_w"][alive], 1.0 / INFO["n_needs"])
    assert np.all(ep["versions"][alive] >= 0)


def test_update_publishes_higher_version_metrics_and_checkpoint(rig):
    rig.probe.wait_for(lambda: rig.version >= 2, 120, "two updates")
    m = tc.decode_json(rig.metrics[-1], "metrics")
    assert m["policy_version"] >= 1 and m["updates"] >= 1 and m["episodes_used"] >= 2
    assert set(m["needs_w"]) == set(INFO["need_names"])
    assert np.isfinite(m["loss_loss"])
    data = ckpt.load_checkpoint(rig.ck)
    assert data["policy_version"] >= 1 and data["optimizer"] is not None


def test_bad_input_is_rejected_and_training_continues(rig):
    p = rig.probe
    p.publisher(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
    p.publisher(tc.robot_topic("ugv_0", tc.UTILITY), Float32MultiArray, qos.LOCKSTEP_QOS)
    p.wait_subscribed(tc.ARENA_STEP, 1)
    p.wait_subscribed(tc.robot_topic("ugv_0", tc.UTILITY), 1)
    bad_u = tc.encode_utility(0, 0, np.array([0.0, np.nan, 0.0, 0.0], np.float32))
    for topic, msg, error in (
        (tc.ARENA_STEP, Float32MultiArray(data=[1.0, 2.0, 3.0]), "step result: expected"),
        (tc.robot_topic("ugv_0", tc.UTILITY), bad_u, "utility: non-finite"),
    ):
        line = f"rejected message on {topic}: {error}"

        def refused(topic=topic, msg=msg, line=line) -> bool:
            """Send until refused: the trainer's reader may match the new writer only after
            the writer saw it (a first message would be lost); at most a line a second."""
            if p.logs("central_trainer", Log.ERROR, line):
                return True
            p.publish(topic, msg)
            return False

        p.wait_for(refused, 20, line, poll=0.3)
    v = rig.version
    p.wait_for(lambda: rig.version > v, 120, "another update after bad input")


@pytest.mark.slow
def test_killed_trainer_resumes_from_its_checkpoint(rig):
    p = rig.probe
    p.wait_for(lambda: rig.ck.exists(), 60, "a checkpoint")
    rig.kill_trainers()  # SIGKILL: no chance to clean up
    saved = ckpt.load_checkpoint(rig.ck)["policy_version"]
    n_logs = len(p.logs("central_trainer", None, "resumed"))
    rig.start_trainer("trainer2", "--resume")
    p.wait_for(lambda: len(p.logs("central_trainer", None, "resumed")) > n_logs, 90, "resume")
    assert f"policy version {saved}" in p.logs("central_trainer", None, "resumed")[-1].msg
    p.wait_for(lambda: rig.version > saved, 150, "an update after resuming")


@pytest.mark.slow
def test_warm_start_from_a_fast_trainer_checkpoint(rig):
    rig.kill_trainers()
    warm = rig.tmp / "fast.pt"
    TrainingState(new_actor(SCENARIO, seed=9, version=40)).save(warm)
    rig.start_trainer("trainer3", "--ros-args", "-p", f"init_checkpoint:={warm}")
    rig.probe.wait_for(lambda: rig.version >= 40, 90, "warm-started weights")
    rig.probe.wait_for(
        lambda: rig.probe.logs("central_trainer", None, f"warm start {warm}"),
        20,
        "the warm-start log line",
    )


@pytest.mark.slow
def test_central_trainer_resumes_a_fast_trainer_run(rig, tmp_path):
    """A fast-trainer checkpoint, resumed by the real node: version, counters and the fast
    trainer's own metadata carry on in the checkpoints central_trainer writes."""
    from ivrl_ros.learning.config import build_train_config
    from ivrl_ros.learning.train import Trainer

    rig.kill_trainers()
    cfg = build_train_config(
        None,
        "ivdac_mix",
        SCENARIO,
        5,
        [
            "total_env_steps=200",
            "eval_every=100000",
            "eval_episodes=2",
            "batch_episodes=2",
            "tensorboard=false",
            "progress=false",
        ],
    )
    fast = Trainer(cfg, run_dir=tmp_path / "fast").train()
    rig.ck.write_bytes((tmp_path / "fast" / "checkpoint.pt").read_bytes())
    v = fast["updates"]
    p = rig.probe
    n_logs = len(p.logs("central_trainer", None, "resumed"))
    rig.start_trainer("trainer4", "--resume")
    p.wait_for(lambda: len(p.logs("central_trainer", None, "resumed")) > n_logs, 90, "resume")
    assert f"policy version {v}" in p.logs("central_trainer", None, "resumed")[-1].msg

    def resumed_checkpoint():
        try:
            return ckpt.load_checkpoint(rig.ck)["train_state"].get("source") == "central_trainer"
        except ckpt.CheckpointError:
            return False

    try:
        p.wait_for(resumed_checkpoint, 150, "a checkpoint written after resuming")
    except TimeoutError as e:  # say why: seen once in a full-suite run (2026-12-17), not alone
        raise TimeoutError(
            f"{e}\n--- trainer4 log ---\n{rig.nodes.log('trainer4')[-4000:]}"
            f"\n--- arena log ---\n{rig.nodes.log('arena')[-2000:]}"
        ) from None
    data = ckpt.load_checkpoint(rig.ck)
    ts = data["train_state"]
    assert data["policy_version"] > v
    assert ts["updates"] == fast["updates"] + (data["policy_version"] - v)
    assert ts["env_steps"] > fast["env_steps"] and ts["episodes"] > fast["episodes"]
    assert ts["train_config"]["seed"] == 5  # what the fast trainer stored is kept


def _own_domain(tmp_path: Path, offset: int, name: str) -> tuple[procs.NodeGroup, Probe]:
    """A node group and a probe on a ROS domain of this test's own (no rig)."""
    domain = procs.unique_domain_id(os.getpid() + offset)
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return procs.NodeGroup(env, tmp_path / "logs", cwd=str(REPO)), Probe(name, domain_id=domain)


@pytest.mark.slow
def test_an_arena_of_another_env_stops_the_trainer(tmp_path):
    nodes, probe = _own_domain(tmp_path, 53, "mismatch_test")
    try:
        proc = nodes.start(
            "trainer",
            "central_trainer",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            f"checkpoint_path:={tmp_path / 'c.pt'}",
        )
        other = sim.make_env("homogeneous_long_range").get_env_info()
        probe.publisher(tc.ARENA_INFO, String, qos.LATCHED_QOS)
        probe.publish(
            tc.ARENA_INFO,
            tc.encode_json(
                {"scenario": "homogeneous_long_range", "env_info": dict(other), "mode": "lockstep"}
            ),
        )
        probe.wait_for(lambda: proc.poll() is not None, 90, "the trainer to stop")
        assert proc.returncode != 0
        log = nodes.log("trainer")
        assert (
            "arena does not match the trainer's env: scenario: arena 'homogeneous_long_range'"
            in log
        )
        assert not (tmp_path / "c.pt").exists()  # no update ran
    finally:
        nodes.stop_all()
        probe.close()


@pytest.mark.slow
def test_algo_overrides_set_fields_of_fresh_weights_and_a_typo_stops_the_trainer(tmp_path):
    nodes, probe = _own_domain(tmp_path, 59, "overrides_test")
    spec = probe.listen(tc.TRAINER_ACTOR_SPEC, String, qos.LATCHED_QOS)
    try:
        typo = nodes.start(
            "typo",
            "central_trainer",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "algo_overrides:=lr=0.002 entropy_coeff=0.02",
            "-p",
            f"checkpoint_path:={tmp_path / 'typo.pt'}",
        )
        nodes.start(
            "good",
            "central_trainer",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "algo_overrides:=lr=0.002 model.hidden=32",
            "-p",
            f"checkpoint_path:={tmp_path / 'good.pt'}",
        )
        probe.wait_for(lambda: typo.poll() is not None and spec, 90, "the typo to stop, the spec")
        assert typo.returncode != 0 and "entropy_coeff" in nodes.log("typo")
        algo = tc.decode_json(spec[-1], "actor spec")["algo"]
        assert (algo["lr"], algo["model"]["hidden"], algo["name"]) == (0.002, 32, "ivdac_mix")
        probe.wait_for(
            lambda: "fresh weights (lr=0.002 model.hidden=32)" in nodes.log("good"),
            30,
            "the trainer's start line",
        )  # logged just after the spec is published
    finally:
        nodes.stop_all()
        probe.close()
