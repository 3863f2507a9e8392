"""The deployed policy as an average of the actor's weights (algo.policy_average_rate,
learning/averaging.py): it is the exponential moving average of the weights after each update, it
does not change training, a checkpoint deploys it and a resumed run continues it."""

from __future__ import annotations

import pytest
import torch
from test_learning_learner import setup

from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.config import AlgoConfig, build_train_config
from ivrl_ros.learning.evaluate import evaluate
from ivrl_ros.learning.train import Trainer
from ivrl_ros.learning.training_state import TrainingState
from sim.config import ConfigError


def test_average_is_the_ema_of_the_weights_after_each_update_and_leaves_training_alone():
    rate = 0.3
    actor, learner, runner = setup(n_envs=4, policy_average_rate=rate)
    plain_actor, plain_learner, plain_runner = setup(n_envs=4)
    want = None
    for _ in range(4):
        m = learner.update(runner.run()[0])
        plain = plain_learner.update(plain_runner.run()[0])
        assert m["loss"] == plain["loss"]  # the learner's own weights act and learn as without it
        w = {k: v.detach().clone() for k, v in actor.state_dict().items()}
        want = w if want is None else {k: (1 - rate) * want[k] + rate * w[k] for k in w}
    avg = learner.policy_average.state_dict()
    assert all(torch.allclose(avg[k], want[k], atol=1e-6) for k in want)
    assert not all(torch.equal(avg[k], actor.state_dict()[k]) for k in want)
    for k, v in actor.state_dict().items():
        assert torch.equal(v, plain_actor.state_dict()[k]), k


def test_config_checks_the_rate_and_the_learner():
    with pytest.raises(ConfigError, match="policy_average_rate: must be in \\[0, 1\\]"):
        AlgoConfig(policy_average_rate=1.5)
    with pytest.raises(ConfigError, match="only the 'ivdac' learner"):
        AlgoConfig(learner="mappo", policy_average_rate=0.1)
    with pytest.raises(ConfigError, match="only the 'ivdac' learner"):
        AlgoConfig(learner="mappo", lr_anneal_steps=1000)


def test_a_run_evaluates_checkpoints_and_resumes_the_average(tmp_path):
    cfg = build_train_config(
        None,
        "ivdac_mix",
        "heterogeneous_melee",
        0,
        [
            "total_env_steps=300",
            "eval_every=100000",
            "eval_episodes=2",
            "batch_episodes=2",
            "log_every=100",
            "checkpoint_every=100000",
            "tensorboard=false",
            "progress=false",
            "algo.policy_average_rate=0.2",
        ],
    )
    tr = Trainer(cfg, run_dir=tmp_path / "run")
    tr.train()
    path = tmp_path / "run" / "checkpoint.pt"
    own = tr.actor.state_dict()
    avg = tr.state.policy_average.state_dict()
    deployed = Actor.from_checkpoint(path).state_dict()
    learner = Actor.from_checkpoint(path, weights="learner").state_dict()
    assert all(torch.equal(deployed[k], avg[k]) and torch.equal(learner[k], own[k]) for k in own)
    assert not all(torch.equal(avg[k], own[k]) for k in own)
    with tr.state.deployed() as actor:  # the trainer's evaluations see the average ...
        assert all(torch.equal(actor.state_dict()[k], avg[k]) for k in own)
    assert all(torch.equal(tr.actor.state_dict()[k], own[k]) for k in own)  # ... then its own
    resumed = TrainingState.from_checkpoint(path, resume=True)
    assert all(torch.equal(resumed.policy_average.state_dict()[k], avg[k]) for k in own)
    assert all(torch.equal(resumed.actor.state_dict()[k], own[k]) for k in own)
    warm = TrainingState.from_checkpoint(path, resume=False)
    assert warm.policy_average.state_dict() is None  # a warm start averages from its next update
    # evaluate (like every deployment path) builds its actor with Actor.from_checkpoint
    assert evaluate(path, episodes=4, n_envs=2)["policy_version"] == tr.actor.version
    with pytest.raises(ValueError, match="weights: 'deployed' or 'learner'"):
        Actor.from_checkpoint(path, weights="online")
