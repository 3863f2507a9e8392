"""``VecEnv``: E arenas of one scenario stepped as one (the single env's API plus a leading env
axis).

    venv = sim.VecEnv("heterogeneous_melee", n_envs=64, seed=0)      # env e: make_env(seed + e)
    obs, state = venv.reset()                     # [E, n, obs_dim], [E, state_dim]
    avail = venv.get_avail_actions()              # [E, n, n_actions] int8
    reward, done, info = venv.step(actions)       # actions [E, n]; reward [E], done [E]

Per env, a trajectory is bit-identical to ``sim.make_env(name, seed + e)`` driven with the same
actions and reset the same way (``reset()`` / ``reset(seed=...)``). Combat scenarios run the
batched rules of ``sim.scenarios.combat_batch`` (numpy over all envs, physics per env); the
cooperative mission steps its envs one after another behind the same API (no batched kernels
yet).

Finished episodes: with ``autoreset=True`` (default) an env whose episode ended in a step is
reset in that same step (its rng stream goes on, like ``env.reset()``); ``step``'s ``info``
then holds that episode's last views in ``final_obs`` / ``final_state`` / ``final_avail``
(rows where ``done``), and ``get_obs()`` etc. show the new episodes. With ``autoreset=False`` a
finished env stays finished (its actions are ignored, its reward is 0) until ``reset``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sim.actions import ACTION_NOOP, action_name
from sim.errors import ActionError
from sim.open_loop import open_loop_obs
from sim.scenarios import ArenaEnv, CombatEnv
from sim.scenarios.combat_batch import CombatBatch

INFO_DTYPES = {
    "battle_won": bool,
    "extrinsic_reward": np.float64,
    "enemies_killed": np.int64,
    "n_enemies": np.int64,
    "allies_dead": np.int64,
    "episode_limit": bool,
}
"""the per-env info arrays of ``VecEnv.step`` (the single env's info keys)"""


class _LoopBatch:
    """The batch interface over single envs stepped one after another (scenarios without
    batched kernels)."""

    def __init__(self, envs: list[ArenaEnv]) -> None:
        self.envs = envs
        self.t = np.zeros(len(envs), dtype=np.int64)
        self.n_enemies = np.zeros(len(envs), dtype=np.int64)

    def load(self, rows: np.ndarray) -> None:
        self.t[rows] = 0
        for e in rows.tolist():
            self.n_enemies[e] = self.envs[e]._counters()[1]

    def advance(self, rows: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        out = []
        for k, e in enumerate(rows.tolist()):
            env = self.envs[e]
            reward, _, info = env.step(actions[k])
            out.append(
                (
                    reward,
                    env.done and not info["episode_limit"],
                    info["battle_won"],
                    info["utilities"],
                    info["enemies_killed"],
                    info["allies_dead"],
                )
            )
        self.t[rows] += 1
        r, outcome, won, util, killed, dead = zip(*out)
        return (
            np.array(r),
            np.array(outcome),
            np.array(won),
            np.stack(util),
            np.array(killed),
            np.array(dead),
        )

    def views(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        envs = [self.envs[e] for e in rows.tolist()]
        return (
            np.stack([env.get_obs() for env in envs]),
            np.stack([env.get_state() for env in envs]),
            np.stack([env.get_avail_actions() for env in envs]),
        )

    @property
    def alive(self) -> np.ndarray:
        return np.stack([env._alive for env in self.envs])


class VecEnv:
    """E envs of scenario ``name`` (same ``overrides``), env e seeded ``seeds[e]``
    (default ``seed + e``)."""

    def __init__(
        self,
        name: str,
        n_envs: int = 8,
        seed: int = 0,
        seeds: Sequence[int] | None = None,
        autoreset: bool = True,
        **overrides: Any,
    ) -> None:
        from sim import _scenario_class

        cls = _scenario_class(name)
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        if seeds is None:
            seeds = [seed + e for e in range(n_envs)]
        elif len(seeds) != n_envs:
            raise ValueError(f"seeds has {len(seeds)} entries for {n_envs} envs")
        self.name = name
        self.n_envs = E = int(n_envs)
        self.autoreset = bool(autoreset)
        self.envs = [cls(seed=int(s), **overrides) for s in seeds]
        env = self.envs[0]
        self.n_agents, self.n_actions = env.n_agents, env.n_actions
        self.n_needs, self.episode_limit = env.n_needs, env.episode_limit
        self.agent_names = list(env.agent_names)
        self._inv_units = env._inv_units
        self._env_info = env.get_env_info()
        self._open_loop = env.config.open_loop
        self.batched = issubclass(cls, CombatEnv)
        """True: the batched combat rules; False: the envs are stepped one by one"""
        self._core = CombatBatch(self.envs) if self.batched else _LoopBatch(self.envs)
        self._all = np.arange(E)
        self.done = np.zeros(E, dtype=bool)
        self.episode = np.zeros(E, dtype=np.int64)
        """episodes started per env since construction (the first is 0)"""
        self._utilities = np.zeros((E, self.n_agents, self.n_needs), dtype=np.float32)
        self._core.load(self._all)
        self._obs, self._state, self._avail = self._views(self._all)

    # ------------------------------------------------------------------ API
    def reset(self, seeds: Sequence[int | None] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Start a new episode in every env (env e reseeded with ``seeds[e]`` unless it is None);
        returns obs [E, n, obs_dim], state [E, state_dim]."""
        if seeds is not None and len(seeds) != self.n_envs:
            raise ValueError(f"reset: {len(seeds)} seeds for {self.n_envs} envs")
        for e, env in enumerate(self.envs):
            env.begin_episode(seed=None if seeds is None or seeds[e] is None else int(seeds[e]))
        self.episode = np.array([env.episode for env in self.envs])
        self.done[:] = False
        self._utilities = np.zeros_like(self._utilities)
        self._core.load(self._all)
        self._obs, self._state, self._avail = self._views(self._all)
        return self._obs, self._state

    def step(
        self, actions: np.ndarray | Sequence[Sequence[int]]
    ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """Actions [E, n] (validated like ``ArenaEnv.step``: a bad one raises before any env
        changes) -> reward [E] float64, done [E] bool, info (arrays [E], ``utilities`` [E, n, K];
        ``final_*`` views of the episodes that ended, with ``autoreset``)."""
        E, A = self.n_envs, self.n_agents
        rows = self._all if not self.done.any() else np.flatnonzero(~self.done)
        if len(rows) == 0:
            raise ActionError("every episode is over: call reset() before step()")
        a = self._validate(actions, rows)
        reward_r, outcome_r, won_r, raw_u, killed_r, dead_r = self._core.advance(rows, a[rows])
        t = self._core.t[rows]
        timeout_r = ~outcome_r & (t >= self.episode_limit)
        reward = np.zeros(E)
        reward[rows] = reward_r
        done = np.zeros(E, dtype=bool)
        done[rows] = outcome_r | timeout_r
        info: dict[str, Any] = {k: np.zeros(E, dtype=dt) for k, dt in INFO_DTYPES.items()}
        info["battle_won"][rows] = won_r
        info["extrinsic_reward"][rows] = reward_r
        info["enemies_killed"][rows] = killed_r
        info["n_enemies"][:] = self._core.n_enemies  # (before the auto-resets below)
        info["allies_dead"][rows] = dead_r
        info["episode_limit"][rows] = timeout_r
        util = np.zeros((E, A, self.n_needs), dtype=np.float32)
        util[rows] = (
            np.multiply(raw_u, self._inv_units, dtype=np.float32) if self.batched else raw_u
        )
        self._utilities = util
        info["utilities"] = util
        obs, state, avail = self._views(rows)
        if len(rows) == E:
            self._obs, self._state, self._avail = obs, state, avail
        else:
            self._obs, self._state, self._avail = (
                self._obs.copy(),
                self._state.copy(),
                self._avail.copy(),
            )
            self._obs[rows], self._state[rows], self._avail[rows] = obs, state, avail
        ended = np.flatnonzero(done)
        if self.autoreset and len(ended):
            info["final_obs"], info["final_state"], info["final_avail"] = (
                self._obs,
                self._state,
                self._avail,
            )
            for e in ended.tolist():
                self.envs[e].begin_episode()
                self.episode[e] = self.envs[e].episode
            self._core.load(ended)
            o, s, av = self._views(ended)
            self._obs, self._state, self._avail = (
                self._obs.copy(),
                self._state.copy(),
                self._avail.copy(),
            )
            self._obs[ended], self._state[ended], self._avail[ended] = o, s, av
        else:
            self.done |= done
        return reward, done, info

    def get_obs(self) -> np.ndarray:
        """float32 [E, n, obs_dim]."""
        return self._obs

    def get_state(self) -> np.ndarray:
        """float32 [E, state_dim]."""
        return self._state

    def get_avail_actions(self) -> np.ndarray:
        """int8 [E, n, n_actions]."""
        return self._avail

    def get_utilities(self) -> np.ndarray:
        """float32 [E, n, K]: the need utilities of the last step (zeros after a reset)."""
        return self._utilities

    @property
    def alive(self) -> np.ndarray:
        """bool [E, n]: which team robots are alive (a copy)."""
        return self._core.alive[:, : self.n_agents].copy()

    def get_env_info(self) -> dict[str, Any]:
        """The single env's ``get_env_info()`` plus ``n_envs``."""
        return {**self._env_info, "n_envs": self.n_envs}

    def close(self) -> None:
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------ helpers
    def _views(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """obs, state, avail of ``rows`` (open-loop scenarios: obs replaced, as the single env)."""
        obs, state, avail = self._core.views(rows)
        if self._open_loop:
            obs = open_loop_obs(self.n_agents, self._core.t[rows] / self.episode_limit)
        return obs, state, avail

    def _validate(self, actions, rows: np.ndarray) -> np.ndarray:
        a = np.asarray(actions)
        E, A = self.n_envs, self.n_agents
        if a.shape != (E, A):
            raise ActionError(
                f"expected actions of shape {(E, A)} (one per env and agent), got {a.shape}"
            )
        if a.dtype.kind not in "iu":
            if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
                a = a.astype(np.int64)
            else:
                raise ActionError(f"actions must be integers, got dtype {a.dtype}")
        a = a.astype(np.int64, copy=False)
        if len(rows) < E:  # a finished env's actions are ignored: make them valid
            a = a.copy()
            a[self.done] = ACTION_NOOP
        n = self.n_actions
        bad = (a < 0) | (a >= n)
        if not bad.any():
            ok = np.take_along_axis(self._avail, a[..., None], axis=2)[..., 0].astype(bool)
            bad = ~ok
            bad[self.done] = False
        if bad.any():
            e, i = (int(v) for v in np.argwhere(bad)[0])
            x = int(a[e, i])
            name = self.agent_names[i]
            if x < 0 or x >= n:
                raise ActionError(
                    f"env {e}, agent {i} ({name}): unknown action id {x} (valid 0..{n - 1})"
                )
            alive = bool(self._avail[e, i, 0] == 0)
            if not alive:
                why = "the robot is dead: only no-op (0) is available"
            elif x == ACTION_NOOP:
                why = "no-op is only for dead robots"
            else:
                why = "it is masked out by get_avail_actions()"
            raise ActionError(
                f"env {e}, agent {i} ({name}): action {x} ({action_name(x)}) is not "
                f"available: {why}"
            )
        return a
