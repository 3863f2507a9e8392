"""The baselines (IA2C, COMA, VDN / QMIX, MAPPO): each one's defining maths against a hand
computation, that each loss reaches only its own networks, and that every one trains end to end."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from toy_env import ToyNeedsEnv

from ivrl_ros.learning.acting import Actor, epsilon_greedy
from ivrl_ros.learning.algo_config import (
    IVDACConfig,
    ValueConfig,
    algo_from_dict,
    algo_with_overrides,
)
from ivrl_ros.learning.episodes import batch_from_episodes
from ivrl_ros.learning.learners import LEARNERS, make_learner
from ivrl_ros.learning.learners.coma import counterfactual_advantage, critic_inputs
from ivrl_ros.learning.learners.mappo import ValueNorm, clipped_value_loss, ppo_policy_loss
from ivrl_ros.learning.learners.value import EpisodeReplay, bootstrap_q, epsilon_at
from ivrl_ros.learning.runner import EpisodeRunner, InprocArenas
from sim.config import ConfigError

BASELINES = ["ia2c", "coma", "qmix", "vdn", "mappo"]


def t(x, dtype=torch.float32):
    return torch.tensor(x, dtype=dtype)


def toy_setup(algo: str, n_envs: int = 4, **over):
    torch.manual_seed(0)
    cfg = algo_with_overrides(algo, [f"{k}={v}" for k, v in over.items()])
    mk = lambda s: ToyNeedsEnv(seed=s, pay=(0, 1), good=(2, 3))
    info = mk(0).get_env_info()
    actor = Actor(cfg, info)
    actor.seed(0)
    return (
        actor,
        make_learner(actor, info, cfg),
        EpisodeRunner(InprocArenas(mk, n_envs, 0), actor, info),
    )


# ---------------------------------------------------------------- IA2C
def test_ia2c_targets_are_each_robots_own_value_returns_of_the_team_reward():
    actor, learner, runner = toy_setup("ia2c", target="nstep", n_step=1, gamma=0.5)
    b, _ = runner.run()
    v = learner.agent_values(b.obs).detach()  # [B, T+1, n]
    td = learner.losses(b)["critic"]
    # by hand: y_i,t = r_t + 0.5 V_i(o_i,t+1) (every toy episode is cut by the time limit)
    y = b.extrinsic.unsqueeze(-1) + 0.5 * v[:, 1:]
    assert td.item() == pytest.approx(((y - v[:, :-1]) ** 2).mean().item(), rel=1e-5)


def test_ia2c_critic_sees_only_each_robots_own_observation():
    actor, learner, runner = toy_setup("ia2c")
    batch, _ = runner.run()
    v = learner.agent_values(batch.obs)
    obs2 = batch.obs.clone()
    obs2[:, :, 1] += 1.0  # change robot 1's observation only
    v2 = learner.agent_values(obs2)
    assert torch.equal(v[..., 0], v2[..., 0]) and not torch.equal(v[..., 1], v2[..., 1])


# ---------------------------------------------------------------- COMA
def test_coma_counterfactual_advantage_by_hand_and_zero_mean_under_the_policy():
    q, pi = t([1.0, 2.0, 3.0]), t([0.2, 0.3, 0.5])
    assert counterfactual_advantage(q, pi, torch.tensor(2)).item() == pytest.approx(3 - 2.3)
    adv_all = torch.stack([counterfactual_advantage(q, pi, torch.tensor(a)) for a in range(3)])
    assert (pi * adv_all).sum().item() == pytest.approx(0.0, abs=1e-6)


def test_coma_critic_input_hides_each_robots_own_action():
    state, obs = t([[[7.0]]]), t([[[[0.5], [0.25]]]])  # B = T = 1, n = 2, S = d = 1
    x = critic_inputs(state, obs, torch.tensor([[[1, 2]]]), 3)
    #            state obs   id      robot 0's action  robot 1's action
    assert x[0, 0, 0].tolist() == [7, 0.5, 1, 0, 0, 0, 0, 0, 0, 1]
    assert x[0, 0, 1].tolist() == [7, 0.25, 0, 1, 0, 1, 0, 0, 0, 0]


def test_coma_losses_reach_only_their_networks_and_the_target_critic_lags():
    actor, learner, runner = toy_setup("coma", target_update_episodes=8)
    batch, _ = runner.run()
    L = learner.losses(batch)
    q_params = list(learner.critic["q"].parameters())
    grads = torch.autograd.grad(
        L["critic"],
        q_params + list(actor.policy.parameters()),
        allow_unused=True,
        retain_graph=True,
    )
    assert all(g is not None for g in grads[: len(q_params)])
    assert all(g is None or g.abs().sum() == 0 for g in grads[len(q_params) :])
    pol = torch.autograd.grad(L["policy"], q_params, allow_unused=True, retain_graph=True)
    assert all(g is None for g in pol)
    before = [p.clone() for p in learner.critic["target_q"].parameters()]
    learner.update(batch)  # 4 of 8 episodes
    assert all(torch.equal(a, b) for a, b in zip(before, learner.critic["target_q"].parameters()))
    learner.update(batch)  # 8: refreshed
    for a, b in zip(learner.critic["q"].parameters(), learner.critic["target_q"].parameters()):
        assert torch.equal(a, b)


# ---------------------------------------------------------------- VDN / QMIX
def test_double_q_bootstrap_by_hand():
    q_online, q_target, avail = t([4.0, 5.0, 3.0]), t([10.0, 20.0, 30.0]), t([1, 0, 1])
    assert bootstrap_q(q_online, q_target, avail, double_q=True).item() == 10.0  # online picks 0
    assert bootstrap_q(q_online, q_target, avail, double_q=False).item() == 30.0  # max of target


def test_epsilon_schedule_and_epsilon_greedy_distribution():
    cfg = ValueConfig(epsilon_start=1.0, epsilon_finish=0.05, epsilon_anneal_steps=1000)
    assert [epsilon_at(cfg, s) for s in (0, 500, 1000, 5000)] == pytest.approx(
        [1.0, 0.525, 0.05, 0.05]
    )
    n = 40_000
    q = t([[9.0, 0.0, 1.0, 2.0]]).expand(n, 4)  # argmax of the available: 3
    avail = t([[0, 1, 1, 1]]).expand(n, 4)
    from ivrl_ros.learning.networks import masked_logits

    a = epsilon_greedy(masked_logits(q, avail), avail, 0.3, torch.Generator().manual_seed(0))
    freq = np.bincount(a.numpy(), minlength=4) / n
    assert freq[0] == 0 and freq[[1, 2, 3]] == pytest.approx([0.1, 0.1, 0.8], abs=0.01)


def test_episode_replay_is_fifo_and_pads_samples_to_the_longest():
    episodes = []
    for T in (2, 5, 3, 4):  # each episode's entries hold its length T
        ep = SimpleNamespace()
        ep.obs = np.full((T + 1, 2, 3), T, np.float32)
        ep.state = np.zeros((T + 1, 3), np.float32)
        ep.avail = np.ones((T + 1, 2, 4), np.float32)
        ep.actions = np.full((T, 2), T % 4)
        ep.needs_w = np.zeros((T, 2, 2), np.float32)
        ep.utilities = np.zeros((T, 2, 2), np.float32)
        ep.extrinsic = np.full(T, float(T), np.float32)
        ep.terminated = np.zeros(T, np.float32)
        episodes.append(ep)
    replay = EpisodeReplay(capacity=3, episode_limit=8)
    replay.add(batch_from_episodes(episodes[:2]))
    replay.add(batch_from_episodes(episodes[2:]))  # the T = 2 episode is dropped
    b = replay.sample(3)
    lengths = sorted(b.mask.sum(1).int().tolist())
    assert lengths == [3, 4, 5] and b.mask.shape[1] == 5 and b.obs.shape[1] == 6
    for e in range(3):
        T = int(b.mask[e].sum())
        assert torch.all(b.extrinsic[e, :T] == T) and torch.all(b.extrinsic[e, T:] == 0)
        assert torch.all(b.obs[e, : T + 1] == T)


def test_value_learner_trains_q_and_mixer_only_and_anneals_epsilon_carried_by_the_weights():
    actor, learner, runner = toy_setup("qmix", replay_batch=4, epsilon_anneal_steps=64)
    assert float(actor.epsilon) == 1.0
    policy0 = [p.clone() for p in actor.policy.parameters()]
    m = learner.update(runner.run()[0])  # 4 episodes x 8 steps: one step
    assert "critic" in m and m["epsilon"] == pytest.approx(1.0 - 0.95 * 32 / 64)
    assert any(not torch.equal(a, b) for a, b in zip(policy0, actor.policy.parameters()))
    assert all(not p.requires_grad for p in learner.critic["target_q"].parameters())
    other = Actor(actor.config, actor.env_info)
    other.load_weights_blob(actor.weights_blob())
    assert float(other.epsilon) == pytest.approx(m["epsilon"])


# ---------------------------------------------------------------- MAPPO
def test_ppo_clipped_objective_by_hand():
    logp_old = t([0.0, 0.0])
    logp = t([np.log(1.5), np.log(0.5)])
    adv, mask = t([2.0, -1.0]), t([1.0, 1.0])
    # rho 1.5, A 2: min(3, 1.2 * 2) = 2.4; rho 0.5, A -1: min(-0.5, 0.8 * -1) = -0.8
    assert ppo_policy_loss(logp, logp_old, adv, 0.2, mask).item() == pytest.approx(-(2.4 - 0.8) / 2)
    # v 2 from v_old 0 (clipped to 0.2), target 3: max(huber(-1), huber(-2.8)) = 0.5 * 2.8^2
    v = clipped_value_loss(t([2.0]), t([0.0]), t([3.0]), 0.2, t([1.0]))
    assert v.item() == pytest.approx(0.5 * 2.8**2)


def test_value_norm_is_a_debiased_running_average():
    norm = ValueNorm(beta=0.5)
    norm.update(t([1.0, 3.0]), t([1.0, 1.0]))  # batch mean 2, mean square 5
    norm.update(t([4.0, 4.0, 9.0]), t([1.0, 1.0, 0.0]))  # batch mean 4 (masked), mean square 16
    mean, std = norm.stats()
    m = (0.25 * 2 + 0.5 * 4) / 0.75
    m2 = (0.25 * 5 + 0.5 * 16) / 0.75
    assert mean.item() == pytest.approx(m) and std.item() == pytest.approx(np.sqrt(m2 - m * m))
    x = t([0.3, -2.0])
    assert torch.allclose(norm.denormalise(norm.normalise(x)), x)


def test_mappo_update_improves_the_clipped_objective_and_keeps_ratio_near_one():
    actor, learner, runner = toy_setup("mappo")
    m = learner.update(runner.run()[0])
    assert m["policy"] < 0 and abs(m["approx_kl"]) < 0.1


# ---------------------------------------------------------------- all of them
@pytest.mark.parametrize("algo", BASELINES)
def test_baseline_registered_and_updates_on_toy_batches(algo):
    actor, learner, runner = toy_setup(
        algo, **({"replay_batch": 4} if algo in ("qmix", "vdn") else {})
    )
    assert actor.config.learner in LEARNERS and actor.needs is None
    for _ in range(3):
        m = learner.update(runner.run()[0])
        assert all(np.isfinite(v) for v in m.values())
    assert actor.version == 3 and learner.env_steps == 3 * 4 * 8


def test_a_baseline_file_can_set_only_its_learners_fields():
    # the needs and the exploration go with the family: no file can pair them otherwise
    for learner, key in (("coma", "needs"), ("mappo", "needs_grad"), ("ia2c", "mixer")):
        with pytest.raises(ConfigError, match=f"learner '{learner}'.*'{key}'"):
            algo_from_dict({"learner": learner, key: "learned"})
    with pytest.raises(ConfigError, match="learner 'ivdac'.*'action_selection'"):
        algo_from_dict({"learner": "ivdac", "action_selection": "epsilon_greedy"})
    assert ValueConfig().action_selection == "epsilon_greedy" and ValueConfig().needs == "none"
    assert IVDACConfig().action_selection == "sample"
