"""VDN and QMIX value learners (Sunehag et al. 2018; Rashid et al. 2018), the PyMARL way.

The Actor's policy network outputs Q_i(o_i, .) here (one value per action; the agents act
epsilon-greedily on it, ``acting.epsilon_greedy``), and the team value is a mixer of the chosen
ones: ``mixer: sum`` is VDN, ``mixer: qmix`` QMIX (monotonic, hypernetworks of the state).

    Q_tot,t = f(Q_1(o_1,t)[a_1,t] .. Q_n(o_n,t)[a_n,t]; s_t)
    V'_t    = f'(Q'_1(o_1,t)[a*_1,t] .. ; s_t),  a*_i = argmax_avail Q_i (double Q) or of Q'_i
    y_t     = TD(lambda) / n-step return of r_t bootstrapped from V' (target networks f', Q')
    L       = (y_t - Q_tot,t)^2

Training data come from an episode replay buffer (``replay_episodes``; every update adds the
collected episodes and samples ``replay_batch`` of them); the target networks are copies
refreshed every ``target_update_episodes`` collected episodes; epsilon anneals linearly from
``epsilon_start`` to ``epsilon_finish`` over ``epsilon_anneal_steps`` env steps. The replay buffer
is not part of a checkpoint: a resumed run refills it.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
import torch
import torch.nn as nn

from ..acting import Actor
from ..algo_config import ValueConfig
from ..episodes import Batch
from ..mixers import make_mixer
from ..networks import masked_logits
from ..targets import compute_targets, masked_mean
from .common import BaselineLearner, alive_mask, frozen_copy

_STEP_PLUS_ONE = ("obs", "state", "avail")


def _stored(b: Batch) -> list[str]:
    """The fields of a batch the replay keeps (not the optional behaviour log-probabilities:
    replayed data is off-policy by construction, Q-learning needs no ratio)."""
    return [f.name for f in fields(Batch) if f.name != "behaviour_logp"]


class EpisodeReplay:
    """A FIFO buffer of whole episodes (numpy, padded to the episode limit), sampled uniformly."""

    def __init__(self, capacity: int, episode_limit: int):
        self.capacity, self.limit = int(capacity), int(episode_limit)
        self.store: dict[str, np.ndarray] = {}
        self.length = np.zeros(self.capacity, np.int64)
        self.next, self.size = 0, 0

    def _allocate(self, b: Batch) -> None:
        for name in _stored(b):
            x = getattr(b, name)
            T = self.limit + (1 if name in _STEP_PLUS_ONE else 0)
            # np.zeros maps pages lazily: memory grows as the buffer fills
            self.store[name] = np.zeros(
                (self.capacity, T) + tuple(x.shape[2:]), dtype=x.numpy().dtype
            )

    def add(self, b: Batch) -> None:
        """Append every episode of ``b`` (oldest episodes overwritten once full)."""
        if not self.store:
            self._allocate(b)
        lengths = b.mask.sum(1).to(torch.int64).numpy()
        for e in range(b.mask.shape[0]):
            k, T = self.next, int(lengths[e])
            for name in self.store:
                x = getattr(b, name)[e].numpy()
                row = self.store[name][k]
                row[:] = 0
                span = T + 1 if name in _STEP_PLUS_ONE else T
                row[:span] = x[:span]
            self.length[k] = T
            self.next = (k + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)

    def sample(self, k: int) -> Batch:
        """k episodes drawn uniformly without replacement (torch's RNG), padded to the longest."""
        idx = torch.randperm(self.size)[:k].numpy()
        T = int(self.length[idx].max())
        return Batch(
            **{
                name: torch.from_numpy(
                    self.store[name][idx, : T + (1 if name in _STEP_PLUS_ONE else 0)].copy()
                )
                for name in self.store
            }
        )


def bootstrap_q(
    q_online: torch.Tensor, q_target: torch.Tensor, avail: torch.Tensor, double_q: bool
) -> torch.Tensor:
    """max over available actions of the target Q-values, the action chosen by the online
    network (double Q) or by the target network itself. (..., A) -> (...)."""
    chooser = q_online if double_q else q_target
    best = masked_logits(chooser, avail).argmax(-1, keepdim=True)
    return q_target.gather(-1, best).squeeze(-1)


def epsilon_at(cfg: ValueConfig, env_steps: int) -> float:
    """The linear epsilon schedule."""
    if cfg.epsilon_anneal_steps == 0:
        return cfg.epsilon_finish
    frac = min(1.0, env_steps / cfg.epsilon_anneal_steps)
    return cfg.epsilon_start + frac * (cfg.epsilon_finish - cfg.epsilon_start)


class ValueLearner(BaselineLearner):
    def __init__(self, actor: Actor, env_info: dict[str, Any], cfg: ValueConfig):
        n, S = int(env_info["n_agents"]), int(env_info["state_shape"])
        mixer = make_mixer(cfg.mixer, n, S, cfg.mixer_cfg)
        critic = nn.ModuleDict(
            {
                "mixer": mixer,
                "target_mixer": frozen_copy(mixer),
                "target_q": frozen_copy(actor.policy),
            }
        )
        super().__init__(actor, env_info, cfg, critic)
        self.replay = EpisodeReplay(cfg.replay_episodes, int(env_info["episode_limit"]))
        self.episodes_since_target = 0

    def losses(self, b: Batch) -> dict[str, torch.Tensor]:
        c = self.cfg
        T = b.actions.shape[1]
        alive = alive_mask(b.avail)  # [B, T+1, n]
        q = self.actor.sequence_logits(b.obs)  # [B, T+1, n, A]
        q_taken = q[:, :T].gather(-1, b.actions.unsqueeze(-1)).squeeze(-1) * alive[:, :T]
        q_tot = self.critic["mixer"](q_taken, b.state[:, :T])  # [B, T]
        with torch.no_grad():
            q_target = self.actor.sequence_logits(b.obs, self.critic["target_q"])
            v_next = bootstrap_q(q.detach(), q_target, b.avail, c.double_q) * alive
            values = self.critic["target_mixer"](v_next, b.state)  # [B, T+1]
            y = compute_targets(
                c.target,
                b.extrinsic * c.reward_scale,
                values,
                b.terminated,
                b.mask,
                c.gamma,
                c.n_step,
                c.td_lambda,
            )
        td = y - q_tot
        return {
            "critic": masked_mean(td**2, b.mask),
            "v_tot": masked_mean(q_tot.detach(), b.mask),
            "target": masked_mean(y, b.mask),
            "adv_abs": masked_mean(td.detach().abs(), b.mask),
        }

    def update(self, b: Batch) -> dict[str, float]:
        """Add the collected episodes to the replay buffer, then one step on a replay sample
        (none until it holds ``replay_batch`` episodes); anneal epsilon, refresh the targets."""
        c = self.cfg
        self.replay.add(b)
        self.env_steps += b.env_steps
        self.episodes_since_target += b.mask.shape[0]
        out: dict[str, float] = {"replay_episodes": float(self.replay.size)}
        if self.replay.size >= c.replay_batch:
            L = self.losses(self.replay.sample(c.replay_batch))
            out["grad_norm"] = self.gradient_step(L["critic"])
            out.update({k: float(v.item()) for k, v in L.items()})
            out["loss"] = out["critic"]
        if self.episodes_since_target >= c.target_update_episodes:
            self.critic["target_q"].load_state_dict(self.actor.policy.state_dict())
            self.critic["target_mixer"].load_state_dict(self.critic["mixer"].state_dict())
            self.episodes_since_target = 0
        self.actor.epsilon.fill_(epsilon_at(c, self.env_steps))
        out["epsilon"] = float(self.actor.epsilon)
        self.actor.version += 1
        return out
