"""Dead robots reach no loss; the mirror-descent needs objective has a bounded, interior optimum
that does not depend on a category's scale."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_learning_learner import _needs_weights, setup

from ivrl_ros.learning.episodes import live_agent_steps
from ivrl_ros.learning.learner import make_learner, mirror_target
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
    for algo in (
        "ivdac_mix",
        "vdac_mix",
        "ivdac_mix_mirror",
        "ivdac_mix_meta",
        "ivdac_mix_extvalue",
    ):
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


def test_directional_logp_is_the_gradient_dot_direction():
    from ivrl_ros.learning.learner import directional_logp

    actor, learner, runner = setup(n_envs=2)
    b = runner.run()[0]
    params = list(actor.policy.parameters())
    g = torch.Generator().manual_seed(3)
    direction = [torch.randn(p.shape, generator=g) for p in params]
    got = directional_logp(actor, b, direction)
    T = b.actions.shape[1]
    from ivrl_ros.learning.networks import masked_logits

    lg = masked_logits(actor.sequence_logits(b.obs)[:, :T], b.avail[:, :T])
    logp = torch.log_softmax(lg, -1).gather(-1, b.actions.unsqueeze(-1)).squeeze(-1)
    for idx in [(0, 0, 0), (1, 2, 1), (0, T - 1, 1)]:
        grads = torch.autograd.grad(logp[idx], params, retain_graph=True)
        want = sum((gr * d).sum() for gr, d in zip(grads, direction))
        assert float(got[idx]) == pytest.approx(float(want), rel=2e-2, abs=1e-4), idx


def test_meta_needs_loss_reaches_only_the_needs_network_and_ext_critic_only_its_own():
    from test_learning_learner import touched

    actor, learner, runner = setup(needs_grad="meta")
    L = learner.losses(runner.run()[0])
    mods = {
        "policy": actor.policy,
        "needs": actor.needs,
        "value": learner.critic["value"],
        "mixer": learner.critic["mixer"],
        "ext": learner.critic["ext_value"],
        "ext_mixer": learner.critic["ext_mixer"],
    }
    assert touched(L["needs"], mods) == {"needs"}
    assert touched(L["ext_critic"], mods) == {"ext", "ext_mixer"}
    assert touched(L["policy"], mods) == {"policy"}
    m = learner.update(runner.run()[0])
    assert np.isfinite(m["needs"]) and np.isfinite(m["ext_critic"])


def test_mirror_meta_routes_the_meta_gradient_to_the_prior_and_the_mirror_loss_to_the_needs_net():
    from test_learning_learner import touched

    actor, learner, runner = setup(
        needs_grad="mirror_meta", needs_kl_coef=0.01, needs_prior_lr_scale=20.0, needs_lr_scale=0.1
    )
    b = runner.run()[0]
    prior = learner.critic["needs_prior"]
    with torch.no_grad():
        prior.logits.add_(
            torch.tensor([[0.3, -0.3]])
        )  # off the character, so its KL has a gradient
    L = learner.losses(b)
    mods = {
        "policy": actor.policy,
        "needs": actor.needs,
        "prior": prior,
        "ext": learner.critic["ext_value"],
        "value": learner.critic["value"],
    }
    assert touched(L["needs"], mods) == {"needs"}
    assert touched(L["needs_prior"], mods) == {"prior"}
    assert touched(L["needs_kl"], mods) == {"prior"}
    # the weights the meta-gradient differentiates are the needs network's, value for value
    z = actor.sequence_outputs(b.obs)[1][:, : b.actions.shape[1]]
    from ivrl_ros.learning.networks import needs_mean

    torch.testing.assert_close(learner.meta_weights(z), needs_mean(z, "softmax"))
    # the prior learns at lr x needs_prior_lr_scale, the needs network at lr x needs_lr_scale
    lrs = {id(p): g["lr"] for g in learner.optimizer.param_groups for p in g["params"]}
    assert lrs[id(prior.logits)] == pytest.approx(learner.cfg.lr * 20.0)
    assert all(lrs[id(p)] == pytest.approx(learner.cfg.lr * 0.1) for p in actor.needs.parameters())
    assert lrs[id(next(actor.policy.parameters()))] == pytest.approx(learner.cfg.lr)
    # and it is part of the learner's state (checkpoints)
    assert "needs_prior.logits" in learner.state_dict()


def _toy_with_team_against_category_b(**cfg_kw):
    return setup(n_envs=8, env_kw={"extrinsic_sign": (1.0, -1.0)}, gamma=0.0, **cfg_kw)


def test_learned_prior_moves_the_mean_weights_to_what_the_team_reward_pays():
    # category b pays the robot but costs the team: the extrinsic meta-gradient lowers its mean
    # weight; the mirror objective alone keeps the mean at the (uniform) prior by construction
    kw = dict(needs_grad="mirror_meta", needs_kl_coef=0.01, needs_prior_lr_scale=20.0)
    actor, learner, runner = _toy_with_team_against_category_b(**kw)
    for _ in range(60):
        learner.update(runner.run()[0])
    prior = learner.critic["needs_prior"].weights().detach().numpy()[0]
    assert prior[0] > 0.65, prior
    mean_w = _needs_weights(actor).mean(0)
    assert mean_w[0] > 0.6, mean_w
    actor, learner, runner = _toy_with_team_against_category_b(needs_grad="mirror")
    for _ in range(60):
        learner.update(runner.run()[0])
    assert abs(_needs_weights(actor).mean(0)[0] - 0.5) < 0.1


def test_team_anchor_is_the_running_correlation_with_the_team_advantage():
    from ivrl_ros.learning.learner import TeamAnchor

    g = torch.Generator().manual_seed(0)
    adv_ext = torch.randn(4, 6, generator=g)
    noise = torch.randn(4, 6, 2, generator=g)
    adv_vec = torch.stack(
        [
            adv_ext.unsqueeze(-1).expand(4, 6, 2) * 3.0,  # goes with the team
            -adv_ext.unsqueeze(-1).expand(4, 6, 2),
        ],
        -1,
    )  # against it
    adv_vec[..., 1, :] = noise.unsqueeze(-1).expand(4, 6, 2, 2)[
        ..., 0, :
    ]  # agent 1: unrelated noise
    live = torch.ones(4, 6, 2)
    anchor = TeamAnchor(n_kinds=2, n_needs=2)
    anchor.observe(adv_vec, adv_ext, live, torch.tensor([0, 1]), rate=0.5)
    torch.testing.assert_close(anchor.rho[0], torch.tensor([0.5, -0.5]))  # scale-free, signed
    assert anchor.rho[1].abs().max() < 0.5  # the other kind its own
    p = anchor.prior(torch.tensor([0.5, 0.5]), temperature=0.25)
    assert p[0, 0] > 0.98 and abs(float(p[1].sum()) - 1) < 1e-6
    # rows that no loss reads do not count
    dead = live.clone()
    dead[:, :, 0] = 0
    before = anchor.rho.clone()
    anchor.observe(adv_vec, adv_ext, dead, torch.tensor([0, 1]), rate=0.5)
    torch.testing.assert_close(anchor.rho[0], before[0])


def test_mirror_team_raises_the_mean_weight_of_what_the_team_reward_pays():
    # category b pays the robot but costs the team: its advantage goes against the extrinsic
    # critic's, so its prior weight falls, within the bound of the tilt
    actor, learner, runner = _toy_with_team_against_category_b(
        needs_grad="mirror_team", needs_lr_scale=1.0
    )
    for _ in range(60):
        learner.update(runner.run()[0])
    rho = learner.critic["needs_anchor"].rho[0]
    assert rho[0] > 0 > -0.2 > rho[1], rho
    assert _needs_weights(actor).mean(0)[0] > 0.6
    assert "needs_anchor.rho" in learner.state_dict()
    # a diagnostic call of losses() observes nothing
    rho = rho.clone()
    learner.losses(runner.run()[0])
    torch.testing.assert_close(learner.critic["needs_anchor"].rho[0], rho)


def test_extrinsic_shares_split_the_extrinsic_term_among_the_live_robots():
    actor, learner, batch = _melee_batch_with_deaths("ivdac_mix_extvalue")
    c = learner.cfg
    live = live_agent_steps(batch.avail, batch.mask)  # [B, T, n]
    shares = learner.extrinsic_shares(batch, live)
    assert learner.n_value == actor.n_needs + 1
    assert (shares[live == 0] == 0).all()  # dead rows and padding
    some = live.sum(-1) > 0
    torch.testing.assert_close(
        shares.sum(-1)[some], (c.beta_extrinsic * c.reward_scale * batch.extrinsic)[some]
    )
    # where a robot is dead the others' shares grow: equal shares of the live robots only
    step = ((live.sum(-1) < live.shape[-1]) & some & (batch.extrinsic != 0)).nonzero()
    if len(step):
        b, t = step[0].tolist()
        row = shares[b, t][live[b, t] > 0]
        torch.testing.assert_close(row, row.new_full(row.shape, float(row.mean())))


def test_extrinsic_value_adds_the_extrinsic_head_to_each_local_value():
    # with the sum mixer V_tot = sum_i (w_i . V_i^vec + V_i^ext) exactly
    actor, learner, runner = setup(mixer="sum", beta_extrinsic=1.0, extrinsic_value=True)
    batch, _ = runner.run()
    _, z = actor.sequence_outputs(batch.obs)
    v_all = learner.utility_values(batch.obs)
    assert v_all.shape[-1] == actor.n_needs + 1
    w = torch.softmax(z, -1)
    v_tot = ((w * v_all[..., :-1]).sum(-1) + v_all[..., -1]).sum(-1)  # [B, T+1]
    T = batch.actions.shape[1]
    expect = (v_tot[:, :T] * batch.mask).sum() / batch.mask.sum()
    torch.testing.assert_close(learner.losses(batch)["v_tot"], expect)


@pytest.mark.parametrize(
    "kw",
    [{"extrinsic_value": True}, {"extrinsic_value": True, "beta_extrinsic": 1.0, "needs": "none"}],
)
def test_extrinsic_value_needs_an_extrinsic_term_and_an_innate_reward(kw):
    from ivrl_ros.learning.config import AlgoConfig
    from sim.config import ConfigError

    with pytest.raises(ConfigError, match="extrinsic_value"):
        AlgoConfig(**kw)
