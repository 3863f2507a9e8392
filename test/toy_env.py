"""A tiny SMAC-API environment for the learning-core tests (no pymunk): the learner and runner
can be exercised without the arena. A test helper, imported as ``from toy_env import ...``
(pytest puts ``test/`` on the path).

``ToyNeedsEnv``: n agents, a two-state world. Each step every agent sees the state (one-hot plus
a bias feature) and picks an action; the utilities have two categories, and in state ``s`` only
category ``pay[s]`` pays (+1 when the agent picks action ``good[s]``). Episodes last
``episode_limit`` steps (time-limit truncation) unless ``terminal_at`` ends them earlier.
"""

from __future__ import annotations

import numpy as np


class ToyNeedsEnv:
    """Two states, two need categories; each state pays one category for one action."""

    def __init__(
        self,
        n_agents: int = 2,
        episode_limit: int = 8,
        seed: int = 0,
        pay=(0, 0),
        good=(2, 3),
        terminal_at: int | None = None,
        n_actions: int = 4,
        extrinsic_sign=(1.0, 1.0),
    ):
        self.n_agents, self.episode_limit, self.n_actions = n_agents, episode_limit, n_actions
        self.n_needs = 2
        self.pay, self.good, self.terminal_at = tuple(pay), tuple(good), terminal_at
        # the team reward counts each category's utility with this sign (default: both alike)
        self.extrinsic_sign = np.asarray(extrinsic_sign, np.float32)
        self.rng = np.random.default_rng(seed)
        self.t, self.s = 0, 0
        self._u = np.zeros((n_agents, 2), np.float32)
        self.alive = np.ones(n_agents, bool)

    def get_env_info(self):
        return {
            "state_shape": 3,
            "obs_shape": 3,
            "n_actions": self.n_actions,
            "n_agents": self.n_agents,
            "episode_limit": self.episode_limit,
            "n_needs": 2,
            "need_names": ["a", "b"],
            "agent_names": [f"ugv_{i}" for i in range(self.n_agents)],
            "agent_kinds": ["ugv"] * self.n_agents,
            "kind_names": ["ugv"],
        }

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.t, self.s = 0, int(self.rng.integers(2))
        return self.get_obs(), self.get_state()

    def get_obs(self):
        o = np.zeros((self.n_agents, 3), np.float32)
        o[:, self.s] = 1.0
        o[:, 2] = 1.0
        return o

    def get_state(self):
        return self.get_obs()[0].copy()

    def get_avail_actions(self):
        av = np.ones((self.n_agents, self.n_actions), np.int8)
        av[:, 0] = 0
        return av

    def get_utilities(self):
        return self._u.copy()

    def step(self, actions):
        actions = np.asarray(actions)
        u = np.zeros((self.n_agents, 2), np.float32)
        u[actions == self.good[self.s], self.pay[self.s]] = 1.0
        self._u = u
        reward = float((u * self.extrinsic_sign).sum() / self.n_agents)
        self.t += 1
        self.s = int(self.rng.integers(2))
        ended_terminal = self.terminal_at is not None and self.t >= self.terminal_at
        limit = self.t >= self.episode_limit
        info = {
            "battle_won": bool(ended_terminal),
            "utilities": u,
            "extrinsic_reward": reward,
            "enemies_killed": 0,
            "n_enemies": 1,
            "allies_dead": 0,
            "episode_limit": bool(limit and not ended_terminal),
        }
        return reward, bool(ended_terminal or limit), info

    def close(self):
        pass
