"""IVDAC's reward normalisation (``reward_norm``): the running return scales make the innate
reward independent of each category's units, keep sign and zero, survive a checkpoint, and keep
the losses' scale when one category is x10."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from toy_env import ToyNeedsEnv

from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.algo_config import IVDACConfig, algo_with_overrides
from ivrl_ros.learning.learners import make_learner
from ivrl_ros.learning.learners.reward_norm import ReturnScale, discounted_returns
from ivrl_ros.learning.runner import EnvFactory, EpisodeRunner, InprocArenas
from ivrl_ros.learning.training_state import TrainingState

SCENARIO = "heterogeneous_melee"


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One intra-op thread (the small updates here are many times slower with two on a busy
    machine), restored afterwards."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def stream(seed: int, n: int = 6):
    """``n`` batches [B=4, T=10, agents=3, K=3]: a dense category, a signed one, a sparse one
    that is zero in the first two batches (a need that has not paid yet), and a ragged mask."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for i in range(n):
        x = torch.randn(4, 10, 3, 3, generator=g)
        x[..., 0] = x[..., 0].abs()
        x[..., 2] = (torch.rand(4, 10, 3, generator=g) < 0.05).float() * (i >= 2)
        mask = torch.ones(4, 10)
        mask[1, 7:] = 0
        live = mask.unsqueeze(-1).expand(4, 10, 3).clone()
        live[2, 4:, 0] = 0
        x = x * live.unsqueeze(-1)
        out.append((x, mask, live))
    return out


def normalised(factor: torch.Tensor, seed: int = 0) -> list[torch.Tensor]:
    """The stream with its categories multiplied by ``factor`` (K,), through one ReturnScale."""
    norm = ReturnScale(3, gamma=0.9)
    outs = []
    for x, mask, live in stream(seed):
        x = x * factor
        norm.update(x, mask, live)
        outs.append(norm(x))
    return outs


def test_discounted_returns_stop_at_the_episode_end():
    x = torch.ones(1, 4, 1)
    mask = torch.tensor([[1.0, 1.0, 1.0, 0.0]])
    g = discounted_returns(x, mask, 0.5)
    torch.testing.assert_close(g[0, :, 0], torch.tensor([1.75, 1.5, 1.0, 0.0]))


def test_one_category_x10_or_x0_1_gives_the_same_normalised_stream():
    base = normalised(torch.ones(3))
    for k in range(3):
        for f in (10.0, 0.1):
            factor = torch.ones(3)
            factor[k] = f
            for a, b in zip(base, normalised(factor)):
                torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    # the scale is that of the stream, not the identity: the dense category's return RMS is ~1
    assert not torch.allclose(base[-1], stream(0)[-1][0])


def test_normalisation_keeps_the_sign_and_the_zero():
    raw = [x for x, _, _ in stream(1)]
    for x, y in zip(raw, normalised(torch.ones(3), seed=1)):
        assert torch.equal(torch.sign(x), torch.sign(y))
    # the sparse category was 0 in the first two batches: it stays 0 and its scale starts later
    norm = ReturnScale(3, gamma=0.9)
    for x, mask, live in stream(0)[:2]:
        norm.update(x, mask, live)
    assert norm.debias[2] == 0 and norm.scale()[2] == 1.0 and norm.debias[0] > 0


def toy_batch(factor=(1.0, 1.0), ext_factor=1.0, seed=0):
    """One batch of the toy needs env (both categories pay) with the categories and the
    extrinsic reward multiplied as given."""
    mk = lambda s: ToyNeedsEnv(seed=s, pay=(0, 1), good=(2, 3))
    info = mk(0).get_env_info()
    torch.manual_seed(seed)
    actor = Actor(IVDACConfig(), info, None)
    actor.seed(seed)
    b = EpisodeRunner(InprocArenas(mk, 4, seed), actor, info).run()[0]
    f = torch.tensor(factor, dtype=b.utilities.dtype)
    return info, dataclasses.replace(
        b, utilities=b.utilities * f, extrinsic=b.extrinsic * ext_factor
    )


def test_the_innate_reward_does_not_depend_on_the_units():
    info, b = toy_batch()
    rewards = []
    for factor, ext in (
        ((1.0, 1.0), 1.0),
        ((10.0, 1.0), 1.0),
        ((1.0, 0.1), 1.0),
        ((1.0, 1.0), 10.0),
    ):
        scaled = dataclasses.replace(
            b, utilities=b.utilities * torch.tensor(factor), extrinsic=b.extrinsic * ext
        )
        torch.manual_seed(0)
        learner = make_learner(
            Actor(IVDACConfig(reward_norm=True), info, None), info, learner_cfg()
        )
        learner.update_reward_scales(scaled)
        rewards.append(learner.team_reward(scaled))
    for r in rewards[1:]:
        torch.testing.assert_close(r, rewards[0], rtol=1e-5, atol=1e-6)
    # today's form (reward_norm off) scales with the units
    torch.manual_seed(0)
    off = make_learner(Actor(IVDACConfig(), info, None), info, IVDACConfig())
    x10 = dataclasses.replace(b, utilities=b.utilities * torch.tensor((10.0, 1.0)))
    assert not torch.allclose(off.team_reward(x10), off.team_reward(b))


def learner_cfg(**kw) -> IVDACConfig:
    return IVDACConfig(reward_norm=True, **kw)


def test_the_return_scales_survive_a_checkpoint(tmp_path):
    algo = algo_with_overrides("ivdac_mix", ["reward_norm=true"])
    state = TrainingState.fresh(SCENARIO, algo, seed=2)
    arenas = InprocArenas(EnvFactory(SCENARIO), 2, 5)
    runner = EpisodeRunner(arenas, state.actor, state.env_info)
    batches = [runner.run()[0] for _ in range(3)]
    arenas.close()
    state.learner.update(batches[0])
    state.counters.add_update(batches[0].env_steps, 2)
    scales = state.learner.critic["utility_scale"].scale().clone()
    assert (
        torch.all(scales[scales != 1.0] > 0)
        and state.learner.critic["utility_scale"].debias.max() > 0
    )
    state.save(tmp_path / "c.pt")
    back = TrainingState.from_checkpoint(tmp_path / "c.pt", resume=True)
    assert back.algo.reward_norm
    for name in ("utility_scale", "extrinsic_scale"):
        for key, v in state.learner.critic[name].state_dict().items():
            assert torch.equal(v, back.learner.critic[name].state_dict()[key]), (name, key)
    # the resumed run continues the same statistics: the next batch folds in alike
    for s in (state, back):
        s.learner.update_reward_scales(batches[1])
    torch.testing.assert_close(
        back.learner.critic["utility_scale"].scale(), state.learner.critic["utility_scale"].scale()
    )
    torch.testing.assert_close(
        back.learner.team_reward(batches[2]), state.learner.team_reward(batches[2])
    )


def scaled_env(factor: float):
    """The toy needs env with category 0's utilities multiplied by ``factor`` (its extrinsic
    reward as it was)."""

    class Scaled(ToyNeedsEnv):
        def step(self, actions):
            r, done, info = super().step(actions)
            u = info["utilities"].copy()
            u[:, 0] *= factor
            self._u = u
            info["utilities"] = u
            return r, done, info

    return lambda s: Scaled(seed=s, pay=(0, 1), good=(2, 3))


def train_losses(factor: float, reward_norm: bool, iters: int = 15) -> dict[str, float]:
    """Mean critic and category losses over ``iters`` updates on the toy env, category 0 x factor."""
    mk = scaled_env(factor)
    info = mk(0).get_env_info()
    cfg = IVDACConfig(reward_norm=reward_norm, reward_scale=1.0, needs_warmup_steps=0)
    torch.manual_seed(0)
    actor = Actor(cfg, info, None)
    actor.seed(0)
    learner = make_learner(actor, info, cfg)
    runner = EpisodeRunner(InprocArenas(mk, 4, 0), actor, info)
    seen = [learner.update(runner.run()[0]) for _ in range(iters)]
    return {k: float(np.mean([m[k] for m in seen])) for k in ("critic", "category", "adv_abs")}


def test_a_x10_category_does_not_change_the_loss_scale():
    base = train_losses(1.0, True)
    x10 = train_losses(10.0, True)
    for k in ("critic", "category", "adv_abs"):
        assert 0.9 < x10[k] / base[k] < 1.1, (k, base, x10)
    # without the normalisation the category loss grows with the square of the units
    off, off10 = train_losses(1.0, False), train_losses(10.0, False)
    assert off10["category"] / off["category"] > 10.0, (off, off10)
