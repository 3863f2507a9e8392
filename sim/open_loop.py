"""The open-loop check (SMACv2, Ellis et al. 2022): a policy that sees only its agent id and the
time step. If it wins a scenario, the scenario does not need observation.

A project scenario takes ``open_loop=True`` (``sim.make_env(name, open_loop=True)``, or
``env_overrides: {open_loop: true}`` in a training config); any other SMAC-style env can be
wrapped in :class:`OpenLoopEnv`. Either way every agent's observation is
``[one-hot agent id (n_agents), t / episode_limit]``, for the dead too (a zeroed row would tell
the policy who is alive); actions, avail, state, rewards and utilities are unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def open_loop_obs(n_agents: int, t_frac: np.ndarray | float) -> np.ndarray:
    """float32 [..., n_agents, n_agents + 1]: one-hot agent id and ``t_frac`` (t / episode_limit;
    a scalar, or an array [M] for M envs)."""
    t = np.asarray(t_frac, dtype=np.float64).astype(np.float32)
    out = np.zeros(t.shape + (n_agents, n_agents + 1), dtype=np.float32)
    out[..., :n_agents] = np.eye(n_agents, dtype=np.float32)
    out[..., n_agents] = t[..., None]
    return out


class OpenLoopEnv:
    """Any SMAC-style env (``reset``, ``step``, ``get_obs``, ``get_env_info``, ...) with open-loop
    observations; every other attribute is the wrapped env's."""

    def __init__(self, env: Any) -> None:
        self.env = env
        info = env.get_env_info()
        self._n = int(info["n_agents"])
        self._limit = int(info["episode_limit"])
        self._t = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def reset(self, *args: Any, **kwargs: Any) -> Any:
        out = self.env.reset(*args, **kwargs)
        self._t = 0
        if isinstance(out, tuple) and len(out) == 2:
            return self.get_obs(), out[1]
        return out

    def step(self, actions: Any) -> Any:
        out = self.env.step(actions)
        self._t += 1
        return out

    def get_obs(self) -> np.ndarray:
        return open_loop_obs(self._n, self._t / self._limit)

    def get_obs_agent(self, i: int) -> np.ndarray:
        return self.get_obs()[int(i)]

    def get_obs_size(self) -> int:
        return self._n + 1

    def get_env_info(self) -> dict[str, Any]:
        return {**self.env.get_env_info(), "obs_shape": self._n + 1}
