"""Value mixers V_tot = f(V_1..V_n; s) with dV_tot/dV_i >= 0 (Eq. local_values).

* ``sum``:  IVDAC-sum / VDAC-sum, V_tot = sum_i V_i (Eq. tot_state_value_net, ivdac_sum_loss)
* ``qmix``: IVDAC-mix / VDAC-mix, a QMIX-style monotonic mixing network whose weights come from
  hypernetworks of the global state s (Eq. ivdac_mix_loss)

New mixers register themselves in :data:`MIXERS` (e.g. a VDN-style or attention mixer).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn as nn
import torch.nn.functional as F

from .algo_config import MixerConfig

MIXERS: dict[str, Callable[..., nn.Module]] = {}


def register_mixer(name: str):
    def deco(cls):
        MIXERS[name] = cls
        return cls

    return deco


def make_mixer(name: str, n_agents: int, state_dim: int, cfg: MixerConfig) -> nn.Module:
    if name not in MIXERS:
        raise ValueError(f"unknown mixer {name!r}; known: {sorted(MIXERS)}")
    return MIXERS[name](n_agents, state_dim, cfg)


@register_mixer("sum")
class SumMixer(nn.Module):
    """V_tot(s) = sum_i V_i(o_i)  # Eq. (tot_state_value_net)"""

    def __init__(self, n_agents: int, state_dim: int, cfg: MixerConfig | None = None):
        super().__init__()

    def forward(self, v: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """v (..., n_agents), state (..., state_dim) -> (...)"""
        return v.sum(-1)


@register_mixer("qmix")
class QMixer(nn.Module):
    """Monotonic mixing network f_mix(V_1..V_n; s)  # Eq. (ivdac_mix_loss), Eq. (local_values)

    hidden = ELU(V W1(s) + b1(s)),  V_tot = hidden . w2(s) + b2(s)
    W1, w2 = |hypernet(s)| (2-layer, ReLU, embed ``hypernet_embed``): non-negative weights make
    V_tot monotone in every V_i; the biases b1 (linear) and b2 (2-layer ReLU) are unconstrained.
    """

    def __init__(self, n_agents: int, state_dim: int, cfg: MixerConfig | None = None):
        super().__init__()
        cfg = cfg or MixerConfig()
        self.n_agents, self.embed = n_agents, cfg.embed
        he = cfg.hypernet_embed
        self.hyper_w1 = nn.Sequential(
            nn.Linear(state_dim, he), nn.ReLU(), nn.Linear(he, n_agents * cfg.embed)
        )
        self.hyper_w2 = nn.Sequential(nn.Linear(state_dim, he), nn.ReLU(), nn.Linear(he, cfg.embed))
        self.hyper_b1 = nn.Linear(state_dim, cfg.embed)
        self.hyper_b2 = nn.Sequential(
            nn.Linear(state_dim, cfg.embed), nn.ReLU(), nn.Linear(cfg.embed, 1)
        )

    def forward(self, v: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """v (..., n_agents), state (..., state_dim) -> V_tot (...)"""
        lead = v.shape[:-1]
        v = v.reshape(-1, 1, self.n_agents)  # [B, 1, n]
        s = state.reshape(-1, state.shape[-1])  # [B, S]
        w1 = torch.abs(self.hyper_w1(s)).view(-1, self.n_agents, self.embed)  # [B, n, E]
        b1 = self.hyper_b1(s).view(-1, 1, self.embed)  # [B, 1, E]
        hidden = F.elu(torch.bmm(v, w1) + b1)  # [B, 1, E]
        w2 = torch.abs(self.hyper_w2(s)).view(-1, self.embed, 1)  # [B, E, 1]
        b2 = self.hyper_b2(s).view(-1, 1, 1)  # [B, 1, 1]
        return (torch.bmm(hidden, w2) + b2).view(lead)
