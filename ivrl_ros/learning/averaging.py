"""The deployed policy as an exponential moving average of the learner's actor weights (Polyak
averaging of the policy: Nikishin et al. 2018, "Improving Stability in Deep Reinforcement Learning
with Weight Averaging"; PPO-EWMA, Hilton et al. 2022).

The learner's own weights keep acting while it trains (the episodes stay on-policy, so training is
unchanged); the average is what a run deploys: its evaluations, ``best.pt``, the final
re-evaluation, ONNX export and an agent node started from a checkpoint. A policy that oscillates
from update to update around a good one is steadier averaged over the last ~1/rate updates.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch


class PolicyAverage:
    """``w_avg <- (1 - rate) w_avg + rate w`` after every update, over the actor's floating-point
    state (its other entries are copied); starts at the weights of the first update."""

    def __init__(self, rate: float):
        if not 0.0 < rate <= 1.0:
            raise ValueError(f"policy average rate must be in (0, 1], got {rate}")
        self.rate = rate
        self.weights: dict[str, torch.Tensor] | None = None

    @torch.no_grad()
    def update(self, actor: torch.nn.Module) -> None:
        """Move the average towards ``actor``'s current weights."""
        sd = actor.state_dict()
        if self.weights is None:
            self.weights = {k: v.detach().clone() for k, v in sd.items()}
            return
        for k, v in sd.items():
            if v.is_floating_point():
                self.weights[k].mul_(1.0 - self.rate).add_(v, alpha=self.rate)
            else:
                self.weights[k].copy_(v)

    def state_dict(self) -> dict[str, torch.Tensor] | None:
        """The averaged actor state_dict (None before the first update)."""
        return self.weights

    def load_state_dict(self, weights: dict[str, torch.Tensor] | None) -> None:
        self.weights = (
            None if weights is None else {k: v.detach().clone() for k, v in weights.items()}
        )

    @contextmanager
    def applied(self, actor: torch.nn.Module) -> Iterator[None]:
        """Within the block ``actor`` holds the averaged weights (unchanged before the first
        update); the learner's weights are back afterwards."""
        if self.weights is None:
            yield
            return
        own = {k: v.detach().clone() for k, v in actor.state_dict().items()}
        actor.load_state_dict(self.weights)
        try:
            yield
        finally:
            actor.load_state_dict(own)
