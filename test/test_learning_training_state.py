"""One training state for both trainers: a checkpoint written by the fast trainer is resumed by
what central_trainer runs (TrainingState.from_checkpoint) with every part equal, and the other
way round; every counter survives a checkpoint; the batch layout is built one way."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.config import build_train_config
from ivrl_ros.learning.episodes import (
    Batch,
    EpisodeStats,
    batch_from_episodes,
    live_agent_steps,
    mean_needs_weight,
)
from ivrl_ros.learning.runner import EnvFactory, EpisodeRunner, InprocArenas
from ivrl_ros.learning.train import Trainer
from ivrl_ros.learning.training_state import (
    TrainingCounters,
    TrainingState,
    actor_from_spec,
    actor_spec,
    new_actor,
)
from sim.config import ConfigError

SCENARIO = "heterogeneous_melee"


def tiny_config(seed: int = 0, steps: int = 300):
    return build_train_config(
        None,
        "ivdac_mix",
        SCENARIO,
        seed,
        [
            f"total_env_steps={steps}",
            "eval_every=100000",
            "eval_episodes=2",
            "batch_episodes=2",
            "log_every=100",
            "checkpoint_every=100000",
            "tensorboard=false",
            "progress=false",
        ],
    )


def assert_same_state(a: TrainingState, b: TrainingState) -> None:
    """Weights, optimiser state, version and counters of two training states are equal."""
    assert a.actor.version == b.actor.version
    assert dataclasses.asdict(a.counters) == dataclasses.asdict(b.counters)
    for sa, sb in (
        (a.actor.state_dict(), b.actor.state_dict()),
        (a.learner.state_dict(), b.learner.state_dict()),
    ):
        assert sa.keys() == sb.keys()
        for k in sa:
            assert torch.equal(sa[k], sb[k]), k
    oa, ob = a.learner.optimizer.state_dict(), b.learner.optimizer.state_dict()
    assert oa["param_groups"] == ob["param_groups"]
    assert oa["state"].keys() == ob["state"].keys() and oa["state"]
    for k in oa["state"]:
        for name, v in oa["state"][k].items():
            assert torch.equal(torch.as_tensor(v), torch.as_tensor(ob["state"][k][name])), (k, name)


def test_fast_trainer_checkpoint_resumes_as_central_trainer_state(tmp_path):
    tr = Trainer(tiny_config(), run_dir=tmp_path / "fast")
    summary = tr.train()
    assert summary["updates"] > 0
    resumed = TrainingState.from_checkpoint(tmp_path / "fast" / "checkpoint.pt", resume=True)
    assert_same_state(tr.state, resumed)
    assert resumed.counters.env_steps == summary["env_steps"]
    assert resumed.counters.episodes == summary["episodes"]
    assert resumed.counters.updates == summary["updates"]
    assert resumed.learner.env_steps == summary["env_steps"]  # the needs-lr anneal continues
    assert resumed.meta["train_config"]["seed"] == 0  # the fast trainer's own metadata
    # a warm start takes the weights and the optimiser, not the counters
    warm = TrainingState.from_checkpoint(tmp_path / "fast" / "checkpoint.pt", resume=False)
    assert warm.actor.version == tr.actor.version and warm.counters == TrainingCounters()


def test_central_trainer_checkpoint_resumes_in_the_fast_trainer(tmp_path):
    # what central_trainer does: a fresh state, updates on assembled batches, save()
    state = TrainingState.fresh(SCENARIO, "ivdac_mix", seed=3)
    arenas = InprocArenas(EnvFactory(SCENARIO), 2, 11)
    runner = EpisodeRunner(arenas, state.actor, state.env_info)
    for _ in range(2):
        batch, stats = runner.run()
        state.learner.update(batch)
        state.counters.add_update(batch.env_steps, len(stats.won))
    arenas.close()
    run = tmp_path / "run"
    cfg = tiny_config(seed=3, steps=state.counters.env_steps + 200)
    Trainer(cfg, run_dir=run).close()  # lays out the run folder (config.yaml)
    state.save(run / "checkpoint.pt", source="central_trainer")
    tr = Trainer(cfg, run_dir=run, resume=True)
    try:
        assert_same_state(state, tr.state)
        assert tr.state.meta["source"] == "central_trainer"
    finally:
        tr.close()
    summary = Trainer(cfg, run_dir=run, resume=True).train()
    assert summary["env_steps"] >= cfg.total_env_steps
    assert summary["updates"] > state.actor.version


def test_every_counter_survives_a_checkpoint(tmp_path):
    state = TrainingState(new_actor(SCENARIO, "vdac_mix"))
    values = {
        "env_steps": 123,
        "episodes": 7,
        "updates": 5,
        "best_win": 0.75,
        "wall_s": 12.5,
        "last_eval": {"win_rate": 0.5},
    }
    assert set(values) == {f.name for f in dataclasses.fields(TrainingCounters)}, (
        "a new counter needs a value here"
    )
    state.counters = TrainingCounters(**values)
    state.save(tmp_path / "c.pt")
    back = TrainingState.from_checkpoint(tmp_path / "c.pt")
    assert dataclasses.asdict(back.counters) == values


def test_a_checkpoint_that_does_not_fit_is_a_checkpoint_error(tmp_path):
    TrainingState(new_actor("homogeneous_long_range", "ivdac_mix")).save(tmp_path / "other.pt")
    state = TrainingState.fresh(SCENARIO, "ivdac_mix")
    with pytest.raises(ckpt.CheckpointError, match="does not fit"):
        state.restore(ckpt.load_checkpoint(tmp_path / "other.pt"))


def test_actor_spec_round_trip():
    actor = new_actor(SCENARIO, "ivrl_coward", version=6)
    skeleton = actor_from_spec(actor_spec(actor))
    assert skeleton.version == 6 and skeleton.needs_preset == actor.needs_preset
    assert skeleton.arch_signature() == actor.arch_signature()
    assert skeleton.load_weights_blob(actor.weights_blob()) == 6
    for k, v in actor.state_dict().items():
        assert torch.equal(skeleton.state_dict()[k], v), k


class _Episode:
    def __init__(self, b: Batch, i: int):
        T = int(b.mask[i].sum())
        for f in ("obs", "state", "avail"):
            setattr(self, f, getattr(b, f)[i, : T + 1].numpy())
        for f in ("actions", "needs_w", "utilities", "extrinsic", "terminated"):
            setattr(self, f, getattr(b, f)[i, :T].numpy())


def test_runner_batch_equals_padding_its_episodes():
    actor = new_actor(SCENARIO, "ivdac_mix")
    arenas = InprocArenas(EnvFactory(SCENARIO), 3, 5)
    batch, stats = EpisodeRunner(arenas, actor, actor.env_info).run()
    arenas.close()
    again = batch_from_episodes([_Episode(batch, i) for i in range(3)])
    for f in dataclasses.fields(Batch):
        mine, theirs = getattr(batch, f.name), getattr(again, f.name)
        if mine is None or theirs is None:  # optional fields (behaviour_logp)
            assert mine is None and theirs is None, f.name
            continue
        assert torch.equal(mine, theirs), f.name
    same = EpisodeStats.of_batch(again, stats.won, stats.enemies_killed, stats.n_enemies)
    np.testing.assert_array_equal(same.needs_mean, stats.needs_mean)
    np.testing.assert_array_equal(same.length, stats.length)


def test_mean_needs_weight_counts_live_robots_only():
    avail = np.ones((1, 3, 2, 4), np.float32)
    avail[0, :, 1, 1:] = 0.0  # robot 1 is dead: only the no-op
    mask = np.array([[1.0, 1.0]], np.float32)
    needs_w = np.zeros((1, 2, 2, 2), np.float32)
    needs_w[0, :, 0] = [0.25, 0.75]
    needs_w[0, :, 1] = [1.0, 0.0]  # whatever a dead robot's weights are
    np.testing.assert_array_equal(live_agent_steps(avail, mask), [[[1, 0], [1, 0]]])
    np.testing.assert_allclose(mean_needs_weight(needs_w, avail, mask), [0.25, 0.75])
    live_t = live_agent_steps(torch.from_numpy(avail), torch.from_numpy(mask))
    assert torch.equal(live_t, torch.tensor([[[1.0, 0.0], [1.0, 0.0]]]))


def test_fast_trainer_episodes_follow_the_one_episode_seed_scheme(tmp_path):
    import sim

    tr = Trainer(tiny_config(seed=2, steps=1), run_dir=tmp_path / "r")
    try:
        seeds = [sim.episode_seed(2, e) for e in range(2)]
        batch, _ = tr.runner.run(seeds=seeds)
        for e, s in enumerate(seeds):
            env = sim.make_env(SCENARIO)
            obs, state = env.reset(seed=s)
            np.testing.assert_array_equal(batch.obs[e, 0].numpy(), obs)
            for t in range(int(batch.mask[e].sum())):
                env.step(batch.actions[e, t].numpy())
                np.testing.assert_array_equal(batch.obs[e, t + 1].numpy(), env.get_obs())
    finally:
        tr.close()
    assert sim.eval_episode_seed(2, 0) == sim.episode_seed(2, sim.seeding.HELD_OUT_EPISODE)
    with pytest.raises(ValueError):
        sim.episode_seed(2, sim.seeding.EPISODE_SEED_STRIDE)


def test_a_warm_start_may_override_algorithm_fields_a_resume_may_not(tmp_path):
    path = TrainingState.fresh(SCENARIO, "ivdac_mix", seed=1).save(tmp_path / "c.pt")
    warm = TrainingState.from_checkpoint(path, resume=False, algo_overrides=["lr=0.002"])
    assert warm.algo.lr == 0.002 and warm.algo.needs_grad == "mirror"
    with pytest.raises(ConfigError, match="resumed run keeps the algorithm"):
        TrainingState.from_checkpoint(path, resume=True, algo_overrides=["lr=0.002"])
    with pytest.raises(ConfigError, match="lrr"):
        TrainingState.from_checkpoint(path, resume=False, algo_overrides=["lrr=0.002"])
