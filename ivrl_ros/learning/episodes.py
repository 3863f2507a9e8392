"""Whole episodes for the learner: the padded :class:`Batch` layout, the one buffer that builds it
(filled step by step by the fast trainer's runner, or episode by episode from ROS topics by
``nodes.assembler``), the live-robot mask, and per-episode statistics (what both trainers log).

Layout of a batch of B episodes padded to T = the longest episode (float32 unless noted)::

    obs        [B, T+1, n, obs_dim]  index T_b (the episode's length): final observation
    state      [B, T+1, S]
    avail      [B, T+1, n, A]        available actions (a dead robot has only the no-op, id 0)
    actions    [B, T, n]   int64
    needs_w    [B, T, n, K]          needs weights used when acting (the reward's weights)
    utilities  [B, T, n, K]
    extrinsic  [B, T]
    terminated [B, T]                1 = a terminal outcome at step t (never a time-limit cut)
    mask       [B, T]                1 = a real step
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np
import torch


@dataclass
class Batch:
    """A padded batch of B whole episodes (torch tensors; layout in the module docstring)."""

    obs: torch.Tensor
    state: torch.Tensor
    avail: torch.Tensor
    actions: torch.Tensor
    needs_w: torch.Tensor
    utilities: torch.Tensor
    extrinsic: torch.Tensor
    terminated: torch.Tensor
    mask: torch.Tensor
    behaviour_logp: torch.Tensor | None = None
    """[B, T, n] log mu(a_i,t | o_i,t) of the policy that acted, where known (ROS agents
    publish it); None: acted by the learner's current policy (the fast trainer)"""

    @property
    def env_steps(self) -> int:
        return int(self.mask.sum().item())

    def select(self, idx: torch.Tensor) -> Batch:
        """The episodes ``idx`` (B',) as a batch padded to the longest of them."""
        T = max(int(self.mask[idx].sum(1).max().item()), 1)
        steps = {"obs": T + 1, "state": T + 1, "avail": T + 1}
        return Batch(
            **{
                f.name: getattr(self, f.name)[idx, : steps.get(f.name, T)]
                for f in fields(Batch)
                if getattr(self, f.name) is not None
            }
        )

    @classmethod
    def concat(cls, parts: Sequence[Batch]) -> Batch:
        """Several batches as one, each zero-padded to the longest episode (the padding a
        :class:`BatchBuffer` leaves); behaviour_logp is kept only if every part has it."""
        T = max(int(p.actions.shape[1]) for p in parts)
        out = {}
        for f in fields(cls):
            xs = [getattr(p, f.name) for p in parts]
            if any(x is None for x in xs):
                continue
            L = T + 1 if f.name in ("obs", "state", "avail") else T
            out[f.name] = torch.cat(
                [
                    torch.nn.functional.pad(x, [0, 0] * (x.dim() - 2) + [0, L - x.shape[1]])
                    for x in xs
                ]
            )
        return cls(**out)

    def minibatches(self, k: int, by_length: bool = False) -> list[Batch]:
        """Split into B / k batches of ``k`` episodes in collection order, or grouped by length
        (shortest first: least padding, but every split then gets one kind of episode, e.g. all
        the time-limit draws, which learns worse: studies/fast_setting/)."""
        B = len(self.mask)
        order = torch.argsort(self.mask.sum(1), stable=True) if by_length else torch.arange(B)
        return [self.select(order[i : i + k]) for i in range(0, B, k)]


class EpisodeArrays(Protocol):
    """One unpadded episode of length T (e.g. ``nodes.assembler.Episode``)."""

    obs: np.ndarray  # [T+1, n, obs_dim]
    state: np.ndarray  # [T+1, S]
    avail: np.ndarray  # [T+1, n, A]
    actions: np.ndarray  # [T, n]
    needs_w: np.ndarray  # [T, n, K]
    utilities: np.ndarray  # [T, n, K]
    extrinsic: np.ndarray  # [T]
    terminated: np.ndarray  # [T]


class BatchBuffer:
    """Zeroed numpy storage for B episodes of up to ``max_len`` steps, turned into a Batch."""

    def __init__(
        self,
        n_episodes: int,
        max_len: int,
        n_agents: int,
        obs_dim: int,
        n_actions: int,
        state_dim: int,
        n_needs: int,
        behaviour: bool = False,
    ):
        B, L, n = n_episodes, max_len, n_agents
        if behaviour:  # the acting policies' log-probabilities (Batch.behaviour_logp)
            self.behaviour_logp = np.zeros((B, L, n), np.float32)
        self.obs = np.zeros((B, L + 1, n, obs_dim), np.float32)
        self.state = np.zeros((B, L + 1, state_dim), np.float32)
        self.avail = np.zeros((B, L + 1, n, n_actions), np.float32)
        self.actions = np.zeros((B, L, n), np.int64)
        self.needs_w = np.zeros((B, L, n, n_needs), np.float32)
        self.utilities = np.zeros((B, L, n, n_needs), np.float32)
        self.extrinsic = np.zeros((B, L), np.float32)
        self.terminated = np.zeros((B, L), np.float32)
        self.mask = np.zeros((B, L), np.float32)

    def put_episode(self, b: int, ep: EpisodeArrays) -> None:
        """Copy a whole episode into row ``b`` (its steps marked real in ``mask``)."""
        T = int(ep.actions.shape[0])
        self.obs[b, : T + 1], self.state[b, : T + 1], self.avail[b, : T + 1] = (
            ep.obs,
            ep.state,
            ep.avail,
        )
        self.actions[b, :T], self.needs_w[b, :T], self.utilities[b, :T] = (
            ep.actions,
            ep.needs_w,
            ep.utilities,
        )
        self.extrinsic[b, :T], self.terminated[b, :T], self.mask[b, :T] = (
            ep.extrinsic,
            ep.terminated,
            1.0,
        )
        if hasattr(self, "behaviour_logp"):
            self.behaviour_logp[b, :T] = ep.behaviour_logp

    def to_batch(self, length: int) -> Batch:
        """The first ``length`` steps as a Batch (tensors share memory with this buffer)."""
        T = int(length)
        steps = {"obs": T + 1, "state": T + 1, "avail": T + 1}
        return Batch(
            **{
                f.name: torch.from_numpy(getattr(self, f.name)[:, : steps.get(f.name, T)])
                for f in fields(Batch)
                if hasattr(self, f.name)
            }
        )


def batch_from_episodes(episodes: Sequence[EpisodeArrays]) -> Batch:
    """Pad unpadded episodes (e.g. assembled from ROS topics) into one Batch."""
    if not episodes:
        raise ValueError("batch_from_episodes needs at least one episode")
    e0 = episodes[0]
    T = max(int(ep.actions.shape[0]) for ep in episodes)
    behaviour = all(getattr(ep, "behaviour_logp", None) is not None for ep in episodes)
    buf = BatchBuffer(
        len(episodes),
        T,
        e0.obs.shape[1],
        e0.obs.shape[2],
        e0.avail.shape[2],
        e0.state.shape[1],
        e0.needs_w.shape[2],
        behaviour,
    )
    for b, ep in enumerate(episodes):
        buf.put_episode(b, ep)
    return buf.to_batch(T)


def live_agent_steps(avail, mask):
    """1 where a robot is alive on a real step: [B, T, n] from avail [B, >=T, n, A], mask [B, T].

    A dead robot has only the no-op (action 0) available. Works on numpy arrays and tensors."""
    T = mask.shape[1]
    alive = avail[:, :T, :, 1:].sum(-1) > 0
    if isinstance(alive, torch.Tensor):
        return alive.to(mask.dtype) * mask[..., None]
    return alive.astype(np.float32) * mask[..., None]


def mean_needs_weight(needs_w: np.ndarray, avail: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean needs weight per category [K] over live robots on real steps (numpy)."""
    live = live_agent_steps(avail, mask)
    return (needs_w * live[..., None]).sum((0, 1, 2)) / max(float(live.sum()), 1.0)


@dataclass
class EpisodeStats:
    """Per-episode extrinsic metrics (evaluation always uses these) and needs diagnostics."""

    won: np.ndarray  # [E] bool
    enemies_killed: np.ndarray  # [E]
    n_enemies: np.ndarray  # [E]
    ext_return: np.ndarray  # [E] extrinsic episode return
    innate_return: np.ndarray  # [E] sum_t sum_i w . u (unscaled)
    length: np.ndarray  # [E]
    needs_mean: np.ndarray  # [K] mean needs weight per category over live agent-steps
    allies_dead: np.ndarray  # [E] team robots lost (NaN when not reported)

    PER_EPISODE = (
        "won",
        "enemies_killed",
        "n_enemies",
        "ext_return",
        "innate_return",
        "length",
        "allies_dead",
    )

    @classmethod
    def of_batch(
        cls,
        batch: Batch,
        won: Sequence[bool],
        enemies_killed: Sequence[int],
        n_enemies: Sequence[int] | None = None,
        allies_dead: Sequence[int] | None = None,
    ) -> EpisodeStats:
        """Statistics of the episodes in ``batch`` (their outcomes given per episode;
        ``n_enemies`` / ``allies_dead`` unknown -> NaN, and so are ``kill_frac`` / ``allies_lost``)."""
        mask = batch.mask.numpy()
        needs_w, util = batch.needs_w.numpy(), batch.utilities.numpy()
        unknown = np.full(len(won), np.nan)
        n_en = unknown if n_enemies is None else np.asarray(n_enemies, float)
        lost = unknown if allies_dead is None else np.asarray(allies_dead, float)
        return cls(
            won=np.asarray(won, bool),
            enemies_killed=np.asarray(enemies_killed, float),
            n_enemies=n_en,
            allies_dead=lost,
            ext_return=(batch.extrinsic.numpy() * mask).sum(1),
            innate_return=((needs_w * util).sum((2, 3)) * mask).sum(1),
            length=mask.sum(1).astype(np.int64),
            needs_mean=mean_needs_weight(needs_w, batch.avail.numpy(), mask),
        )

    @classmethod
    def concat(cls, parts: Sequence[EpisodeStats], limit: int | None = None) -> EpisodeStats:
        """Several rounds of episodes as one (the first ``limit`` episodes if given)."""
        cat = {f: np.concatenate([getattr(s, f) for s in parts])[:limit] for f in cls.PER_EPISODE}
        return cls(**cat, needs_mean=np.mean([s.needs_mean for s in parts], 0))

    def summary(
        self, n_agents: int, need_names: Sequence[str], prefix: str = ""
    ) -> dict[str, float]:
        """Scalar metrics: win rate, kills per unit, returns, episode length, mean needs weights."""
        out = {
            f"{prefix}win_rate": float(self.won.mean()),
            f"{prefix}kills_per_unit": float(self.enemies_killed.mean() / n_agents),
            f"{prefix}kill_frac": float(
                (self.enemies_killed / np.maximum(self.n_enemies, 1)).mean()
            ),
            f"{prefix}ext_return": float(self.ext_return.mean()),
            f"{prefix}innate_return": float(self.innate_return.mean()),
            f"{prefix}ep_len": float(self.length.mean()),
            f"{prefix}allies_lost": float(self.allies_dead.mean()),
        }
        for k, name in enumerate(need_names):
            out[f"{prefix}w_{name}"] = float(self.needs_mean[k])
        return out


def assembled_update_metrics(
    batch: Batch,
    episodes: Sequence,
    version: int,
    n_agents: int,
    need_names: Sequence[str],
    arena_ends: Sequence[dict],
) -> dict:
    """central_trainer's learning metrics of one update on ``episodes`` (assembled from ROS
    topics: each with ``battle_won``, ``enemies_killed``, ``allies_dead`` and the per-step
    policy ``versions``, -1 where no action was acted) as ``batch``; ``version`` is the policy
    version after the update and ``arena_ends`` the arenas' episode-end events since the last
    one (every episode the arenas ended, used or not). ``policy_lag`` is the mean number of
    updates between the oldest policy that acted in an episode and the one it trained."""
    stats = EpisodeStats.of_batch(
        batch,
        [ep.battle_won for ep in episodes],
        [ep.enemies_killed for ep in episodes],
        allies_dead=[ep.allies_dead for ep in episodes],
    ).summary(n_agents, need_names)
    acted = [int(ep.versions[ep.versions >= 0].min(initial=version - 1)) for ep in episodes]
    return {
        "win_rate": stats["win_rate"],
        "ext_return": stats["ext_return"],
        "ep_len": stats["ep_len"],
        "kills_per_unit": stats["kills_per_unit"],
        "needs_w": {k: stats[f"w_{k}"] for k in need_names},
        "arena_episodes": len(arena_ends),
        "arena_win_rate": (
            float(np.mean([bool(e.get("battle_won")) for e in arena_ends])) if arena_ends else None
        ),
        "policy_lag": float(np.mean([version - 1 - a for a in acted])),
    }
