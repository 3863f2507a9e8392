"""A SMAC-style environment of your own, in ~50 lines: robots on a ring of cells meet at the dock.

    ivrl_train --env examples.rendezvous_env:make_env --algo vdac_mix --set total_env_steps=20000

n robots start on random cells of a ring; each step each moves one cell left or right or stays.
The episode is won (+10) once every robot stands on cell 0 together, and cut at the time limit.
Two need categories per robot, so the innate-value algorithms can train on it too: ``team`` (the
team reward's share) and ``progress`` (+1 for a step towards the dock, -1 away from it).
"""

import numpy as np


class Rendezvous:
    def __init__(self, seed=0, n_agents=3, cells=8, episode_limit=20):
        self.n, self.cells, self.limit = n_agents, cells, episode_limit
        self.rng = np.random.default_rng(seed)

    def get_env_info(self):
        return {
            "n_agents": self.n,
            "obs_shape": self.cells + 1,
            "state_shape": self.n * self.cells,
            "n_actions": 4,
            "episode_limit": self.limit,
            "n_needs": 2,
            "need_names": ["team", "progress"],
            "agent_kinds": ["ugv"] * self.n,
        }

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.pos, self.t = self.rng.integers(1, self.cells, self.n), 0
        return self.get_obs(), self.get_state()

    def _dist(self):  # cells to the dock, the short way round
        return np.minimum(self.pos, self.cells - self.pos)

    def get_obs(self):
        obs = np.zeros((self.n, self.cells + 1), np.float32)
        obs[np.arange(self.n), self.pos] = 1.0
        obs[:, -1] = np.mean(self._dist() == 0)  # share of the team already docked
        return obs

    def get_state(self):
        return np.eye(self.cells, dtype=np.float32)[self.pos].ravel()

    def get_avail_actions(self):  # 0 no-op (for dead robots: none die here)
        return np.tile(np.array([0, 1, 1, 1], np.int8), (self.n, 1))

    def step(self, actions):
        before = self._dist()
        move = np.array([0, 0, -1, 1])[np.asarray(actions)]
        self.pos, self.t = (self.pos + move) % self.cells, self.t + 1
        won = bool(np.all(self.pos == 0))
        reward = 10.0 if won else 0.0
        progress = np.sign(before - self._dist()).astype(np.float32)
        utilities = np.stack([np.full(self.n, reward / self.n, np.float32), progress], 1)
        timeout = self.t >= self.limit and not won
        return (
            reward,
            won or timeout,
            {"battle_won": won, "episode_limit": timeout, "utilities": utilities},
        )


def make_env(seed=0, **overrides):
    return Rendezvous(seed=seed, **overrides)
