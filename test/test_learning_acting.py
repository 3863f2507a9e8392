"""Actor: the one acting code path (obs -> action + needs weights + hidden)."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.algo_config import IVDACConfig, ModelConfig, VDACConfig

INFO = {
    "state_shape": 12,
    "obs_shape": 6,
    "n_actions": 7,
    "n_agents": 3,
    "episode_limit": 10,
    "n_needs": 4,
    "need_names": ["team", "safety", "damage", "kills"],
    "agent_names": ["ugv_0", "ugv_1", "uav_2"],
    "agent_kinds": ["ugv", "ugv", "uav"],
    "kind_names": ["ugv", "uav"],
}


def make(needs="learned", arch="gru", sharing="kind", preset=None):
    model = ModelConfig(arch=arch, param_sharing=sharing)
    cfg = VDACConfig(model=model) if needs == "none" else IVDACConfig(needs=needs, model=model)
    torch.manual_seed(0)
    a = Actor(cfg, INFO, preset)
    a.seed(1)
    return a


def avail_all(n=3):
    av = np.ones((n, 7), np.int8)
    av[:, 0] = 0
    return av


@pytest.mark.parametrize("arch", ["gru", "mlp"])
@pytest.mark.parametrize("sharing", ["kind", "all"])
def test_greedy_is_deterministic_and_shapes(arch, sharing):
    a = make(arch=arch, sharing=sharing)
    obs = np.random.default_rng(0).normal(size=(3, 6)).astype(np.float32)
    h = a.initial_hidden(3)
    act1, w1, h1 = a.act(obs, avail_all(), [0, 1, 2], h, greedy=True)
    act2, w2, h2 = a.act(obs, avail_all(), [0, 1, 2], h, greedy=True)
    assert act1.dtype == np.int64 and act1.shape == (3,)
    assert w1.dtype == np.float32 and w1.shape == (3, 4)
    np.testing.assert_array_equal(act1, act2)
    np.testing.assert_array_equal(w1, w2)
    torch.testing.assert_close(h1, h2)
    assert h1.shape == (3, 64 if arch == "gru" else 0)


def test_batched_equals_single_agent_calls():
    # the trainer acts batched, agent_node acts with n=1: same numbers
    a = make()
    obs = np.random.default_rng(2).normal(size=(3, 6)).astype(np.float32)
    h = a.initial_hidden(3)
    acts, ws, hs = a.act(obs, avail_all(), [0, 1, 2], h, greedy=True)
    for i in range(3):
        ai, wi, hi = a.act(obs[i : i + 1], avail_all(1), [i], a.initial_hidden(1), greedy=True)
        assert ai[0] == acts[i]
        np.testing.assert_allclose(wi[0], ws[i], atol=1e-6)
        torch.testing.assert_close(hi[0], hs[i], atol=1e-6, rtol=1e-5)


def test_hidden_state_carries_history():
    a = make()
    obs = np.ones((1, 6), np.float32)
    _, _, h1 = a.act(obs, avail_all(1), [0], None, greedy=True)
    _, _, h2 = a.act(obs, avail_all(1), [0], h1, greedy=True)
    assert not torch.allclose(h1, h2)


@pytest.mark.parametrize("greedy", [True, False])
def test_respects_avail_mask(greedy):
    a = make()
    rng = np.random.default_rng(3)
    for _ in range(50):
        av = (rng.random((3, 7)) < 0.4).astype(np.int8)
        av[np.arange(3), rng.integers(0, 7, 3)] = 1
        obs = rng.normal(size=(3, 6)).astype(np.float32) * 5
        acts, _, _ = a.act(obs, av, [0, 1, 2], None, greedy=greedy)
        assert all(av[i, acts[i]] == 1 for i in range(3))


def test_dead_robot_gets_noop():
    a = make()
    av = avail_all()
    av[1] = 0
    av[1, 0] = 1
    acts, _, _ = a.act(np.zeros((3, 6), np.float32), av, [0, 1, 2], None, greedy=False)
    assert acts[1] == 0


@settings(max_examples=30, deadline=None)
@given(
    st.integers(0, 10_000),
    st.sampled_from(["learned", "fixed", "none"]),
    st.booleans(),
)
def test_needs_weights_on_simplex(seed, needs, greedy):
    a = make(needs=needs, preset=[0.2, 0.6, 0.1, 0.1] if needs == "fixed" else None)
    obs = np.random.default_rng(seed).normal(size=(3, 6)).astype(np.float32) * 10
    _, w, _ = a.act(obs, avail_all(), [0, 1, 2], None, greedy=greedy)
    assert (w >= 0).all()
    np.testing.assert_allclose(w.sum(-1), 1.0, atol=1e-5)
    if needs == "fixed":
        np.testing.assert_allclose(w, np.tile([0.2, 0.6, 0.1, 0.1], (3, 1)), atol=1e-6)


def test_seeded_sampling_reproducible():
    obs = np.random.default_rng(5).normal(size=(3, 6)).astype(np.float32)
    runs = []
    for _ in range(2):
        a = make()
        runs.append([a.act(obs, avail_all(), [0, 1, 2], None)[0].tolist() for _ in range(10)])
    assert runs[0] == runs[1]


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(obs=np.zeros((3, 5), np.float32)), "obs shape"),
        (dict(obs=np.full((3, 6), np.nan, np.float32)), "NaN"),
        (dict(avail=np.ones((3, 6))), "avail shape"),
        (dict(ids=[0, 1, 3]), "agent id out of range"),
        (dict(ids=[0, 1]), "agent_ids shape"),
        (dict(avail=np.zeros((3, 7))), "no available action"),
        (dict(h=torch.zeros(3, 5)), "hidden shape"),
    ],
)
def test_bad_input_raises(bad, match):
    a = make()
    kw = dict(obs=np.zeros((3, 6), np.float32), avail=avail_all(), ids=[0, 1, 2], h=None)
    kw.update(bad)
    with pytest.raises(ValueError, match=match):
        a.act(kw["obs"], kw["avail"], kw["ids"], kw["h"])


def test_fixed_needs_requires_preset():
    with pytest.raises(ValueError, match="needs_preset"):
        Actor(IVDACConfig(needs="fixed"), INFO)


def test_kind_groups_have_separate_parameters():
    a = make(sharing="kind")
    assert len(a.policy.nets) == 2 and len(a.needs.nets) == 2
    assert len(make(sharing="all").policy.nets) == 1
    # an agent-id / kind one-hot is part of the input
    assert a.in_dim == 6 + 3 + 2
