"""Episode collection from parallel arenas: one ``sim.VecEnv`` stepping all of them as one
(``VecArenas``, the fast path), single envs in this process (``InprocArenas``) or in worker
processes (``SubprocArenas``), all behind one small interface (``reset`` / ``step`` returning
arrays with a leading env axis), and the batched ``EpisodeRunner`` that plays one whole episode
per arena with :meth:`Actor.act_torch` (one forward pass for every live agent of every arena)
and returns a padded :class:`~ivrl_ros.learning.episodes.Batch` plus per-episode statistics.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

import sim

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


@dataclass
class Steps:
    """One step of M arenas (rows in the order of the ``idx`` given to ``step``)."""

    reward: np.ndarray  # [M] extrinsic
    terminated: np.ndarray  # [M] bool: a terminal outcome
    truncated: np.ndarray  # [M] bool: the time limit
    won: np.ndarray  # [M] bool
    enemies_killed: np.ndarray  # [M]
    n_enemies: np.ndarray  # [M]
    allies_dead: np.ndarray  # [M]
    utilities: np.ndarray  # [M, n, K] float32
    obs: np.ndarray  # [M, n, obs_dim] float32
    state: np.ndarray  # [M, S] float32
    avail: np.ndarray  # [M, n, A]

    @classmethod
    def stack(cls, results: Sequence[StepResult]) -> Steps:
        """From one env's ``_step_env`` tuple per arena."""
        r, term, trunc, info, u, o, s, av = zip(*results)
        return cls(
            np.array(r),
            np.array(term),
            np.array(trunc),
            np.array([i["battle_won"] for i in info]),
            np.array([i["enemies_killed"] for i in info]),
            np.array([i["n_enemies"] for i in info]),
            np.array([i["allies_dead"] for i in info]),
            np.stack(u),
            np.stack(o),
            np.stack(s),
            np.stack(av),
        )


def _stack_reset(results) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    o, s, av = zip(*results)
    return np.stack(o), np.stack(s), np.stack(av)


def _info_lite(info: dict[str, Any]) -> dict[str, Any]:
    return {
        "battle_won": bool(info.get("battle_won", False)),
        "enemies_killed": int(info.get("enemies_killed", 0)),
        "n_enemies": int(info.get("n_enemies", 0)),
        "allies_dead": int(info.get("allies_dead", 0)),
        "episode_limit": bool(info.get("episode_limit", False)),
    }


def _step_env(env, actions) -> StepResult:
    reward, terminated, info = env.step(actions)
    util = np.asarray(info["utilities"], dtype=np.float32)
    lite = _info_lite(info)
    truncated = bool(terminated) and lite["episode_limit"]
    return (
        float(reward),
        bool(terminated) and not truncated,
        truncated,
        lite,
        util,
        env.get_obs(),
        env.get_state(),
        env.get_avail_actions(),
    )


def _reset_env(env, seed: int | None):
    obs, state = env.reset() if seed is None else env.reset(seed=int(seed))
    return obs, state, env.get_avail_actions()


class InprocArenas:
    """E arenas stepped one after another in this process."""

    def __init__(self, make_env: Callable[[int], Any], n_envs: int, seed: int):
        self.envs = [make_env(seed + i) for i in range(n_envs)]
        self.n = n_envs

    def reset(self, seeds: Sequence[int] | None = None):
        """Start an episode in every arena (arena e reset with ``seeds[e]`` when given): obs
        [E, n, d], state [E, S], avail [E, n, A]."""
        return _stack_reset(
            [
                _reset_env(env, None if seeds is None else seeds[e])
                for e, env in enumerate(self.envs)
            ]
        )

    def step(self, idx: Sequence[int], actions: np.ndarray) -> Steps:
        """Step arenas ``idx`` with ``actions`` [len(idx), n]."""
        return Steps.stack([_step_env(self.envs[e], actions[k]) for k, e in enumerate(idx)])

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
                conn.send(
                    [_reset_env(env, None if arg is None else arg[j]) for j, env in enumerate(envs)]
                )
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
        self.local = [
            sum(1 for f in range(e) if self.owner[f] == self.owner[e]) for e in range(n_envs)
        ]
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
            mine = (
                None if seeds is None else [seeds[e] for e in range(self.n) if self.owner[e] == w]
            )
            c.send(("reset", mine))
        per = [c.recv() for c in self.conns]
        return _stack_reset([per[self.owner[e]][self.local[e]] for e in range(self.n)])

    def step(self, idx: Sequence[int], actions: np.ndarray) -> Steps:
        jobs: list[list] = [[] for _ in self.conns]
        for k, e in enumerate(idx):
            jobs[self.owner[e]].append((self.local[e], actions[k]))
        for w, c in enumerate(self.conns):
            if jobs[w]:
                c.send(("step", jobs[w]))
        res = {w: iter(self.conns[w].recv()) for w in range(len(self.conns)) if jobs[w]}
        return Steps.stack([next(res[self.owner[e]]) for e in idx])

    def close(self):
        for c in self.conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=5)


class VecArenas:
    """E arenas of one scenario as one ``sim.VecEnv`` (batched rules, no auto-reset): the fast
    path. Arena e is seeded ``seed + e``, like the other backends, and gives the same episodes."""

    def __init__(
        self, scenario: str, n_envs: int, seed: int, overrides: dict[str, Any] | None = None
    ):
        self.venv = sim.VecEnv(scenario, n_envs, seed, autoreset=False, **dict(overrides or {}))
        self.n = n_envs
        self._all = np.arange(n_envs)

    def reset(self, seeds: Sequence[int] | None = None):
        obs, state = self.venv.reset(seeds)
        return obs, state, self.venv.get_avail_actions()

    def step(self, idx: Sequence[int], actions: np.ndarray) -> Steps:
        """Step arenas ``idx`` (exactly the arenas whose episode is not over) with ``actions``."""
        v = self.venv
        idx = np.asarray(idx, dtype=np.int64)
        if not np.array_equal(idx, np.flatnonzero(~v.done)):
            raise ValueError("VecArenas.step: idx must be the arenas whose episode is not over")
        full = np.zeros((self.n, v.n_agents), dtype=np.int64)
        full[idx] = actions
        reward, done, info = v.step(full)
        trunc = info["episode_limit"][idx]
        return Steps(
            reward[idx],
            done[idx] & ~trunc,
            trunc,
            info["battle_won"][idx],
            info["enemies_killed"][idx],
            info["n_enemies"][idx],
            info["allies_dead"][idx],
            info["utilities"][idx],
            v.get_obs()[idx],
            v.get_state()[idx],
            v.get_avail_actions()[idx],
        )

    def close(self):
        self.venv.close()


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
    def run(
        self, greedy: bool = False, seeds: Sequence[int] | None = None
    ) -> tuple[Batch, EpisodeStats]:
        """One episode per arena (arena e reset with ``seeds[e]`` when given, see sim.seeding)."""
        E, n, L = self.arenas.n, self.n, self.limit
        buf = BatchBuffer(E, L, n, self.obs_dim, self.A, self.S, self.K)
        length = np.zeros(E, np.int64)
        won = np.zeros(E, bool)
        kills = np.zeros(E)
        n_en = np.zeros(E)
        lost = np.zeros(E)
        buf.obs[:, 0], buf.state[:, 0], buf.avail[:, 0] = self.arenas.reset(seeds)
        h = self.actor.initial_hidden(E * n)
        ids = torch.arange(n).repeat(E)  # row e*n+i -> agent i
        live = np.arange(E)
        for t in range(L):
            if not len(live):
                break
            everyone = len(live) == E
            rows = (
                slice(None)
                if everyone
                else (torch.as_tensor(live)[:, None] * n + torch.arange(n)).reshape(-1)
            )
            o_t = torch.from_numpy(buf.obs[live, t].reshape(-1, self.obs_dim))
            a_t = torch.from_numpy(buf.avail[live, t].reshape(-1, self.A))
            a, w, h_new = self.actor.act_torch(o_t, a_t, ids[rows], h[rows], greedy=greedy)
            if h.shape[1]:
                if everyone:
                    h = h_new
                else:
                    h[rows] = h_new
            a_np = a.numpy().reshape(len(live), n)
            st = self.arenas.step(live, a_np)
            buf.actions[live, t] = a_np
            buf.needs_w[live, t] = w.numpy().reshape(len(live), n, self.K)
            buf.utilities[live, t] = st.utilities
            buf.extrinsic[live, t] = st.reward
            buf.mask[live, t] = 1.0
            buf.obs[live, t + 1], buf.state[live, t + 1], buf.avail[live, t + 1] = (
                st.obs,
                st.state,
                st.avail,
            )
            end = st.terminated | st.truncated | (t + 1 == L)
            if end.any():
                e = live[end]
                buf.terminated[e, t] = st.terminated[end]
                length[e] = t + 1
                won[e], kills[e], n_en[e], lost[e] = (
                    st.won[end],
                    st.enemies_killed[end],
                    st.n_enemies[end],
                    st.allies_dead[end],
                )
                live = live[~end]
        batch = buf.to_batch(int(length.max()))
        return batch, EpisodeStats.of_batch(batch, won, kills, n_en, lost)
