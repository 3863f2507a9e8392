"""Per-agent networks: policy pi(a|o), needs omega(w|o), utility value V_i(o) in R^K.

Parameters are shared across the agents of one robot kind (``param_sharing='kind'``) or across all
agents (``'all'``); the agent-id / kind one-hot inputs are appended by :mod:`acting`. Each of the
three networks has its own parameters, so the actor loss reaches only the policy, the needs loss
only the needs network and the critic losses only the value network and the mixer.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn as nn
import torch.nn.functional as F

from .algo_config import ModelConfig


class Trunk(nn.Module):
    """fc -> ReLU -> (GRU | fc -> ReLU) -> head; the PyMARL/VDAC RNN agent shape.

    ``bptt_window`` > 0 (GRU): while gradients are recorded, sequences longer than the window
    are cut into windows that start from the hidden state of a no-grad pass over the whole
    sequence: the same outputs, gradients through at most ``bptt_window`` steps (truncated BPTT),
    and one GRU call over N * T / window short rows instead of N rows of T sequential steps.
    """

    def __init__(self, in_dim: int, hidden: int, out_dim: int, arch: str, bptt_window: int = 0):
        super().__init__()
        self.arch = arch
        self.hidden = hidden
        self.bptt_window = bptt_window
        self.fc1 = nn.Linear(in_dim, hidden)
        if arch == "gru":
            self.rnn = nn.GRU(hidden, hidden, batch_first=True)
        elif arch == "mlp":
            self.fc2 = nn.Linear(hidden, hidden)
        else:
            raise ValueError(f"unknown arch {arch!r}")
        self.head = nn.Linear(hidden, out_dim)

    def forward(
        self, x: torch.Tensor, h: torch.Tensor | None = None, live: torch.Tensor | None = None
    ):
        """x (N, T, in_dim), h (N, hidden) or None -> out (N, T, out_dim), h (N, hidden).

        ``live`` (N, T) bool, the steps any loss reads: with a ``bptt_window`` the windows
        without a live step are skipped (no loss may read their outputs)."""
        z = F.relu(self.fc1(x))
        if self.arch == "gru":
            if h is None:
                h = x.new_zeros(x.shape[0], self.hidden)
            L = self.bptt_window
            if L and z.shape[1] > L and torch.is_grad_enabled():
                z, hn = self._truncated_gru(z, h, L, live)
            else:
                z, hn = self.rnn(z, h.unsqueeze(0))
                hn = hn.squeeze(0)
            return self.head(z), hn
        z = F.relu(self.fc2(z))
        return self.head(z), h

    def _truncated_gru(self, z: torch.Tensor, h: torch.Tensor, L: int, live: torch.Tensor | None):
        """GRU over z (N, T, H) from h (N, H) in windows of L steps -> (N, T, H), h_T (N, H)
        (h_T from the no-grad pass: no gradient)."""
        N, T, H = z.shape
        C = -(-T // L)  # windows per row
        with torch.no_grad():  # the whole-sequence states
            if live is None:
                seq, hn = self.rnn(z, h.unsqueeze(0))
            else:  # up to each row's last live step
                last = torch.where(live, torch.arange(1, T + 1), 0).amax(1).clamp_min(1)
                packed = nn.utils.rnn.pack_padded_sequence(
                    z, last, batch_first=True, enforce_sorted=False
                )
                seq, hn = self.rnn(packed, h.unsqueeze(0))
                seq = nn.utils.rnn.pad_packed_sequence(seq, batch_first=True, total_length=T)[0]
        starts = torch.cat([h.unsqueeze(1), seq[:, L - 1 : T - 1 : L]], 1).reshape(N * C, H)
        zc = torch.cat([z, z.new_zeros(N, C * L - T, H)], 1).reshape(N * C, L, H)
        if live is None:
            out, _ = self.rnn(zc, starts.unsqueeze(0))
        else:  # only windows a loss reads
            keep = torch.cat([live, live.new_zeros(N, C * L - T)], 1).reshape(N * C, L).any(1)
            idx = keep.nonzero(as_tuple=True)[0]
            o, _ = self.rnn(zc[idx], starts[idx].unsqueeze(0))
            out = z.new_zeros(N * C, L, H).index_put((idx,), o)
        return out.reshape(N, C * L, H)[:, :T], hn.squeeze(0)


class NeedsMLP(nn.Module):
    """omega(w|o): logits over the K need categories (the weights are their softmax)."""

    def __init__(
        self,
        in_dim: int,
        hidden: int,
        n_needs: int,
        init_weights: Sequence[float] | None,
    ):
        super().__init__()
        self.fc1 = nn.Linear(in_dim, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.head = nn.Linear(hidden, n_needs)
        # start near a chosen prior p on the simplex: small output weights, and a bias that maps
        # to p (log p, centred)
        nn.init.uniform_(self.head.weight, -1e-3, 1e-3)
        p = (
            torch.full((n_needs,), 1.0 / n_needs)
            if init_weights is None
            else torch.as_tensor(init_weights, dtype=torch.float32).clamp_min(1e-3)
        )
        p = p / p.sum()
        with torch.no_grad():
            self.head.bias.copy_(torch.log(p) - torch.log(p).mean())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(F.relu(self.fc2(F.relu(self.fc1(x)))))


class KindShared(nn.Module):
    """One module per parameter group; rows are routed to their group's module.

    ``groups`` maps each env agent index to a parameter group (its kind, or 0 for all).
    """

    def __init__(self, make, n_groups: int):
        super().__init__()
        self.nets = nn.ModuleList([make() for _ in range(n_groups)])

    def rows(
        self,
        x: torch.Tensor,
        group: torch.Tensor | None,
        h: torch.Tensor | None = None,
        live: torch.Tensor | None = None,
    ):
        """x (N, T, d), group (N,) long (None: all rows in group 0), h (N, H) | None, live (N, T)
        bool | None (see Trunk.forward) -> out (N, T, o), h (N, H) | None."""
        if len(self.nets) == 1 or group is None:
            return _call(self.nets[0], x, h, live)
        out = None
        h_out = None
        for g, net in enumerate(self.nets):
            idx = (group == g).nonzero(as_tuple=True)[0]
            if idx.numel() == 0:
                continue
            o, hg = _call(
                net, x[idx], None if h is None else h[idx], None if live is None else live[idx]
            )
            if out is None:
                out = x.new_zeros(x.shape[0], *o.shape[1:])
            out = out.index_put((idx,), o)
            if hg is not None:
                if h_out is None:
                    h_out = x.new_zeros(x.shape[0], hg.shape[-1])
                h_out = h_out.index_put((idx,), hg)
        return out, h_out


def _call(
    net: nn.Module, x: torch.Tensor, h: torch.Tensor | None, live: torch.Tensor | None = None
):
    if isinstance(net, Trunk):
        return net(x, h, live)
    return net(x), None


def build_trunks(in_dim: int, out_dim: int, n_groups: int, model: ModelConfig) -> KindShared:
    """Policy (out = n_actions) or utility value (out = K) trunks, one per parameter group."""
    return KindShared(
        lambda: Trunk(in_dim, model.hidden, out_dim, model.arch, model.bptt_window), n_groups
    )


def build_needs(
    in_dim: int,
    n_needs: int,
    n_groups: int,
    model: ModelConfig,
    init_weights: Sequence[float] | None,
) -> KindShared:
    """Needs networks omega(w|o), one per parameter group."""
    return KindShared(lambda: NeedsMLP(in_dim, model.needs_hidden, n_needs, init_weights), n_groups)


def masked_logits(logits: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
    """Unavailable actions get -inf-like logits (finite, so 0 * logit stays finite)."""
    return logits.masked_fill(avail <= 0, -1e10)


def alive_rows(avail: torch.Tensor) -> torch.Tensor:
    """avail (..., A) -> bool (...): the robot has an action besides the no-op (action 0), so it
    is alive (a dead robot has only the no-op)."""
    return avail[..., 1:].sum(-1) > 0


def masked_log_probs(logits: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
    """log pi over the available actions (unavailable ones get ~ -inf)."""
    return torch.log_softmax(masked_logits(logits, avail), -1)
