"""Running return scales: the innate reward in units that do not depend on the env's.

IVDAC's team reward adds K utility categories and the extrinsic reward, each in the units its env
chose. :class:`ReturnScale` keeps, per channel (a need category, or the extrinsic reward), the
running root mean square of the channel's discounted return-to-go over the training batches, and
divides the channel by it (as PPO's reward scaling divides by the return's running std): the sign
and the zero stay, a channel multiplied by c is divided by c times the scale, so the normalised
stream is the same whatever the channel's units (up to the statistics' float rounding).
"""

from __future__ import annotations

import torch
import torch.nn as nn

TINY = 1e-12
"""the smallest mean square a scale divides by (a channel that has been 0 stays 0)"""


def discounted_returns(x: torch.Tensor, mask: torch.Tensor, gamma: float) -> torch.Tensor:
    """G_t = x_t + gamma G_{t+1} within each episode, no bootstrap; x [B, T, ...], mask [B, T]
    (1 on real steps: the padding after an episode's end adds nothing)."""
    m = mask.reshape(mask.shape + (1,) * (x.dim() - mask.dim())).to(x.dtype)
    out = torch.zeros_like(x)
    g = torch.zeros_like(x[:, 0])
    for t in range(x.shape[1] - 1, -1, -1):
        g = (x[:, t] + gamma * g) * m[:, t]
        out[:, t] = g
    return out


class ReturnScale(nn.Module):
    """Per channel (the last dim), the running RMS of the discounted return; ``forward``
    divides by it. Debiased exponential averages over the batches of ``update`` (``beta`` per
    update), each channel's from its first non-zero batch on (the identity before). Buffers only: saved with the learner's
    state_dict, so a resumed run continues the same statistics."""

    def __init__(self, channels: int, gamma: float, beta: float = 0.99):
        super().__init__()
        self.gamma, self.beta = float(gamma), float(beta)
        self.register_buffer("mean_sq", torch.zeros(channels))
        self.register_buffer("debias", torch.zeros(channels))

    @torch.no_grad()
    def update(self, x: torch.Tensor, mask: torch.Tensor, weight: torch.Tensor) -> None:
        """Fold in a batch: ``x`` [B, T, ..., C] per-step values, ``mask`` [B, T] real steps,
        ``weight`` [B, T, ...] which entries count (live agent-steps)."""
        g = discounted_returns(x, mask, self.gamma)
        w = weight.to(x.dtype).unsqueeze(-1)
        n = w.sum().clamp_min(1.0)
        ms = (g.square() * w).reshape(-1, x.shape[-1]).sum(0) / n
        # a channel's average starts with its first non-zero batch: a need that has not yet
        # paid (no kill so far) gets no history of zeros that would inflate its first rewards
        on = ((self.debias > 0) | (ms > 0)).to(ms.dtype)
        b = 1.0 - (1.0 - self.beta) * on  # beta where the channel has started, else 1
        self.mean_sq.mul_(b).add_(ms * (1.0 - b))
        self.debias.mul_(b).add_(1.0 - b)

    def scale(self) -> torch.Tensor:
        """The per-channel scale (C,): sqrt of the debiased mean square; 1 for a channel that
        has not yet been non-zero."""
        started = self.debias > 0
        ms = self.mean_sq / self.debias.clamp_min(TINY)
        return torch.where(started, ms.clamp_min(TINY).sqrt(), torch.ones_like(ms))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` [..., C] in units of the channels' return scale."""
        return x / self.scale().to(x)
