"""IA2C, the paper's IAL baseline: independent actor-critics.

Every robot learns as if alone: its critic V_i(o_i) sees only its own observation (no mixer, no
global state) and regresses the team's extrinsic return; its policy follows its own advantage:

    y_i,t = TD(lambda) / n-step return of the team reward r_t bootstrapped from V_i
    L_V   = (y_i,t - V_i(o_i,t))^2,      A_i,t = y_i,t - V_i(o_i,t)  (detached)
    L_pi  = -log pi(a_i,t | o_i,t) A_i,t - entropy_coef H(pi(.|o_i,t))

As in EPyMARL's IA2C a robot's episode is the team's: after its death it still sees the team's
reward (its critic learns the value of the team going on without it), only its policy stops
learning (it has nothing but the no-op). Measured: making a death the robot's own terminal state
taught robots to keep out of the fight (0.00 greedy win rate on homogeneous_long_range at 30k env
steps, episodes running to the time limit).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn

from ..acting import Actor
from ..algo_config import IA2CConfig
from ..episodes import Batch
from ..networks import build_trunks, masked_log_probs
from ..targets import compute_targets, masked_mean
from .common import BaselineLearner, alive_mask


class IA2CLearner(BaselineLearner):
    def __init__(self, actor: Actor, env_info: dict[str, Any], cfg: IA2CConfig):
        critic = nn.ModuleDict({"value": build_trunks(actor.in_dim, 1, actor.n_groups, cfg.model)})
        super().__init__(actor, env_info, cfg, critic)

    def agent_values(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (B, T, n, d) -> V_i(o_i) (B, T, n), each from its own observation only."""
        xr, group = self.actor.sequence_rows(obs)
        B, T, n, _ = obs.shape
        v, _ = self.critic["value"].rows(xr, group)
        return v.reshape(B, n, T).permute(0, 2, 1)

    def losses(self, b: Batch) -> dict[str, torch.Tensor]:
        c = self.cfg
        B, T, n = b.actions.shape
        logits, _ = self.actor.sequence_outputs(b.obs)
        live = alive_mask(b.avail[:, :T]) * b.mask.unsqueeze(-1)
        v = self.agent_values(b.obs)  # [B, T+1, n]
        r = (b.extrinsic * c.reward_scale).unsqueeze(-1).expand(B, T, n)
        y = compute_targets(
            c.target, r, v.detach(), b.terminated, b.mask, c.gamma, c.n_step, c.td_lambda
        )
        td = y - v[:, :T]
        logp_all = masked_log_probs(logits[:, :T], b.avail[:, :T])
        logp = logp_all.gather(-1, b.actions.unsqueeze(-1)).squeeze(-1)
        return {
            "critic": masked_mean(td**2, b.mask),
            "policy": -masked_mean(logp * td.detach(), live),
            "entropy": masked_mean(-(logp_all.exp() * logp_all).sum(-1), live),
            "v_tot": masked_mean(v[:, :T].detach(), live),
            "adv_abs": masked_mean(td.detach().abs(), live),
        }

    def update(self, b: Batch) -> dict[str, float]:
        return self.actor_critic_update(self.losses(b), b.env_steps)
