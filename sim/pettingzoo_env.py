"""PettingZoo ParallelEnv over the SMAC-style arena.

- observation_space(agent): Box(-1, 1, (obs_dim,), float32) (the SMAC-style features are
  normalised into [-1, 1]); action_space(agent): Discrete(n_actions).
- infos[agent]["action_mask"]: int8 (n_actions,) availability (standard PettingZoo convention);
  infos[agent]["utilities"]: float32 (n_needs,); every agent's info also carries the team's
  ``battle_won`` and ``state`` (global state, for centralised critics).
- rewards: the team's extrinsic reward, shared by every live agent.
- a robot that dies is terminated and leaves ``agents``; at the time limit all are truncated.
- an action that is unavailable is replaced by ``stop`` (PettingZoo callers often sample
  unmasked); ``strict=True`` raises ``sim.ActionError`` instead.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from sim.actions import ACTION_NOOP, ACTION_STOP
from sim.errors import ActionError


class ArenaParallelEnv(ParallelEnv):
    metadata = {"name": "ivrl_arena_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, env, strict: bool = False, render_mode: str | None = None) -> None:
        self.env = env
        self.strict = strict
        self.render_mode = render_mode
        info = env.get_env_info()
        self.possible_agents = list(info["agent_names"])
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        obs_dim, n_act = info["obs_shape"], info["n_actions"]
        self._obs_space = {a: spaces.Box(-1.0, 1.0, (obs_dim,), np.float32) for a in self.possible_agents}
        self._act_space = {a: spaces.Discrete(n_act) for a in self.possible_agents}
        self.state_space = spaces.Box(-1.0, 1.0, (info["state_shape"],), np.float32)
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_space[agent]

    def state(self) -> np.ndarray:
        return np.clip(self.env.get_state(), -1.0, 1.0)

    def _obs(self) -> dict[str, np.ndarray]:
        o = np.clip(self.env.get_obs(), -1.0, 1.0)
        return {a: o[self._index[a]] for a in self.agents}

    def _infos(self, extra: dict[str, Any] | None = None) -> dict[str, dict[str, Any]]:
        av = self.env.get_avail_actions()
        u = self.env.get_utilities()
        out = {}
        for a in self.agents:
            i = self._index[a]
            d = {"action_mask": av[i].copy(), "utilities": u[i].copy()}
            if extra:
                d.update(extra)
            out[a] = d
        return out

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return self._obs(), self._infos()

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise ActionError("episode is over: call reset() before step()")
        unknown = sorted(set(actions) - set(self.agents))
        if unknown:
            raise ActionError(f"actions for agents not in play: {unknown}")
        av = self.env.get_avail_actions()
        alive = self.env.alive
        a = np.where(alive, ACTION_STOP, ACTION_NOOP).astype(np.int64)
        for name, act in actions.items():
            i = self._index[name]
            act = int(act)
            if not (0 <= act < av.shape[1]) or not av[i, act]:
                if self.strict:
                    raise ActionError(f"{name}: action {act} is not available")
                continue
            a[i] = act
        reward, done, info = self.env.step(a)
        alive = self.env.alive
        timeout = bool(info["episode_limit"])
        live_before = list(self.agents)
        rewards = {ag: float(reward) for ag in live_before}
        terms = {ag: bool((done and not timeout) or not alive[self._index[ag]]) for ag in live_before}
        truncs = {ag: bool(timeout) for ag in live_before}
        obs = {ag: np.clip(self.env.get_obs()[self._index[ag]], -1.0, 1.0) for ag in live_before}
        extra = {"battle_won": info["battle_won"], "enemies_killed": info["enemies_killed"],
                 "state": self.state()}
        infos = self._infos(extra)
        for ag in live_before:
            if ag not in infos:
                infos[ag] = {"action_mask": self.env.get_avail_actions()[self._index[ag]].copy(),
                             "utilities": self.env.get_utilities()[self._index[ag]].copy(), **extra}
        self.agents = [ag for ag in live_before if not (terms[ag] or truncs[ag])]
        return obs, rewards, terms, truncs, infos

    def render(self) -> np.ndarray:
        return self.env.render_frame()

    def close(self) -> None:
        self.env.close()
