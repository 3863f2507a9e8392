"""MAPPO (Yu et al. 2022): clipped PPO for the decentralised actors with a centralised value
V(s) of the global state, GAE(lambda) advantages and normalised value targets.

Per batch (acted by the current policy, so the old log-probabilities are this policy's):

    y_t   = TD(lambda) return of r_t from V(s)  (= GAE(lambda) advantage + V(s_t))
    A_t   = (y_t - V(s_t)) standardised over the batch, shared by the robots
    rho   = pi(a_i,t|o_i,t) / pi_old(a_i,t|o_i,t)
    L_pi  = -min(rho A_t, clip(rho, 1 - eps, 1 + eps) A_t) - entropy_coef H(pi)
    L_V   = max(huber(V_n - y_n), huber(clip(V_n, V_n,old +- eps) - y_n))

for ``ppo_epochs`` passes over the whole batch (one minibatch, MAPPO's SMAC setting); V_n and y_n
are in the units of the running return statistics (``value_norm``), and V(s) is the model's trunk
(a GRU over the episode's states by default, like rMAPPO).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..acting import Actor
from ..algo_config import MAPPOConfig
from ..episodes import Batch
from ..networks import build_trunks, masked_log_probs
from ..targets import compute_targets, masked_mean
from .common import BaselineLearner, alive_mask

HUBER_DELTA = 10.0


class ValueNorm(nn.Module):
    """Running mean / variance of the value targets with debiased exponential averages
    (beta close to 1, as in MAPPO); normalise() / denormalise() between return and network units."""

    def __init__(self, beta: float = 0.99999, eps: float = 1e-5):
        super().__init__()
        self.beta, self.eps = beta, eps
        self.register_buffer("mean", torch.zeros(()))
        self.register_buffer("mean_sq", torch.zeros(()))
        self.register_buffer("debias", torch.zeros(()))

    def stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        d = self.debias.clamp_min(self.eps)
        mean = self.mean / d
        var = (self.mean_sq / d - mean**2).clamp_min(1e-2)
        return mean, var.sqrt()

    @torch.no_grad()
    def update(self, x: torch.Tensor, mask: torch.Tensor) -> None:
        m = mask.to(x.dtype)
        n = m.sum().clamp_min(1.0)
        self.mean.mul_(self.beta).add_((x * m).sum() / n * (1 - self.beta))
        self.mean_sq.mul_(self.beta).add_((x**2 * m).sum() / n * (1 - self.beta))
        self.debias.mul_(self.beta).add_(1 - self.beta)

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.stats()
        return (x - mean) / std

    def denormalise(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.stats()
        return x * std + mean


def ppo_policy_loss(
    logp: torch.Tensor, logp_old: torch.Tensor, adv: torch.Tensor, clip: float, mask: torch.Tensor
) -> torch.Tensor:
    """-mean min(rho A, clip(rho, 1-clip, 1+clip) A) over ``mask``, rho = exp(logp - logp_old)."""
    rho = torch.exp(logp - logp_old)
    surrogate = torch.minimum(rho * adv, rho.clamp(1.0 - clip, 1.0 + clip) * adv)
    return -masked_mean(surrogate, mask)


def clipped_value_loss(
    v: torch.Tensor, v_old: torch.Tensor, y: torch.Tensor, clip: float, mask: torch.Tensor
) -> torch.Tensor:
    """max(huber(v - y), huber(v_old + clip(v - v_old) - y)), masked mean."""
    v_clipped = v_old + (v - v_old).clamp(-clip, clip)
    huber = lambda e: F.huber_loss(e, torch.zeros_like(e), reduction="none", delta=HUBER_DELTA)
    return masked_mean(torch.maximum(huber(v - y), huber(v_clipped - y)), mask)


class MAPPOLearner(BaselineLearner):
    def __init__(self, actor: Actor, env_info: dict[str, Any], cfg: MAPPOConfig):
        S = int(env_info["state_shape"])
        critic = nn.ModuleDict({"value": build_trunks(S, 1, 1, cfg.model), "norm": ValueNorm()})
        super().__init__(actor, env_info, cfg, critic)

    def state_values(self, state: torch.Tensor) -> torch.Tensor:
        """V(s) in network units (normalised): state (B, T, S) -> (B, T)."""
        v, _ = self.critic["value"].rows(state, None)
        return v.squeeze(-1)

    def update(self, b: Batch) -> dict[str, float]:
        c = self.cfg
        T = b.actions.shape[1]
        norm: ValueNorm = self.critic["norm"]
        live = alive_mask(b.avail[:, :T]) * b.mask.unsqueeze(-1)
        with torch.no_grad():
            logits, _ = self.actor.sequence_outputs(b.obs)
            logp_old = (
                masked_log_probs(logits[:, :T], b.avail[:, :T])
                .gather(-1, b.actions.unsqueeze(-1))
                .squeeze(-1)
            )
            v_old_n = self.state_values(b.state)  # [B, T+1]
            v_old = norm.denormalise(v_old_n) if c.value_norm else v_old_n
            y = compute_targets(
                c.target,
                b.extrinsic * c.reward_scale,
                v_old,
                b.terminated,
                b.mask,
                c.gamma,
                c.n_step,
                c.td_lambda,
            )
            adv = y - v_old[:, :T]
            mu = masked_mean(adv, b.mask)
            sd = masked_mean((adv - mu) ** 2, b.mask).sqrt()
            adv = ((adv - mu) / (sd + 1e-8)).unsqueeze(-1)  # [B, T, 1]
            if c.value_norm:
                norm.update(y, b.mask)
                y_n = norm.normalise(y)
            else:
                y_n = y
        out: dict[str, float] = {}
        for _ in range(c.ppo_epochs):
            logits, _ = self.actor.sequence_outputs(b.obs)
            logp_all = masked_log_probs(logits[:, :T], b.avail[:, :T])
            logp = logp_all.gather(-1, b.actions.unsqueeze(-1)).squeeze(-1)
            L = {
                "policy": ppo_policy_loss(logp, logp_old, adv, c.ppo_clip, live),
                "entropy": masked_mean(-(logp_all.exp() * logp_all).sum(-1), live),
                "critic": clipped_value_loss(
                    self.state_values(b.state)[:, :T], v_old_n[:, :T], y_n, c.ppo_clip, b.mask
                ),
            }
            loss = L["policy"] - c.entropy_coef * L["entropy"] + c.critic_coef * L["critic"]
            out["grad_norm"] = self.gradient_step(loss)
        with torch.no_grad():
            kl = masked_mean(logp_old - logp.detach(), live)
        out.update({k: float(v.item()) for k, v in L.items()})
        out.update(
            {
                "loss": float(loss.item()),
                "approx_kl": float(kl.item()),
                "v_tot": float(masked_mean(v_old[:, :T], b.mask).item()),
                "adv_abs": float(masked_mean((y - v_old[:, :T]).abs(), b.mask).item()),
            }
        )
        self.actor.version += 1
        self.env_steps += b.env_steps
        return out
