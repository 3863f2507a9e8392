"""COMA (Foerster et al. 2018): decentralised actors, a centralised critic Q(s, a) and the
counterfactual baseline that marginalises out one robot's own action.

For robot i the critic sees the global state, o_i, i's id and the other robots' actions (i's own
action slot is zeroed) and outputs Q_i(s, (a_-i, a')) for every action a' of i at once:

    A_i,t = Q_i(s_t, a_t)[a_i,t] - sum_a' pi(a'|o_i,t) Q_i(s_t, a_t)[a']     # counterfactual advantage
    y_i,t = TD(lambda) return of the team reward r_t from the target critic's Q_i(s, a)[a_i]
    L_Q   = (y_i,t - Q_i(s_t, a_t)[a_i,t])^2,      L_pi = -log pi(a_i,t|o_i,t) A_i,t

At the final observation of a time-limit cut no action was taken: the bootstrap there uses actions
sampled from the current policies (as if the episode went on one more step). The target critic is
a copy refreshed every ``target_update_episodes`` episodes.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..acting import Actor
from ..algo_config import COMAConfig
from ..episodes import Batch
from ..networks import masked_log_probs
from ..targets import compute_targets, masked_mean
from .common import BaselineLearner, alive_mask, frozen_copy


def counterfactual_advantage(
    q: torch.Tensor, pi: torch.Tensor, actions: torch.Tensor
) -> torch.Tensor:
    """A = Q[a] - sum_a' pi(a') Q[a'] for Q-values q (..., A), policy pi (..., A), actions (...)."""
    return q.gather(-1, actions.unsqueeze(-1)).squeeze(-1) - (pi * q).sum(-1)


def critic_inputs(
    state: torch.Tensor, obs: torch.Tensor, actions: torch.Tensor, n_actions: int
) -> torch.Tensor:
    """Per-robot critic input (B, T, n, S + d + n + n*A): state, own observation, own id one-hot,
    every robot's action one-hot with the robot's own slot zeroed. state (B, T, S), obs
    (B, T, n, d), actions (B, T, n) int64."""
    B, T, n, _ = obs.shape
    onehot = F.one_hot(actions, n_actions).to(obs.dtype)  # [B, T, n, A]
    others = 1.0 - torch.eye(n, dtype=obs.dtype)  # [i, j] = j != i
    joint = onehot.unsqueeze(2) * others[:, :, None]  # [B, T, i, j, A]
    ids = torch.eye(n, dtype=obs.dtype).expand(B, T, n, n)
    return torch.cat(
        [
            state.unsqueeze(2).expand(B, T, n, state.shape[-1]),
            obs,
            ids,
            joint.reshape(B, T, n, n * n_actions),
        ],
        -1,
    )


class COMACritic(nn.Module):
    """Q_i(s, (a_-i, .)): a 3-layer ReLU MLP, one output per action of robot i."""

    def __init__(self, in_dim: int, n_actions: int, hidden: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(in_dim, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, n_actions),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class COMALearner(BaselineLearner):
    def __init__(self, actor: Actor, env_info: dict[str, Any], cfg: COMAConfig):
        n, A, S = (
            int(env_info["n_agents"]),
            int(env_info["n_actions"]),
            int(env_info["state_shape"]),
        )
        q = COMACritic(S + actor.obs_dim + n + n * A, A, cfg.critic_hidden)
        super().__init__(actor, env_info, cfg, nn.ModuleDict({"q": q, "target_q": frozen_copy(q)}))
        self.episodes_since_target = 0

    def bootstrap_actions(self, b: Batch, logp_all: torch.Tensor) -> torch.Tensor:
        """(B, T+1, n): the batch's actions on real steps, actions sampled from the current
        policies elsewhere (the final observation of each episode, padding)."""
        sampled = torch.distributions.Categorical(logits=logp_all).sample()  # [B, T+1, n]
        T = b.actions.shape[1]
        real = b.mask.unsqueeze(-1).bool()
        sampled[:, :T] = torch.where(real, b.actions, sampled[:, :T])
        return sampled

    def losses(self, b: Batch) -> dict[str, torch.Tensor]:
        c = self.cfg
        B, T, n = b.actions.shape
        logits, _ = self.actor.sequence_outputs(b.obs)
        logp_all = masked_log_probs(logits, b.avail)  # [B, T+1, n, A]
        acts = self.bootstrap_actions(b, logp_all.detach())
        x = critic_inputs(b.state, b.obs, acts, self.n_actions)
        q = self.critic["q"](x[:, :T])  # [B, T, n, A]
        with torch.no_grad():
            q_next = self.critic["target_q"](x).gather(-1, acts.unsqueeze(-1)).squeeze(-1)
        r = (b.extrinsic * c.reward_scale).unsqueeze(-1).expand(B, T, n)
        y = compute_targets(
            c.target, r, q_next, b.terminated, b.mask, c.gamma, c.n_step, c.td_lambda
        )
        q_taken = q.gather(-1, b.actions.unsqueeze(-1)).squeeze(-1)
        live = alive_mask(b.avail[:, :T]) * b.mask.unsqueeze(-1)
        pi = logp_all[:, :T].exp()
        adv = counterfactual_advantage(q.detach(), pi.detach(), b.actions)
        logp = logp_all[:, :T].gather(-1, b.actions.unsqueeze(-1)).squeeze(-1)
        return {
            "critic": masked_mean((y - q_taken) ** 2, live),
            "policy": -masked_mean(logp * adv, live),
            "entropy": masked_mean(-(pi * logp_all[:, :T]).sum(-1), live),
            "v_tot": masked_mean(q_taken.detach(), live),
            "adv_abs": masked_mean(adv.abs(), live),
        }

    def update(self, b: Batch) -> dict[str, float]:
        out = self.actor_critic_update(self.losses(b), b.env_steps)
        self.episodes_since_target += b.mask.shape[0]
        if self.episodes_since_target >= self.cfg.target_update_episodes:
            self.critic["target_q"].load_state_dict(self.critic["q"].state_dict())
            self.episodes_since_target = 0
        return out
