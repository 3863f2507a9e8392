"""The one acting code path: observation -> action + needs weights + new hidden state.

Used batched by the fast trainer (all agents of all parallel arenas in one call) and with n = 1
by ``ivrl_ros.nodes.agent_node``. The observation preprocessing (agent-id and robot-kind one-hot
inputs) lives here, so training and deployment cannot drift apart.

    actor = Actor.from_checkpoint(path)      # or Actor(algo_config, env_info)
    h = actor.initial_hidden(n)
    actions, needs_w, h = actor.act(obs, avail, agent_ids, h, greedy=False)

The network step itself (:meth:`Actor.step_tensors`: preprocessing, trunks, masking, softmax,
needs head) is what ``ivrl_ros.learning.deploy.onnx_export`` writes as an ONNX graph; agent nodes of
either backend evaluate it (:meth:`Actor.step` here) and select with the torch-free
:mod:`ivrl_ros.learning.selection`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn as nn

from . import checkpoint as ckpt
from .algo_config import AlgoConfig, algo_from_dict
from .config import to_dict
from .networks import (
    alive_rows,
    build_needs,
    build_trunks,
    masked_log_probs,
    masked_logits,
)
from .selection import PolicyOutputError, StepOutputs
from .selection import check_outputs as check_step_outputs


def check_outputs(
    actions: torch.Tensor, needs_w: torch.Tensor, avail: torch.Tensor, tol: float = 1e-3
) -> None:
    """Raise :class:`PolicyOutputError` unless every action is available and every needs-weights
    row is finite, non-negative and sums to 1 (within ``tol``). actions (n,), needs_w (n, K),
    avail (n, A); the checks are :func:`ivrl_ros.learning.selection.check_outputs`."""
    check_step_outputs(actions.numpy(), needs_w.numpy(), avail.numpy(), tol=tol)


class Actor(nn.Module):
    """Decentralised acting networks of one team: policy pi(a|o) and needs omega(w|o).

    ``needs_preset``: weights for needs='fixed' (required there) or the initial needs weights
    for needs='learned' (``needs_init``); resolved by the trainer so agents need no sim config.
    """

    def __init__(
        self,
        config: AlgoConfig | Mapping[str, Any],
        env_info: Mapping[str, Any],
        needs_preset: Sequence[float] | None = None,
    ):
        super().__init__()
        self.config = config if isinstance(config, AlgoConfig) else algo_from_dict(dict(config))
        self.env_info = dict(env_info)
        cfg, m = self.config, self.config.model
        self.n_agents = int(env_info["n_agents"])
        self.obs_dim = int(env_info["obs_shape"])
        self.n_actions = int(env_info["n_actions"])
        self.n_needs = int(env_info["n_needs"])
        kinds = list(env_info.get("agent_kinds") or ["agent"] * self.n_agents)
        self.kind_names = list(env_info.get("kind_names") or sorted(set(kinds)))
        kind_idx = [self.kind_names.index(k) for k in kinds]
        self.n_kinds = len(self.kind_names)
        self.n_groups = self.n_kinds if m.param_sharing == "kind" else 1
        self.register_buffer(
            "agent_kind", torch.tensor(kind_idx, dtype=torch.long), persistent=False
        )
        self.register_buffer(
            "agent_group",
            torch.tensor(kind_idx if self.n_groups > 1 else [0] * self.n_agents, dtype=torch.long),
            persistent=False,
        )
        self.frames = m.frames
        self.in_dim = (
            self.obs_dim * self.frames
            + (self.n_agents if m.agent_id_onehot else 0)
            + (self.n_kinds if m.kind_onehot else 0)
        )
        feats = ([torch.eye(self.n_agents)] if m.agent_id_onehot else []) + (
            [torch.eye(self.n_kinds)[self.agent_kind]] if m.kind_onehot else []
        )
        self.register_buffer(
            "_agent_feats",
            torch.cat(feats, -1) if feats else torch.zeros(self.n_agents, 0),
            persistent=False,
        )  # (n, id one-hot | kind one-hot)
        self.policy = build_trunks(self.in_dim, self.n_actions, self.n_groups, m)
        self.needs_preset = None if needs_preset is None else [float(x) for x in needs_preset]
        if cfg.needs == "learned":
            self.needs = build_needs(self.in_dim, self.n_needs, self.n_groups, m, self.needs_preset)
        else:
            self.needs = None
        if cfg.needs == "fixed":
            if self.needs_preset is None:
                raise ValueError("needs='fixed' requires needs_preset (character weights)")
            fixed = torch.tensor(self.needs_preset, dtype=torch.float32)
        else:
            fixed = torch.full((self.n_needs,), 1.0 / self.n_needs)
        if fixed.numel() != self.n_needs:
            raise ValueError(
                f"needs preset has {fixed.numel()} weights, env has {self.n_needs} needs"
            )
        self.register_buffer("fixed_needs", fixed / fixed.sum())
        if cfg.action_selection == "epsilon_greedy":
            # the exploration rate travels with the weights (blob, checkpoint), so a robot node
            # explores exactly as the trainer's schedule says
            self.register_buffer("epsilon", torch.tensor(float(cfg.epsilon_start)))
        self.version = 0
        self._gen: torch.Generator | None = None

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_checkpoint(cls, path: str | Path) -> Actor:
        """The policy a checkpoint holds (its algorithm, env_info, weights and version)."""
        data = ckpt.load_checkpoint(path)
        actor = cls(data["algo"], data["env_info"], data.get("needs_preset"))
        actor.load_state_dict(data["actor"])
        actor.version = int(data.get("policy_version", 0))
        return actor

    def seed(self, seed: int) -> None:
        """Own RNG for sampling actions / needs (reproducible acting)."""
        self._gen = torch.Generator().manual_seed(int(seed))

    @property
    def recurrent(self) -> bool:
        return self.config.model.arch == "gru"

    @property
    def hidden_dim(self) -> int:
        """Width of the state carried from step to step: the GRU's hidden state, the earlier
        observations of a frame-stacking MLP ((frames - 1) * obs_dim), else 0."""
        if self.recurrent:
            return self.config.model.hidden
        return (self.frames - 1) * self.obs_dim

    def initial_hidden(self, n: int) -> torch.Tensor:
        """The state at an episode's start for n agents: zeros (n, hidden_dim)."""
        return torch.zeros(n, self.hidden_dim)

    # ------------------------------------------------------------------ preprocessing
    def preprocess(self, obs: torch.Tensor, agent_ids: torch.Tensor) -> torch.Tensor:
        """obs (..., obs_dim), agent_ids (...) long -> network input (..., in_dim)."""
        m = self.config.model
        if not (m.agent_id_onehot or m.kind_onehot):
            return obs
        # rows of a per-agent table of the one-hot inputs (F.one_hot checks its input's range
        # on every call: ~10x slower on the trainer's hot path)
        return torch.cat([obs, self._agent_feats.to(obs.dtype)[agent_ids]], -1)

    def stack_frames(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (B, T, n, obs_dim) of whole episodes -> (B, T, n, frames * obs_dim): each step's
        observation and the ``frames - 1`` before it, newest first (zeros before step 0), the
        sequence form of what :meth:`step_tensors` carries in its state."""
        if self.frames == 1:
            return obs
        T = obs.shape[1]
        pad = torch.cat([obs.new_zeros(obs.shape[0], self.frames - 1, *obs.shape[2:]), obs], 1)
        return torch.cat(
            [pad[:, self.frames - 1 - j : self.frames - 1 - j + T] for j in range(self.frames)], -1
        )

    # ------------------------------------------------------------------ acting
    def act(self, obs, avail, agent_ids, h=None, greedy: bool = False):
        """obs float32 (n, obs_dim); avail (n, n_actions) 1 = available; agent_ids int (n,);
        h hidden from :meth:`initial_hidden` / the last call (None = zeros).

        -> actions int64 (n,), needs_w float32 (n, n_needs) on the simplex, new hidden (n, H).
        Raises ValueError on a wrong shape, a non-finite observation, an unknown agent id or a
        row without any available action, and PolicyOutputError (a ValueError) when the
        networks' outputs are unusable (see :func:`check_outputs`).
        """
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        avail_t = torch.as_tensor(np.asarray(avail)).to(torch.float32)
        ids_t = torch.as_tensor(np.asarray(agent_ids, dtype=np.int64))
        if obs_t.dim() == 1:
            obs_t, avail_t, ids_t = obs_t[None], avail_t.reshape(1, -1), ids_t.reshape(1)
        n = obs_t.shape[0]
        if obs_t.shape != (n, self.obs_dim):
            raise ValueError(f"obs shape {tuple(obs_t.shape)}, expected (n, {self.obs_dim})")
        if avail_t.shape != (n, self.n_actions):
            raise ValueError(
                f"avail shape {tuple(avail_t.shape)}, expected ({n}, {self.n_actions})"
            )
        if ids_t.shape != (n,):
            raise ValueError(f"agent_ids shape {tuple(ids_t.shape)}, expected ({n},)")
        if not torch.isfinite(obs_t).all():
            raise ValueError("obs contains NaN or inf")
        if ((ids_t < 0) | (ids_t >= self.n_agents)).any():
            raise ValueError(f"agent id out of range 0..{self.n_agents - 1}: {ids_t.tolist()}")
        if (avail_t.sum(-1) <= 0).any():
            raise ValueError("a row of avail has no available action")
        if h is None:
            h = self.initial_hidden(n)
        elif self.hidden_dim and tuple(h.shape) != (n, self.hidden_dim):
            raise ValueError(f"hidden shape {tuple(h.shape)}, expected ({n}, {self.hidden_dim})")
        a, w, h2 = self.act_torch(obs_t, avail_t, ids_t, h, greedy)
        check_outputs(a, w, avail_t)
        return a.numpy(), w.numpy().astype(np.float32, copy=False), h2

    @torch.no_grad()
    def step_tensors(
        self, obs: torch.Tensor, avail: torch.Tensor, agent_ids: torch.Tensor, h: torch.Tensor
    ):
        """The network step (unchecked, batched; exported to ONNX by ``onnx_export``):
        obs (n, obs_dim), avail (n, A), agent_ids (n,) long, h (n, H)
        -> masked logits (n, A), probs (n, A), needs weights (n, K), new hidden (n, H) (a frame-stacking MLP: the newest frames - 1 observations)."""
        if self.frames > 1:
            obs = torch.cat([obs, h], -1)  # [n, frames * obs_dim]
            h = obs[:, : self.hidden_dim]
        x = self.preprocess(obs, agent_ids).unsqueeze(1)  # [n, 1, in]
        group = self.agent_group[agent_ids]
        logits, h2 = self.policy.rows(x, group, h if self.recurrent else None)
        logits = masked_logits(logits.squeeze(1), avail)  # [n, A]
        if self.needs is None:
            w = self.fixed_needs.expand(x.shape[0], -1).clone()
        else:
            z, _ = self.needs.rows(x.squeeze(1), group)  # [n, K]
            w = torch.softmax(z, -1)
        return logits, torch.softmax(logits, -1), w, (h if h2 is None else h2)

    def step(
        self, obs: np.ndarray, avail: np.ndarray, agent_ids: np.ndarray, h: np.ndarray
    ) -> StepOutputs:
        """The agent backend interface (the ONNX backend has the same): numpy in, numpy
        :class:`StepOutputs` out; selection is :func:`ivrl_ros.learning.selection.select`."""
        with torch.inference_mode():
            out = self.step_tensors(
                torch.from_numpy(np.ascontiguousarray(obs, np.float32)),
                torch.from_numpy(np.asarray(avail, np.float32)),
                torch.from_numpy(np.asarray(agent_ids, np.int64)),
                torch.from_numpy(np.asarray(h, np.float32)),
            )
        logits, probs, w, h2 = (t.numpy() for t in out)
        return StepOutputs(logits, probs, w, h2, self.exploration_rate())

    def exploration_rate(self) -> float | None:
        """epsilon of an epsilon-greedy (value-learner) actor, else None."""
        return float(self.epsilon) if self.config.action_selection == "epsilon_greedy" else None

    @torch.no_grad()
    def act_torch(
        self,
        obs: torch.Tensor,
        avail: torch.Tensor,
        agent_ids: torch.Tensor,
        h: torch.Tensor,
        greedy: bool = False,
    ):
        """Unchecked batched acting on tensors (the trainer's hot path); same maths as act().
        Selection in torch with this actor's generator (the agents' numpy selection draws
        from the same distributions)."""
        logits, probs, mean, h2 = self.step_tensors(obs, avail, agent_ids, h)
        if greedy:
            return logits.argmax(-1), mean, h2
        if self.config.action_selection == "epsilon_greedy":  # value learners: logits are Q
            return epsilon_greedy(logits, avail, float(self.epsilon), self._gen), mean, h2
        if not torch.isfinite(probs).all():  # multinomial would raise an opaque RuntimeError
            raise PolicyOutputError("policy probabilities are not finite (NaN/inf)")
        actions = torch.multinomial(probs, 1, generator=self._gen).squeeze(-1)
        return actions, mean, h2

    def needs_weights(self, x: torch.Tensor, group: torch.Tensor) -> torch.Tensor:
        """Network input (n, in_dim) -> mean needs weights (n, K) on the simplex."""
        if self.needs is None:
            return self.fixed_needs.expand(x.shape[0], -1).clone()
        z, _ = self.needs.rows(x, group)
        return torch.softmax(z, -1)

    # ------------------------------------------------------------------ sequences (learner)
    def sequence_outputs(self, obs: torch.Tensor, live: torch.Tensor | None = None):
        """obs (B, T, n, obs_dim) for whole episodes from their first step
        -> policy logits (B, T, n, A) (unmasked), needs-head outputs (B, T, n, K) | None.

        ``live`` (B, T, n) bool: the rows any loss reads (live robots on real steps); a
        feed-forward policy computes only those (the others are 0: same losses, less work)."""
        if live is not None and not self.recurrent:
            logits = self.packed_rows(self.policy, obs, live)
            z = None if self.needs is None else self.packed_rows(self.needs, obs, live)
            return logits, z
        xr, group = self.sequence_rows(obs)
        logits = self.sequence_logits(obs, rows=(xr, group), live=live)
        z = None
        if self.needs is not None:
            B, T, n, _ = obs.shape
            z, _ = self.needs.rows(xr, group)
            z = z.reshape(B, n, T, -1).permute(0, 2, 1, 3)
        return logits, z

    def sequence_logits(
        self,
        obs: torch.Tensor,
        policy: nn.Module | None = None,
        rows: tuple[torch.Tensor, torch.Tensor] | None = None,
        live: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Policy logits (B, T, n, A) of whole episodes; ``policy`` replaces this actor's policy
        networks (e.g. the value learner's target copy); ``live`` (B, T, n)
        the rows a loss reads (a truncated-BPTT GRU may skip the others: see Trunk.forward)."""
        if live is not None and rows is None and not self.recurrent:
            return self.packed_rows(policy or self.policy, obs, live)
        B, T, n, _ = obs.shape
        xr, group = rows if rows is not None else self.sequence_rows(obs)
        logits, _ = (policy or self.policy).rows(xr, group, live=sequence_live_rows(live))
        return logits.reshape(B, n, T, -1).permute(0, 2, 1, 3)

    def packed_rows(self, net: nn.Module, obs: torch.Tensor, live: torch.Tensor) -> torch.Tensor:
        """A feed-forward network (KindShared) on the ``live`` rows (B, T, n) of obs
        (B, T, n, d) only -> outputs (B, T, n, o), zeros elsewhere."""
        b, t, i = live.nonzero(as_tuple=True)
        if self.frames == 1:
            rows = obs[b, t, i]
        else:  # stack_frames(obs)[b, t, i], for these rows only
            rows = torch.cat(
                [
                    torch.where((t >= j).unsqueeze(-1), obs[b, (t - j).clamp_min(0), i], 0.0)
                    for j in range(self.frames)
                ],
                -1,
            )
        x = self.preprocess(rows, i)  # [M, in]
        out, _ = net.rows(x.unsqueeze(1), self.agent_group[i])  # [M, 1, o]
        full = obs.new_zeros(*obs.shape[:3], out.shape[-1])
        return full.index_put((b, t, i), out[:, 0])

    def sequence_rows(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (B, T, n, d) -> network input rows (B*n, T, in) and their parameter groups."""
        B, T, n, _ = obs.shape
        x = self.preprocess(
            self.stack_frames(obs), torch.arange(n).expand(B, T, n)
        )  # [B, T, n, in]
        xr = x.permute(0, 2, 1, 3).reshape(B * n, T, -1)  # [B*n, T, in]
        return xr, self.agent_group.repeat(B)  # row b*n+i -> agent i

    # ------------------------------------------------------------------ weights
    def arch_signature(self) -> dict[str, Any]:
        """What a weight blob must match: layout and every parameter's shape."""
        return {
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "n_agents": self.n_agents,
            "n_needs": self.n_needs,
            "kind_names": list(self.kind_names),
            "needs": self.config.needs,
            "model": to_dict(self.config.model),
            "shapes": {k: list(v.shape) for k, v in self.state_dict().items()},
        }

    def weights_blob(self, key: bytes | None = None) -> bytes:
        """Header (magic, format, flags, policy version, length, sha256, hmac) + payload, signed
        with ``key`` if given; see checkpoint."""
        return ckpt.encode_blob(
            {"arch": self.arch_signature(), "state": self.state_dict()}, self.version, key
        )

    def load_weights_blob(self, blob: bytes, key: bytes | None = None) -> int:
        """Load weights from a blob; raises checkpoint.WeightBlobError (and changes nothing) on a
        malformed blob, one not signed with ``key`` (if given), one with parameters beyond
        +-checkpoint.MAX_ABS_WEIGHT or one whose architecture does not match this actor.
        Returns the version."""
        version, payload = ckpt.decode_blob(blob, key)
        mine = self.arch_signature()
        theirs = payload["arch"]
        if not isinstance(theirs, dict):
            raise ckpt.WeightBlobError("weight blob 'arch' is not a mapping")
        for key in ("obs_dim", "n_actions", "n_agents", "n_needs", "needs", "kind_names", "model"):
            if theirs.get(key) != mine[key]:
                raise ckpt.WeightBlobError(
                    f"weight blob does not fit this actor: {key} = {theirs.get(key)!r}, actor has {mine[key]!r}"
                )
        state = payload["state"]
        if not isinstance(state, dict) or set(state) != set(mine["shapes"]):
            missing = sorted(set(mine["shapes"]) - set(state or {}))
            extra = sorted(set(state or {}) - set(mine["shapes"]))
            raise ckpt.WeightBlobError(
                f"weight blob parameters differ: missing {missing}, unexpected {extra}"
            )
        for k, shape in mine["shapes"].items():
            v = state[k]
            if not isinstance(v, torch.Tensor) or list(v.shape) != shape:
                raise ckpt.WeightBlobError(
                    f"weight blob parameter {k}: shape {list(getattr(v, 'shape', []))}, actor has {shape}"
                )
            if v.is_floating_point() and not torch.isfinite(v).all():
                raise ckpt.WeightBlobError(f"weight blob parameter {k} has NaN/inf")
            if v.is_floating_point() and v.numel() and float(v.abs().max()) > ckpt.MAX_ABS_WEIGHT:
                raise ckpt.WeightBlobError(
                    f"weight blob parameter {k} has values beyond +-{ckpt.MAX_ABS_WEIGHT:g}"
                )
        self.load_state_dict(state)
        self.version = version
        return version


def epsilon_greedy(
    q: torch.Tensor, avail: torch.Tensor, epsilon: float, gen: torch.Generator | None = None
) -> torch.Tensor:
    """Actions (n,): with probability ``epsilon`` uniform over the available actions, else the
    argmax of the (masked) Q-values q (n, A)."""
    if not torch.isfinite(q).all():
        raise PolicyOutputError("Q-values are not finite (NaN/inf)")
    explore = torch.rand(q.shape[0], generator=gen) < epsilon
    uniform = torch.multinomial(avail.clamp_min(0.0), 1, generator=gen).squeeze(-1)
    return torch.where(explore, uniform, q.argmax(-1))


def sequence_live_rows(live: torch.Tensor | None) -> torch.Tensor | None:
    """live (B, T, n) -> (B*n, T) in the row order of Actor.sequence_rows."""
    return None if live is None else live.permute(0, 2, 1).reshape(-1, live.shape[1])


def behaviour_log_probs(actor: Actor, batch) -> torch.Tensor:
    """log pi(a_i,t | o_i,t) [B, T, n] of a Batch's actions under ``actor`` (whole episodes from
    their first step, so the recurrent state is the one that acted): what V-trace divides by
    when the batch is learned from by a later policy version."""
    T = batch.actions.shape[1]
    live = alive_rows(batch.avail)  # a feed-forward policy: live rows only
    with torch.no_grad():
        logp = masked_log_probs(
            actor.sequence_logits(batch.obs, live=live)[:, :T], batch.avail[:, :T]
        )
        return logp.gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)
