"""Needs-weight regularisers: KL to a character prior (needs_kl_coef) and the needs-network
learning-rate anneal (needs_lr_anneal_steps); the whole-learner lr anneal and the policy entropy
anneal (entropy_anneal_steps, entropy_anneal_final). All off by default."""

import pytest
import torch
from test_learning_learner import _needs_weights, setup

from ivrl_ros.learning.config import AlgoConfig, ConfigError
from ivrl_ros.learning.learner import needs_kl


def test_kl_regularised_linear_objective_has_tilted_prior_optimum():
    # min_z -(w . A) + lam * KL(w || p), w = softmax(z)  =>  w* ∝ p * exp(A / lam)
    p = torch.tensor([0.25, 0.25, 0.25, 0.25])
    A = torch.tensor([0.3, -0.2, 0.1, 0.0])
    lam = 0.2
    z = torch.zeros(4, requires_grad=True)
    opt = torch.optim.Adam([z], lr=0.05)
    mask = torch.ones(())
    for _ in range(2000):
        w = torch.softmax(z, -1)
        loss = -(w * A).sum() + lam * needs_kl(w, p, mask)
        opt.zero_grad()
        loss.backward()
        opt.step()
    want = p * torch.exp(A / lam)
    want = want / want.sum()
    assert torch.allclose(torch.softmax(z, -1), want, atol=2e-3)
    assert float(needs_kl(p, p, mask)) == 0.0
    assert float(needs_kl(torch.tensor([1.0, 0, 0, 0]), p, mask)) > 1.38  # log 4


def test_defaults_are_off():
    c = AlgoConfig()
    assert c.needs_kl_coef == 0.0 and c.needs_lr_anneal_steps == 0
    actor, learner, runner = setup()
    assert len(learner.optimizer.param_groups) == 1  # same optimiser as before the options
    L = learner.losses(runner.run()[0])
    assert "needs_kl" not in L
    assert "needs_lr" not in learner.update(runner.run()[0])


def test_kl_keeps_learned_weights_near_prior():
    # same toy as test_needs_network_learns_paying_category: unregularised weights go > 0.85;
    # with a strong KL to the uniform prior they must stay close to 0.5
    free = setup(n_envs=8, gamma=0.0)
    reg = setup(n_envs=8, gamma=0.0, needs_kl_coef=1.0)
    for _actor, learner, runner in (free, reg):
        for _ in range(60):
            m = learner.update(runner.run()[0])
    assert "needs_kl" in m
    w_free, w_reg = _needs_weights(free[0]), _needs_weights(reg[0])
    assert w_free[0, 0] > 0.85 and w_free[1, 1] > 0.85, w_free
    assert w_reg[0, 0] < 0.7 and w_reg[1, 1] < 0.7, w_reg
    # but still tilted towards the paying category (a bounded tilt, not frozen at the prior)
    assert w_reg[0, 0] > 0.5 and w_reg[1, 1] > 0.5, w_reg


def test_needs_lr_anneals_to_zero_and_freezes_only_the_needs_network():
    actor, learner, runner = setup(n_envs=8, gamma=0.0, needs_lr_anneal_steps=100)
    assert len(learner.optimizer.param_groups) == 2
    b = runner.run()[0]
    assert b.env_steps > 0
    lrs = []
    for _ in range(40):
        lrs.append(learner.update(runner.run()[0])["needs_lr"])
        if learner.env_steps >= 100:
            break
    assert lrs[0] == learner.cfg.lr and all(x >= y for x, y in zip(lrs, lrs[1:]))
    assert learner.needs_lr() == 0.0
    needs0 = [p.detach().clone() for p in actor.needs.parameters()]
    pol0 = [p.detach().clone() for p in actor.policy.parameters()]
    m = learner.update(runner.run()[0])
    assert m["needs_lr"] == 0.0
    assert all(torch.equal(a, p) for a, p in zip(needs0, actor.needs.parameters()))
    assert not all(torch.equal(a, p) for a, p in zip(pol0, actor.policy.parameters()))
    assert learner.optimizer.param_groups[0]["lr"] == learner.cfg.lr


def test_lr_anneal_scales_every_group_and_freezes_the_whole_learner_at_its_end():
    # lr_anneal_steps composes with the needs network's own rate (needs_lr_scale 0.1 here)
    actor, learner, runner = setup(n_envs=8, gamma=0.0, lr_anneal_steps=100, needs_lr_scale=0.1)
    assert len(learner.optimizer.param_groups) == 2
    lrs = []
    while learner.env_steps < 100:
        m = learner.update(runner.run()[0])
        lrs.append((m["lr"], m["needs_lr"]))
    lr = learner.cfg.lr
    assert lrs[0] == (lr, 0.1 * lr)
    assert all(a >= c and b >= d for (a, b), (c, d) in zip(lrs, lrs[1:])) and lrs[-1][0] < lr
    assert all(abs(b - 0.1 * a) < 1e-12 for a, b in lrs)
    frozen = [p.detach().clone() for p in learner.params]
    m = learner.update(runner.run()[0])
    assert (m["lr"], m["needs_lr"]) == (0.0, 0.0)
    assert all(torch.equal(a, p) for a, p in zip(frozen, learner.params))


def _entropy_bonus_in_loss(learner, runner) -> float:
    """What one more nat of policy entropy takes off the loss, on a fresh batch."""
    L = learner.losses(runner.run()[0])
    more = dict(L, entropy=L["entropy"] + 1.0)
    return float(learner.total_loss(L) - learner.total_loss(more))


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
    assert setup()[1].entropy_coef() == AlgoConfig().entropy_coef  # off by default


def test_entropy_anneal_ends_at_its_final_fraction_and_holds_it():
    actor, learner, runner = setup(
        n_envs=8, gamma=0.0, entropy_anneal_steps=100, entropy_anneal_final=0.3
    )
    c0 = learner.cfg.entropy_coef
    coefs = []
    while learner.env_steps < 200:
        learner.update(runner.run()[0])
        coefs.append(learner.entropy_coef())
    assert all(a >= b for a, b in zip(coefs, coefs[1:])) and coefs[0] < c0
    assert abs(coefs[-1] - 0.3 * c0) < 1e-12 and min(coefs) >= 0.3 * c0 - 1e-12
    assert abs(_entropy_bonus_in_loss(learner, runner) - 0.3 * c0) < 1e-6


def test_entropy_anneal_final_outside_0_1_is_a_config_error():
    for bad in (-0.1, 1.5):
        with pytest.raises(ConfigError, match="entropy_anneal_final"):
            AlgoConfig(entropy_anneal_steps=100, entropy_anneal_final=bad)


def test_entropy_anneal_final_without_the_anneal_is_a_config_error():
    with pytest.raises(ConfigError, match="without algo.entropy_anneal_steps"):
        AlgoConfig(entropy_anneal_final=0.3)
    AlgoConfig(entropy_anneal_steps=100, entropy_anneal_final=0.3)  # with it: valid
