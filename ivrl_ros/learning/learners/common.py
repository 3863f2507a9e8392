"""What the learners share: the optimiser (also IVDAC's) and, for the baselines, one clipped
gradient step per update over the actor and the critic modules, the env-step clock, state for
checkpoints, target networks."""

from __future__ import annotations

import copy
from typing import Any

import torch
import torch.nn as nn

from ..acting import Actor
from ..algo_config import ActorCriticConfig, AlgoConfig
from ..networks import alive_rows


def make_optimizer(params, cfg: AlgoConfig) -> torch.optim.Optimizer:
    """The algorithm's optimiser (RMSprop or Adam) over parameters or parameter groups."""
    if cfg.optimizer == "rmsprop":
        return torch.optim.RMSprop(params, lr=cfg.lr, alpha=cfg.optim_alpha, eps=cfg.optim_eps)
    return torch.optim.Adam(params, lr=cfg.lr, eps=cfg.optim_eps)


class BaselineLearner:
    """Base of the baselines: ``critic`` holds every learner-side module (target copies frozen)."""

    def __init__(
        self, actor: Actor, env_info: dict[str, Any], cfg: AlgoConfig, critic: nn.ModuleDict
    ):
        self.actor, self.cfg, self.critic = actor, cfg, critic
        self.n_agents = int(env_info["n_agents"])
        self.n_actions = int(env_info["n_actions"])
        self.state_dim = int(env_info["state_shape"])
        self.params = [
            p for p in list(actor.parameters()) + list(critic.parameters()) if p.requires_grad
        ]
        self.optimizer = make_optimizer(self.params, cfg)
        self.env_steps = 0  # env steps seen by update() (restored on resume)

    def gradient_step(self, loss: torch.Tensor) -> float:
        """zero_grad, backward, global-norm clip, step; returns the gradient norm."""
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        gn = torch.nn.utils.clip_grad_norm_(self.params, self.cfg.grad_clip)
        self.optimizer.step()
        return float(gn.item())

    def actor_critic_update(self, L: dict[str, torch.Tensor], env_steps: int) -> dict[str, float]:
        """One step on L_pi - entropy_coef H + critic_coef L_V (the actor-critic baselines);
        bumps the policy version and the env-step clock; -> the metrics."""
        c: ActorCriticConfig = self.cfg
        loss = L["policy"] - c.entropy_coef * L["entropy"] + c.critic_coef * L["critic"]
        gn = self.gradient_step(loss)
        self.actor.version += 1
        self.env_steps += env_steps
        return {
            **{k: float(v.item()) for k, v in L.items()},
            "loss": float(loss.item()),
            "grad_norm": gn,
        }

    def state_dict(self) -> dict[str, Any]:
        return self.critic.state_dict()

    def load_state_dict(self, sd: dict[str, Any]) -> None:
        self.critic.load_state_dict(sd)


def frozen_copy(module: nn.Module) -> nn.Module:
    """A target network: a copy of ``module`` that no optimiser or gradient reaches."""
    target = copy.deepcopy(module)
    target.requires_grad_(False)
    return target


def alive_mask(avail: torch.Tensor) -> torch.Tensor:
    """1 where a robot is alive (it has an action besides the no-op): avail (..., A) -> (...)."""
    return alive_rows(avail).to(torch.float32)
