"""IVDAC learner: each loss reaches exactly its own parameters; the needs network learns."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from toy_env import ToyNeedsEnv

from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.algo_config import ALGO_FAMILIES, IVDACConfig, ModelConfig, VDACConfig
from ivrl_ros.learning.learners import LEARNERS, make_learner
from ivrl_ros.learning.networks import masked_logits
from ivrl_ros.learning.runner import EpisodeRunner, InprocArenas

PAPER_FORM = dict(  # the toy tests' IVDAC: the paper's needs objective, the innate reward alone
    needs_grad="advantage",
    needs_lr_scale=1.0,
    needs_warmup_steps=0,
    beta_extrinsic=0.0,
    entropy_anneal_steps=0,
    reward_scale=1.0,
)


def setup(n_envs=4, env_kw=None, **cfg_kw):
    """Actor, learner and runner on the toy needs env: IVDAC in the paper form with ``cfg_kw``
    (``needs='none'``: VDAC with the remaining keys)."""
    torch.manual_seed(0)
    cfg_kw.setdefault("model", ModelConfig())
    if cfg_kw.get("needs") == "none":
        cfg_kw.pop("needs")
        cfg = VDACConfig(**cfg_kw)
    else:
        cfg = IVDACConfig(**{**PAPER_FORM, **cfg_kw})
    mk = lambda s: ToyNeedsEnv(seed=s, pay=(0, 1), good=(2, 3), **(env_kw or {}))
    info = mk(0).get_env_info()
    preset = [0.7, 0.3] if cfg.needs == "fixed" else None
    actor = Actor(cfg, info, preset)
    actor.seed(0)
    learner = make_learner(actor, info, cfg)
    runner = EpisodeRunner(InprocArenas(mk, n_envs, 0), actor, info)
    return actor, learner, runner


def touched(loss, modules):
    """names of module groups that got a non-zero gradient from ``loss``."""
    params = {name: list(m.parameters()) for name, m in modules.items()}
    allp = [p for ps in params.values() for p in ps]
    grads = torch.autograd.grad(loss, allp, allow_unused=True, retain_graph=True)
    out, i = set(), 0
    for name, ps in params.items():
        g = grads[i : i + len(ps)]
        i += len(ps)
        if any(x is not None and x.abs().sum() > 0 for x in g):
            out.add(name)
    return out


@pytest.mark.parametrize("mixer", ["qmix", "sum"])
@pytest.mark.parametrize("arch", ["gru", "mlp"])
def test_each_loss_touches_only_its_parameters(mixer, arch):
    actor, learner, runner = setup(mixer=mixer, model=ModelConfig(arch=arch))
    batch, _ = runner.run()
    L = learner.losses(batch)
    mods = {
        "policy": actor.policy,
        "needs": actor.needs,
        "value": learner.critic["value"],
        "mixer": learner.critic["mixer"],
    }
    critic_side = {"value", "mixer"} if mixer == "qmix" else {"value"}
    assert touched(L["policy"], mods) == {"policy"}  # actor loss: not critic / mixer / needs
    assert touched(L["entropy"], mods) == {"policy"}
    assert touched(L["critic"], mods) == critic_side  # critic loss: not policy / needs
    assert touched(L["category"], mods) == {"value"}
    assert touched(L["needs"], mods) == {"needs"}  # needs loss: only the needs network
    assert touched(L["needs_entropy"], mods) == {"needs"}


@pytest.mark.parametrize("needs", ["none", "fixed"])
def test_baselines_have_no_needs_network(needs):
    actor, learner, runner = setup(needs=needs)
    assert actor.needs is None
    batch, _ = runner.run()
    L = learner.losses(batch)
    assert L["needs"].item() == 0.0
    r = learner.team_reward(batch)
    if needs == "none":  # VDAC: extrinsic reward
        torch.testing.assert_close(r, batch.extrinsic)
    else:  # Eq. (reward) with the fixed character weights
        torch.testing.assert_close(r, (batch.utilities @ torch.tensor([0.7, 0.3])).sum(-1))
    assert learner.n_value == (1 if needs == "none" else 2)


def test_team_reward_is_expected_utility_plus_beta():
    actor, learner, runner = setup(beta_extrinsic=0.5)
    batch, _ = runner.run()
    expect = (batch.needs_w * batch.utilities).sum((-1, -2)) + 0.5 * batch.extrinsic
    torch.testing.assert_close(learner.team_reward(batch), expect)


def test_value_decomposition_matches_sum():
    # IVDAC-sum: V_tot = sum_i w_i . V_i^vec (Eq. state_value_net, tot_state_value_net)
    actor, learner, runner = setup(mixer="sum")
    batch, _ = runner.run()
    logits, z = actor.sequence_outputs(batch.obs)
    v_vec = learner.utility_values(batch.obs)
    w = torch.softmax(z, -1)
    v_tot = learner.critic["mixer"]((w * v_vec).sum(-1), batch.state)
    torch.testing.assert_close(v_tot, (w * v_vec).sum((-1, -2)))


def test_update_bumps_version_and_changes_weights():
    actor, learner, runner = setup()
    before = [p.clone() for p in actor.parameters()]
    batch, _ = runner.run()
    m = learner.update(batch)
    assert actor.version == 1 and np.isfinite(m["loss"])
    assert any(not torch.equal(a, b) for a, b in zip(before, actor.parameters()))


@pytest.mark.parametrize(
    "model",
    [ModelConfig(), ModelConfig(arch="mlp"), ModelConfig(arch="mlp", frames=3)],
    ids=["gru", "mlp", "mlp_frames3"],
)
def test_sequence_outputs_match_step_acting(model):
    # learner recomputes the policy over whole episodes: the step-wise acting's probabilities,
    # its carried state (GRU hidden, earlier frames) included
    actor, learner, runner = setup(n_envs=2, model=model)
    batch, _ = runner.run()
    T = batch.actions.shape[1]
    assert T > 3
    logits, _ = actor.sequence_outputs(batch.obs)
    h = actor.initial_hidden(2 * 2)
    ids = torch.arange(2).repeat(2)
    for t in range(T):
        avail = batch.avail[:, t].reshape(4, -1)
        _, probs, _, h = actor.step_tensors(batch.obs[:, t].reshape(4, -1), avail, ids, h)
        want = torch.softmax(masked_logits(logits[:, t].reshape(4, -1), avail), -1)
        torch.testing.assert_close(probs, want, atol=1e-5, rtol=1e-4)


def _needs_weights(actor):
    with torch.no_grad():
        o = torch.tensor([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
        x = actor.preprocess(o, torch.zeros(2, dtype=torch.long))
        return actor.needs_weights(x, torch.zeros(2, dtype=torch.long)).numpy()


def test_needs_network_learns_paying_category(grad="advantage", iters=60, thresh=0.85):
    # toy two-state task: in state 0 only category 0 pays, in state 1 only category 1
    actor, learner, runner = setup(n_envs=8, gamma=0.0, needs_grad=grad)
    w0 = _needs_weights(actor)
    assert np.allclose(w0, 0.5, atol=0.05)
    for _ in range(iters):
        learner.update(runner.run()[0])
    w = _needs_weights(actor)
    assert w[0, 0] > thresh and w[1, 1] > thresh, w


def test_registry():
    with pytest.raises(ValueError, match="unknown learner 'reinforce'"):
        make_learner(None, {}, SimpleNamespace(learner="reinforce"))
    assert {"ivdac", "vdac", "ia2c", "coma", "q", "mappo"} <= set(LEARNERS)
    assert set(ALGO_FAMILIES) == set(LEARNERS)  # a config family per learner


def test_vtrace_with_the_acting_policy_equals_on_policy_losses_and_corrects_an_older_one():
    import dataclasses

    from ivrl_ros.learning.networks import masked_logits as ml

    actor, learner, runner = setup(target="td_lambda")
    batch, _ = runner.run()
    T = batch.actions.shape[1]
    with torch.no_grad():
        logits, _ = actor.sequence_outputs(batch.obs)
        logp = (
            torch.log_softmax(ml(logits[:, :T], batch.avail[:, :T]), -1)
            .gather(-1, batch.actions.unsqueeze(-1))
            .squeeze(-1)
        )
    on = learner.losses(batch)
    same = learner.losses(dataclasses.replace(batch, behaviour_logp=logp))  # mu = pi: lag 0
    for k in ("critic", "policy", "category", "needs"):
        assert torch.allclose(on[k], same[k], atol=1e-6), k
    older = learner.losses(dataclasses.replace(batch, behaviour_logp=logp + 0.3))  # mu > pi
    assert not torch.allclose(on["critic"], older["critic"])
    assert older["adv_abs"] < on["adv_abs"]  # rho < 1 shrinks them
