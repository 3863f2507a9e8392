"""Episode collection from parallel arenas: in this process (``InprocArenas``) or in worker
processes (``SubprocArenas``), both behind one small interface, and the batched ``EpisodeRunner``
that plays one whole episode per arena with :meth:`Actor.act_torch` and returns a padded
:class:`~ivrl_ros.learning.episodes.Batch` plus per-episode statistics.
"""
from __future__ import annotations

import multiprocessing as mp
from typing import Any, Callable, Sequence

import numpy as np
import torch

from . import envs
from .acting import Actor
from .episodes import Batch, BatchBuffer, EpisodeStats

class EnvFactory:
    """Picklable ``seed -> env`` of one scenario (a project scenario or an env factory spec, see
    ``envs``) with config overrides (for worker processes)."""

    def __init__(self, scenario: str, overrides: dict[str, Any] | None = None):
        self.scenario, self.overrides = scenario, dict(overrides or {})

    def __call__(self, seed: int):
        return envs.make_env(self.scenario, seed, self.overrides)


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


def _reset_env(env, seed: int | None):
    obs, state = env.reset() if seed is None else env.reset(seed=int(seed))
    return obs, state, env.get_avail_actions()


class InprocArenas:
    """E arenas stepped one after another in this process."""

    def __init__(self, make_env: Callable[[int], Any], n_envs: int, seed: int):
        self.envs = [make_env(seed + i) for i in range(n_envs)]
        self.n = n_envs

    def reset(self, seeds: Sequence[int] | None = None):
        """Start an episode in every arena (arena e reset with ``seeds[e]`` when given)."""
        return [_reset_env(env, None if seeds is None else seeds[e])
                for e, env in enumerate(self.envs)]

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
                conn.send([_reset_env(env, None if arg is None else arg[j])
                           for j, env in enumerate(envs)])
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

    def reset(self, seeds: Sequence[int] | None = None):
        """Start an episode in every arena (arena e reset with ``seeds[e]`` when given)."""
        for w, c in enumerate(self.conns):
            mine = None if seeds is None else [seeds[e] for e in range(self.n) if self.owner[e] == w]
            c.send(("reset", mine))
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
    def run(self, greedy: bool = False,
            seeds: Sequence[int] | None = None) -> tuple[Batch, EpisodeStats]:
        """One episode per arena (arena e reset with ``seeds[e]`` when given, see sim.seeding)."""
        E, n, L = self.arenas.n, self.n, self.limit
        buf = BatchBuffer(E, L, n, self.obs_dim, self.A, self.S, self.K)
        obs, state, avail = buf.obs, buf.state, buf.avail
        length = np.zeros(E, np.int64)
        won = np.zeros(E, bool)
        kills = np.zeros(E)
        n_en = np.zeros(E)
        lost = np.zeros(E)
        for e, (o, s, av) in enumerate(self.arenas.reset(seeds)):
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
                buf.actions[e, t], buf.needs_w[e, t], buf.utilities[e, t] = a_np[k], w_np[k], u
                buf.extrinsic[e, t], buf.mask[e, t] = r, 1.0
                obs[e, t + 1], state[e, t + 1], avail[e, t + 1] = o2, s2, av2
                if terminal or truncated or t + 1 == L:
                    buf.terminated[e, t] = 1.0 if terminal else 0.0
                    length[e] = t + 1
                    won[e], kills[e], n_en[e] = info["battle_won"], info["enemies_killed"], info["n_enemies"]
                    lost[e] = info["allies_dead"]
                else:
                    still.append(e)
            live = still
        batch = buf.to_batch(int(length.max()))
        return batch, EpisodeStats.of_batch(batch, won, kills, n_en, lost)
