"""Mixers: monotonic in every local value (Eq. local_values); the sum mixer is IVDAC-sum."""

import pytest
import torch

from ivrl_ros.learning.algo_config import MixerConfig
from ivrl_ros.learning.mixers import MIXERS, QMixer, SumMixer, make_mixer


@pytest.mark.parametrize("seed", range(5))
def test_qmix_monotonic_autograd(seed):
    torch.manual_seed(seed)
    n, S = 5, 11
    mixer = QMixer(n, S, MixerConfig(embed=32, hypernet_embed=64))
    for p in mixer.parameters():  # make hypernet outputs large and of both signs
        torch.nn.init.normal_(p, std=1.0)
    v = (torch.randn(64, n) * 10).requires_grad_(True)
    s = torch.randn(64, S) * 3
    out = mixer(v, s)
    (g,) = torch.autograd.grad(out.sum(), v)
    assert g.shape == (64, n)
    assert (g >= 0).all(), f"dV_tot/dV_i negative: {g.min()}"
    assert (g > 0).any()


def test_qmix_not_monotonic_without_abs_would_be_caught():
    # the check above can fail: a plain linear layer with negative weights is caught
    lin = torch.nn.Linear(3, 1)
    with torch.no_grad():
        lin.weight.copy_(torch.tensor([[1.0, -2.0, 0.5]]))
    v = torch.randn(4, 3, requires_grad=True)
    (g,) = torch.autograd.grad(lin(v).sum(), v)
    assert not (g >= 0).all()


def test_qmix_shapes_leading_dims():
    mixer = QMixer(3, 7)
    out = mixer(torch.randn(4, 9, 3), torch.randn(4, 9, 7))
    assert out.shape == (4, 9)


def test_sum_mixer_is_ivdac_sum():
    # Eq. (tot_state_value_net): V_tot = sum_i V_i, whatever the state
    v = torch.randn(6, 10, 4)
    mixer = make_mixer("sum", 4, 9, MixerConfig())
    assert isinstance(mixer, SumMixer)
    torch.testing.assert_close(mixer(v, torch.randn(6, 10, 9)), v.sum(-1))
    assert list(mixer.parameters()) == []


def test_registry_and_unknown():
    assert {"sum", "qmix"} <= set(MIXERS)
    with pytest.raises(ValueError, match="unknown mixer"):
        make_mixer("nope", 2, 3, MixerConfig())
