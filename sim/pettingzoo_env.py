"""PettingZoo ParallelEnv over the SMAC-style arena.

- observation_space(agent): Box(-1, 1, (obs_dim,), float32) (the SMAC-style features are
  normalised into [-1, 1]); action_space(agent): Discrete(n_actions); ``state()`` the global
  state (for centralised critics), Box(-1, 1, (state_dim,)).
- infos[agent]: the same keys after ``reset`` and every ``step``: ``action_mask`` int8
  (n_actions,) (PettingZoo convention), ``utilities`` float32 (n_needs,), and the team's
  ``battle_won`` and ``enemies_killed`` (False / 0 at reset).
- rewards: the team's extrinsic reward, shared by every agent in play.
- Dead robots, two conventions:
  * default (PettingZoo): a robot that dies is terminated and leaves ``agents``;
  * ``keep_dead_agents=True`` (SMAC, and what trainers with fixed agent groups such as TorchRL's
    ``PettingZooWrapper`` need): every robot stays in ``agents`` until the episode ends; a dead
    one sees a zero observation and has only the no-op in its mask, and all agents are
    terminated (or truncated at the time limit) together.
  At the time limit all are truncated.
- Outside ``strict`` mode, an unavailable action is replaced by ``stop`` (callers often sample
  unmasked) and actions for robots that already died are ignored; ``strict=True`` raises
  ``sim.ActionError`` for both. Names that are not robots of this env always raise.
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

    def __init__(
        self,
        env,
        strict: bool = False,
        render_mode: str | None = None,
        keep_dead_agents: bool = False,
    ) -> None:
        self.env = env
        self.strict = strict
        self.keep_dead_agents = keep_dead_agents
        self.render_mode = render_mode
        info = env.get_env_info()
        self.possible_agents = list(info["agent_names"])
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        obs_dim, n_act = info["obs_shape"], info["n_actions"]
        self._obs_space = {
            a: spaces.Box(-1.0, 1.0, (obs_dim,), np.float32) for a in self.possible_agents
        }
        self._act_space = {a: spaces.Discrete(n_act) for a in self.possible_agents}
        self.state_space = spaces.Box(-1.0, 1.0, (info["state_shape"],), np.float32)
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_space[agent]

    def state(self) -> np.ndarray:
        return np.clip(self.env.get_state(), -1.0, 1.0)

    def _obs(self, agents: list[str]) -> dict[str, np.ndarray]:
        o = np.clip(self.env.get_obs(), -1.0, 1.0)
        if self.keep_dead_agents:
            o = np.where(self.env.alive[:, None], o, 0.0).astype(np.float32)
        return {a: o[self._index[a]] for a in agents}

    def _infos(self, agents: list[str], battle_won: bool, enemies_killed: int) -> dict[str, dict]:
        av = self.env.get_avail_actions()
        u = self.env.get_utilities()
        return {
            a: {
                "action_mask": av[self._index[a]].copy(),
                "utilities": u[self._index[a]].copy(),
                "battle_won": bool(battle_won),
                "enemies_killed": int(enemies_killed),
            }
            for a in agents
        }

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return self._obs(self.agents), self._infos(self.agents, False, 0)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise ActionError("episode is over: call reset() before step()")
        unknown = sorted(set(actions) - set(self.possible_agents))
        if unknown:
            raise ActionError(f"actions for agents this env does not have: {unknown}")
        alive = self.env.alive
        gone = sorted(
            a
            for a in actions
            if a not in self.agents or (self.keep_dead_agents and not alive[self._index[a]])
        )
        if gone and self.strict:
            raise ActionError(f"actions for robots no longer in play: {gone}")
        av = self.env.get_avail_actions()
        a = np.where(alive, ACTION_STOP, ACTION_NOOP).astype(np.int64)
        for name, act in actions.items():
            i = self._index[name]
            if not alive[i]:
                continue  # a dead robot's action: ignored
            act = int(act)
            if not (0 <= act < av.shape[1]) or not av[i, act]:
                if self.strict:
                    raise ActionError(f"{name}: action {act} is not available")
                continue
            a[i] = act
        reward, done, info = self.env.step(a)
        alive = self.env.alive
        timeout = bool(info["episode_limit"])
        in_play = list(self.agents)
        rewards = {ag: float(reward) for ag in in_play}
        if self.keep_dead_agents:
            terms = {ag: bool(done and not timeout) for ag in in_play}
        else:
            terms = {
                ag: bool((done and not timeout) or not alive[self._index[ag]]) for ag in in_play
            }
        truncs = {ag: timeout for ag in in_play}
        obs = self._obs(in_play)
        infos = self._infos(in_play, info["battle_won"], info["enemies_killed"])
        self.agents = [ag for ag in in_play if not (terms[ag] or truncs[ag])]
        return obs, rewards, terms, truncs, infos

    def render(self) -> np.ndarray:
        return self.env.render_frame()

    def close(self) -> None:
        self.env.close()
