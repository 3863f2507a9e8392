"""Dead robots reach no loss; the mirror-descent needs objective has a bounded, interior optimum
that does not depend on a category's scale."""

from __future__ import annotations

import pytest
import torch
from test_learning_learner import _needs_weights, setup

from ivrl_ros.learning.episodes import live_agent_steps
from ivrl_ros.learning.learners import make_learner
from ivrl_ros.learning.learners.ivdac import mirror_target
from ivrl_ros.learning.runner import EnvFactory, EpisodeRunner, InprocArenas
from ivrl_ros.learning.training_state import new_actor


def _melee_batch_with_deaths(algo: str):
    actor = new_actor("heterogeneous_melee", algo, seed=0)
    learner = make_learner(actor, actor.env_info, actor.config)
    arenas = InprocArenas(EnvFactory("heterogeneous_melee"), 6, 0)
    for _ in range(5):
        batch, _ = EpisodeRunner(arenas, actor, actor.env_info).run()
        live = live_agent_steps(batch.avail, batch.mask)
        if ((live == 0) & (batch.mask[..., None] > 0)).any():
            arenas.close()
            return actor, learner, batch
    raise AssertionError("no robot died in 30 random-policy melee episodes")


def test_changing_a_dead_robots_outputs_changes_no_loss():
    for algo in ("ivdac_mix", "ivdac_mix_paper", "vdac_mix", "ivrl_coward"):
        actor, learner, batch = _melee_batch_with_deaths(algo)
        base = {k: v.item() for k, v in learner.losses(batch).items()}
        dead = batch.avail[..., 1:].sum(-1) == 0  # [B, T+1, n] incl. padding
        g = torch.Generator().manual_seed(1)
        obs = batch.obs.clone()
        obs[dead] = torch.randn(obs[dead].shape, generator=g) * 5.0  # other outputs from the nets
        needs_w = batch.needs_w.clone()
        needs_w[dead[:, :-1]] = torch.softmax(
            torch.randn(needs_w[dead[:, :-1]].shape, generator=g), -1
        )
        other = type(batch)(**{**batch.__dict__, "obs": obs, "needs_w": needs_w})
        # the outputs did change ...
        z0 = actor.sequence_outputs(batch.obs)[0][dead]
        z1 = actor.sequence_outputs(obs)[0][dead]
        assert not torch.allclose(z0, z1)
        # ... and no loss term did
        after = {k: v.item() for k, v in learner.losses(other).items()}
        for k in base:
            assert after[k] == base[k], (algo, k, base[k], after[k])


def test_mirror_target_is_the_prior_without_signal_and_scale_free():
    p = torch.tensor([0.4, 0.3, 0.2, 0.1])
    live = torch.ones(2, 3, 2)
    zero = torch.zeros(2, 3, 2, 4)
    torch.testing.assert_close(mirror_target(zero, live, p, 1.0), p.expand(2, 3, 2, 4))
    a = torch.randn(2, 3, 2, 4, generator=torch.Generator().manual_seed(0))
    scaled = a * torch.tensor([10.0, 1.0, 0.1, 3.0]) + torch.tensor([5.0, -2.0, 0.0, 1.0])
    torch.testing.assert_close(mirror_target(a, live, p, 0.5), mirror_target(scaled, live, p, 0.5))
    # the batch-mean tilt is zero: on average, log w* - log p has no preferred category
    t = mirror_target(a, live, p, 100.0)
    torch.testing.assert_close(t.mean((0, 1, 2)), p, atol=2e-3, rtol=0)
    # dead agent-steps neither count in the standardisation nor change it
    live2 = live.clone()
    live2[0, 0, 0] = 0
    a2 = a.clone()
    a2[0, 0, 0] = 1e6
    torch.testing.assert_close(
        mirror_target(a2, live2, p, 1.0)[live2 > 0], mirror_target(a, live2, p, 1.0)[live2 > 0]
    )


@pytest.mark.slow
def test_mirror_needs_tilt_towards_the_paying_category_but_stay_interior():
    # the toy where the paper's linear objective drives the weights to a corner (> 0.85)
    paper = setup(n_envs=8, gamma=0.0)
    mirror = setup(n_envs=8, gamma=0.0, needs_grad="mirror", needs_temperature=1.0)
    for _actor, learner, runner in (paper, mirror):
        for _ in range(60):
            learner.update(runner.run()[0])
    w_paper, w_mirror = _needs_weights(paper[0]), _needs_weights(mirror[0])
    assert w_paper[0, 0] > 0.85 and w_paper[1, 1] > 0.85, w_paper
    assert 0.5 < w_mirror[0, 0] < 0.85 and 0.5 < w_mirror[1, 1] < 0.85, w_mirror
