"""The IVDAC learner's schedules: the needs network's own learning rate (needs_lr_scale), the
critic warm-up of the needs loss (needs_warmup_steps) and the policy entropy anneal
(entropy_anneal_steps)."""

import torch
from test_learning_learner import setup

from ivrl_ros.learning.algo_config import IVDACConfig


def test_needs_lr_scale_gives_the_needs_network_its_own_rate():
    actor, learner, runner = setup(n_envs=8, gamma=0.0, needs_lr_scale=0.1)
    groups = learner.optimizer.param_groups
    assert len(groups) == 2
    needs = {id(p) for p in actor.needs.parameters()}
    assert {id(p) for p in groups[1]["params"]} == needs
    assert not needs & {id(p) for p in groups[0]["params"]}
    assert (groups[0]["lr"], groups[1]["lr"]) == (learner.cfg.lr, 0.1 * learner.cfg.lr)
    # scale 1: one group, the same optimiser as without the option
    assert len(setup(needs_lr_scale=1.0)[1].optimizer.param_groups) == 1


def test_needs_warmup_keeps_the_needs_loss_out_until_its_end():
    actor, learner, runner = setup(n_envs=8, gamma=0.0, needs_warmup_steps=100)
    L = learner.losses(runner.run()[0])
    more = dict(L, needs=L["needs"] + 1.0)
    assert float((learner.total_loss(more) - learner.total_loss(L)).detach()) == 0.0
    needs0 = [p.detach().clone() for p in actor.needs.parameters()]
    learner.update(runner.run()[0])  # the needs network gets no gradient in the warm-up
    assert all(torch.equal(a, p) for a, p in zip(needs0, actor.needs.parameters()))
    while learner.env_steps < 100:
        learner.update(runner.run()[0])
    delta = float((learner.total_loss(more) - learner.total_loss(L)).detach())
    assert abs(delta - learner.cfg.needs_coef) < 1e-6


def _entropy_bonus_in_loss(learner, runner) -> float:
    """What one more nat of policy entropy takes off the loss, on a fresh batch."""
    L = learner.losses(runner.run()[0])
    more = dict(L, entropy=L["entropy"] + 1.0)
    return float((learner.total_loss(L) - learner.total_loss(more)).detach())


def test_entropy_bonus_anneals_to_zero_in_the_loss():
    actor, learner, runner = setup(n_envs=8, gamma=0.0, entropy_anneal_steps=100)

    def bonus_in_loss() -> float:
        return _entropy_bonus_in_loss(learner, runner)

    assert abs(bonus_in_loss() - learner.cfg.entropy_coef) < 1e-6
    coefs = []
    while learner.env_steps < 100:
        learner.update(runner.run()[0])
        coefs.append(learner.entropy_coef())
        assert abs(bonus_in_loss() - coefs[-1]) < 1e-6
    assert all(a >= b for a, b in zip(coefs, coefs[1:])) and 0 < coefs[0] < learner.cfg.entropy_coef
    assert coefs[-1] == 0.0 and bonus_in_loss() == 0.0
    off = setup(entropy_anneal_steps=0)[1]
    assert off.entropy_coef() == IVDACConfig().entropy_coef
