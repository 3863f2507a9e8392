"""Episode collection from parallel arenas: in this process (``InprocArenas``) or in worker
processes (``SubprocArenas``), both behind one small interface, and the batched ``EpisodeRunner``
that plays one whole episode per arena with :meth:`Actor.act_torch` and returns a padded
:class:`~ivrl_ros.learning.learner.Batch` plus per-episode statistics.
"""
from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import torch

from .acting import Actor
from .learner import Batch

StepResult = tuple  # (reward, terminated, truncated, info_lite, utilities, obs, state, avail)


def _info_lite(info: dict[str, Any]) -> dict[str, Any]:
    return {"battle_won": bool(info.get("battle_won", False)),
            "enemies_killed": int(info.get("enemies_killed", 0)),
            "n_enemies": int(info.get("n_enemies", 0)),
            "allies_dead": int(info.get("allies_dead", 0)),
            "episode_limit": bool(info.get("episode_limit", False))}


def _step_env(env, actions) -> StepResult:
    reward, terminated, info = env.step(actions)
    util = np.asarray(info["utilities"], dtype=np.float32)
    lite = _info_lite(info)
    truncated = bool(terminated) and lite["episode_limit"]
    return (float(reward), bool(terminated) and not truncated, truncated, lite, util,
            env.get_obs(), env.get_state(), env.get_avail_actions())


class InprocArenas:
    """E arenas stepped one after another in this process."""

    def __init__(self, make_env: Callable[[int], Any], n_envs: int, seed: int):
        self.envs = [make_env(seed + i) for i in range(n_envs)]
        self.n = n_envs

    def reset(self):
        out = []
        for env in self.envs:
            obs, state = env.reset()
            out.append((obs, state, env.get_avail_actions()))
        return out

    def step(self, idx: Sequence[int], actions: np.ndarray) -> list[StepResult]:
        return [_step_env(self.envs[e], actions[k]) for k, e in enumerate(idx)]

    def close(self):
        for env in self.envs:
            env.close()


def _worker(conn, make_env, seeds):
    torch.set_num_threads(1)
    envs = [make_env(s) for s in seeds]
    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == "reset":
                res = []
                for env in envs:
                    obs, state = env.reset()
                    res.append((obs, state, env.get_avail_actions()))
                conn.send(res)
            elif cmd == "step":
                conn.send([_step_env(envs[j], a) for j, a in arg])
            elif cmd == "close":
                break
    finally:
        for env in envs:
            env.close()
        conn.close()


class SubprocArenas:
    """E arenas split over W worker processes (pipes; steps of one call run in parallel)."""

    def __init__(self, make_env: Callable[[int], Any], n_envs: int, seed: int, n_workers: int):
        ctx = mp.get_context("fork")
        n_workers = max(1, min(n_workers, n_envs))
        self.n = n_envs
        self.owner = [e % n_workers for e in range(n_envs)]
        self.local = [sum(1 for f in range(e) if self.owner[f] == self.owner[e]) for e in range(n_envs)]
        self.conns, self.procs = [], []
        for w in range(n_workers):
            seeds = [seed + e for e in range(n_envs) if self.owner[e] == w]
            a, b = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(b, make_env, seeds), daemon=True)
            p.start()
            self.conns.append(a)
            self.procs.append(p)

    def reset(self):
        for c in self.conns:
            c.send(("reset", None))
        per = [c.recv() for c in self.conns]
        return [per[self.owner[e]][self.local[e]] for e in range(self.n)]

    def step(self, idx: Sequence[int], actions: np.ndarray) -> list[StepResult]:
        jobs: list[list] = [[] for _ in self.conns]
        for k, e in enumerate(idx):
            jobs[self.owner[e]].append((self.local[e], actions[k]))
        for w, c in enumerate(self.conns):
            if jobs[w]:
                c.send(("step", jobs[w]))
        res = {w: iter(self.conns[w].recv()) for w in range(len(self.conns)) if jobs[w]}
        return [next(res[self.owner[e]]) for e in idx]

    def close(self):
        for c in self.conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=5)


@dataclass
class EpisodeStats:
    """Per-episode extrinsic metrics (evaluation always uses these) and needs diagnostics."""

    won: np.ndarray             # [E] bool
    enemies_killed: np.ndarray  # [E]
    n_enemies: np.ndarray       # [E]
    ext_return: np.ndarray      # [E] extrinsic episode return
    innate_return: np.ndarray   # [E] sum_t sum_i w . u (unscaled)
    length: np.ndarray          # [E]
    needs_mean: np.ndarray      # [K] mean needs weight per category over alive agent-steps

    def summary(self, n_agents: int, need_names: Sequence[str], prefix: str = "") -> dict[str, float]:
        out = {
            f"{prefix}win_rate": float(self.won.mean()),
            f"{prefix}kills_per_unit": float(self.enemies_killed.mean() / n_agents),
            f"{prefix}kill_frac": float((self.enemies_killed / np.maximum(self.n_enemies, 1)).mean()),
            f"{prefix}ext_return": float(self.ext_return.mean()),
            f"{prefix}innate_return": float(self.innate_return.mean()),
            f"{prefix}ep_len": float(self.length.mean()),
        }
        for k, name in enumerate(need_names):
            out[f"{prefix}w_{name}"] = float(self.needs_mean[k])
        return out


class EpisodeRunner:
    """Plays one episode in each arena with the actor batched over all live arenas."""

    def __init__(self, arenas, actor: Actor, env_info: dict[str, Any]):
        self.arenas, self.actor = arenas, actor
        self.n = int(env_info["n_agents"])
        self.A = int(env_info["n_actions"])
        self.K = int(env_info["n_needs"])
        self.obs_dim = int(env_info["obs_shape"])
        self.S = int(env_info["state_shape"])
        self.limit = int(env_info["episode_limit"])

    @torch.no_grad()
    def run(self, greedy: bool = False) -> tuple[Batch, EpisodeStats]:
        E, n, L = self.arenas.n, self.n, self.limit
        obs = np.zeros((E, L + 1, n, self.obs_dim), np.float32)
        state = np.zeros((E, L + 1, self.S), np.float32)
        avail = np.zeros((E, L + 1, n, self.A), np.float32)
        actions = np.zeros((E, L, n), np.int64)
        needs_w = np.zeros((E, L, n, self.K), np.float32)
        util = np.zeros((E, L, n, self.K), np.float32)
        ext = np.zeros((E, L), np.float32)
        term = np.zeros((E, L), np.float32)
        mask = np.zeros((E, L), np.float32)
        length = np.zeros(E, np.int64)
        won = np.zeros(E, bool)
        kills = np.zeros(E)
        n_en = np.zeros(E)
        for e, (o, s, av) in enumerate(self.arenas.reset()):
            obs[e, 0], state[e, 0], avail[e, 0] = o, s, av
        h = self.actor.initial_hidden(E * n)
        ids = torch.arange(n).repeat(E)                                     # row e*n+i -> agent i
        live = list(range(E))
        for t in range(L):
            if not live:
                break
            rows = (torch.as_tensor(live)[:, None] * n + torch.arange(n)).reshape(-1)
            o_t = torch.from_numpy(obs[live, t].reshape(-1, self.obs_dim))
            a_t = torch.from_numpy(avail[live, t].reshape(-1, self.A))
            a, w, h_new = self.actor.act_torch(o_t, a_t, ids[rows], h[rows], greedy=greedy)
            if h.shape[1]:
                h[rows] = h_new
            a_np = a.numpy().reshape(len(live), n)
            w_np = w.numpy().reshape(len(live), n, self.K)
            results = self.arenas.step(live, a_np)
            still = []
            for k, e in enumerate(live):
                r, terminal, truncated, info, u, o2, s2, av2 = results[k]
                actions[e, t], needs_w[e, t], util[e, t], ext[e, t] = a_np[k], w_np[k], u, r
                mask[e, t] = 1.0
                obs[e, t + 1], state[e, t + 1], avail[e, t + 1] = o2, s2, av2
                if terminal or truncated or t + 1 == L:
                    term[e, t] = 1.0 if terminal else 0.0
                    length[e] = t + 1
                    won[e], kills[e], n_en[e] = info["battle_won"], info["enemies_killed"], info["n_enemies"]
                else:
                    still.append(e)
            live = still
        T = int(length.max())
        batch = Batch(
            obs=torch.from_numpy(obs[:, :T + 1]), state=torch.from_numpy(state[:, :T + 1]),
            avail=torch.from_numpy(avail[:, :T + 1]), actions=torch.from_numpy(actions[:, :T]),
            needs_w=torch.from_numpy(needs_w[:, :T]), utilities=torch.from_numpy(util[:, :T]),
            extrinsic=torch.from_numpy(ext[:, :T]), terminated=torch.from_numpy(term[:, :T]),
            mask=torch.from_numpy(mask[:, :T]))
        # needs weights averaged over alive agent-steps (a dead robot only has the no-op)
        alive = (avail[:, :T, :, 1:].sum(-1) > 0) * mask[:, :T, None]            # [E, T, n]
        wsum = (needs_w[:, :T] * alive[..., None]).sum((0, 1, 2))
        stats = EpisodeStats(
            won=won, enemies_killed=kills, n_enemies=n_en, ext_return=ext[:, :T].sum(1),
            innate_return=((needs_w[:, :T] * util[:, :T]).sum((2, 3)) * mask[:, :T]).sum(1),
            length=length, needs_mean=wsum / max(alive.sum(), 1.0))
        return batch, stats
