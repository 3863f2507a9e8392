"""Per-agent networks: policy pi(a|o), needs omega(w|o), utility value V_i(o) in R^K.

Parameters are shared across the agents of one robot kind (``param_sharing='kind'``) or across all
agents (``'all'``); the agent-id / kind one-hot inputs are appended by :mod:`acting`. Each of the
three networks has its own parameters, so the actor loss reaches only the policy, the needs loss
only the needs network and the critic losses only the value network and the mixer.
"""
from __future__ import annotations

from typing import Sequence

import torch
import torch.nn as nn
import torch.nn.functional as F

from .config import ModelConfig


class Trunk(nn.Module):
    """fc -> ReLU -> (GRU | fc -> ReLU) -> head; the PyMARL/VDAC RNN agent shape."""

    def __init__(self, in_dim: int, hidden: int, out_dim: int, arch: str):
        super().__init__()
        self.arch = arch
        self.hidden = hidden
        self.fc1 = nn.Linear(in_dim, hidden)
        if arch == "gru":
            self.rnn = nn.GRU(hidden, hidden, batch_first=True)
        elif arch == "mlp":
            self.fc2 = nn.Linear(hidden, hidden)
        else:
            raise ValueError(f"unknown arch {arch!r}")
        self.head = nn.Linear(hidden, out_dim)

    def forward(self, x: torch.Tensor, h: torch.Tensor | None = None):
        """x (N, T, in_dim), h (N, hidden) or None -> out (N, T, out_dim), h (N, hidden)."""
        z = F.relu(self.fc1(x))
        if self.arch == "gru":
            if h is None:
                h = x.new_zeros(x.shape[0], self.hidden)
            z, hn = self.rnn(z, h.unsqueeze(0))
            return self.head(z), hn.squeeze(0)
        z = F.relu(self.fc2(z))
        return self.head(z), h


class NeedsMLP(nn.Module):
    """omega(w|o): logits (softmax) or Dirichlet concentrations over the K need categories."""

    def __init__(self, in_dim: int, hidden: int, n_needs: int, init_weights: Sequence[float] | None,
                 dist: str = "softmax", concentration: float = 20.0):
        super().__init__()
        self.fc1 = nn.Linear(in_dim, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.head = nn.Linear(hidden, n_needs)
        # start near a chosen prior p on the simplex: small output weights, and a bias that maps
        # to p (softmax: log p; Dirichlet: concentrations ``concentration * p``, mean p)
        nn.init.uniform_(self.head.weight, -1e-3, 1e-3)
        p = (torch.full((n_needs,), 1.0 / n_needs) if init_weights is None
             else torch.as_tensor(init_weights, dtype=torch.float32).clamp_min(1e-3))
        p = p / p.sum()
        with torch.no_grad():
            if dist == "softmax":
                self.head.bias.copy_(torch.log(p) - torch.log(p).mean())
            else:
                y = concentration * p
                self.head.bias.copy_(torch.log(torch.expm1(y)))  # inverse softplus

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(F.relu(self.fc2(F.relu(self.fc1(x)))))


class KindShared(nn.Module):
    """One module per parameter group; rows are routed to their group's module.

    ``groups`` maps each env agent index to a parameter group (its kind, or 0 for all).
    """

    def __init__(self, make, n_groups: int):
        super().__init__()
        self.nets = nn.ModuleList([make() for _ in range(n_groups)])

    def rows(self, x: torch.Tensor, group: torch.Tensor | None, h: torch.Tensor | None = None):
        """x (N, T, d), group (N,) long (None: all rows in group 0), h (N, H) | None
        -> out (N, T, o), h (N, H) | None."""
        if len(self.nets) == 1 or group is None:
            return _call(self.nets[0], x, h)
        out = None
        h_out = None
        for g, net in enumerate(self.nets):
            idx = (group == g).nonzero(as_tuple=True)[0]
            if idx.numel() == 0:
                continue
            o, hg = _call(net, x[idx], None if h is None else h[idx])
            if out is None:
                out = x.new_zeros(x.shape[0], *o.shape[1:])
            out = out.index_put((idx,), o)
            if hg is not None:
                if h_out is None:
                    h_out = x.new_zeros(x.shape[0], hg.shape[-1])
                h_out = h_out.index_put((idx,), hg)
        return out, h_out


def _call(net: nn.Module, x: torch.Tensor, h: torch.Tensor | None):
    if isinstance(net, Trunk):
        return net(x, h)
    return net(x), None


def build_trunks(in_dim: int, out_dim: int, n_groups: int, model: ModelConfig) -> KindShared:
    """Policy (out = n_actions) or utility value (out = K) trunks, one per parameter group."""
    return KindShared(lambda: Trunk(in_dim, model.hidden, out_dim, model.arch), n_groups)


def build_needs(in_dim: int, n_needs: int, n_groups: int, model: ModelConfig,
                init_weights: Sequence[float] | None, dist: str) -> KindShared:
    """Needs networks omega(w|o), one per parameter group."""
    return KindShared(lambda: NeedsMLP(in_dim, model.needs_hidden, n_needs, init_weights, dist), n_groups)


def masked_logits(logits: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
    """Unavailable actions get -inf-like logits (finite, so 0 * logit stays finite)."""
    return logits.masked_fill(avail <= 0, -1e10)


def masked_log_probs(logits: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
    """log pi over the available actions (unavailable ones get ~ -inf)."""
    return torch.log_softmax(masked_logits(logits, avail), -1)


def dirichlet_concentration(z: torch.Tensor) -> torch.Tensor:
    """Needs-head output -> Dirichlet concentrations (> 0; mean = softmax-like weights)."""
    return F.softplus(z) + 1e-3


def needs_mean(z: torch.Tensor, dist: str) -> torch.Tensor:
    """Deterministic needs weights on the simplex: softmax(z) or the Dirichlet mean."""
    if dist == "softmax":
        return torch.softmax(z, dim=-1)
    a = dirichlet_concentration(z)
    return a / a.sum(-1, keepdim=True)


