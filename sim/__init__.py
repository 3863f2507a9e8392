"""pymunk multi-robot arena with a SMAC-style API (numpy + pymunk + yaml only: no ROS, no torch).

See docs/interfaces.md ("sim") for the contract.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sim.actions import (
    ACTION_EAST,
    ACTION_ENGAGE_0,
    ACTION_NOOP,
    ACTION_NORTH,
    ACTION_SOUTH,
    ACTION_STOP,
    ACTION_WEST,
    N_BASIC_ACTIONS,
    move_direction,
)
from sim.config import ConfigError
from sim.errors import ActionError
from sim.open_loop import OpenLoopEnv
from sim.scenarios import REGISTRY, ArenaEnv
from sim.seeding import episode_seed, eval_episode_seed
from sim.snapshot import Snapshot

SCENARIOS: tuple[str, ...] = (
    "homogeneous_long_range",
    "heterogeneous_melee",
    "close_quarters_swarm",
    "cooperative_mission",
    "outnumbered_long_range",
    "procedural_melee",
    "procedural_long_range",
    "procedural_mission",
)
DEFAULT_SCENARIO = "heterogeneous_melee"


def _scenario_class(name: str) -> type[ArenaEnv]:
    if name not in REGISTRY:
        raise ConfigError(f"unknown scenario {name!r}; known: {list(SCENARIOS)}")
    return REGISTRY[name]


def make_env(name: str = DEFAULT_SCENARIO, seed: int = 0, **overrides: Any) -> ArenaEnv:
    """SMAC-style env of scenario ``name``; ``overrides`` deep-merge into its YAML config
    (e.g. ``episode_limit=30``, ``world={'obstacles': []}``); unknown keys raise ConfigError."""
    return _scenario_class(name)(seed=seed, **overrides)


def heuristic_policy(name: str) -> Callable[[ArenaEnv], np.ndarray]:
    """A fresh scripted team policy of scenario ``name``: ``policy(env) -> actions (n_agents,)``
    (a stateful one keeps its own memory, per env and episode)."""
    from sim.heuristics import HEURISTICS

    _scenario_class(name)
    return HEURISTICS[name]()


def VecEnv(name: str = DEFAULT_SCENARIO, n_envs: int = 8, seed: int = 0, **kwargs: Any):
    """E envs of scenario ``name`` stepped as one (``sim.vec_env.VecEnv``; env e is
    ``make_env(name, seed + e)``, trajectory for trajectory)."""
    from sim.vec_env import VecEnv as _VecEnv

    return _VecEnv(name, n_envs, seed, **kwargs)


def parallel_env(
    name: str = DEFAULT_SCENARIO,
    seed: int = 0,
    keep_dead_agents: bool = False,
    strict: bool = False,
    **overrides: Any,
):
    """PettingZoo ParallelEnv over the same arena (``action_mask`` in infos); with
    ``keep_dead_agents`` dead robots stay in play until the episode ends (SMAC convention, what
    TorchRL's PettingZooWrapper needs). See sim.pettingzoo_env."""
    from sim.pettingzoo_env import ArenaParallelEnv

    return ArenaParallelEnv(
        make_env(name, seed, **overrides), strict=strict, keep_dead_agents=keep_dead_agents
    )


__all__ = [
    "SCENARIOS",
    "DEFAULT_SCENARIO",
    "make_env",
    "heuristic_policy",
    "parallel_env",
    "VecEnv",
    "episode_seed",
    "eval_episode_seed",
    "move_direction",
    "ActionError",
    "ConfigError",
    "ACTION_NOOP",
    "ACTION_STOP",
    "ACTION_NORTH",
    "ACTION_SOUTH",
    "ACTION_EAST",
    "ACTION_WEST",
    "ACTION_ENGAGE_0",
    "N_BASIC_ACTIONS",
    "Snapshot",
    "OpenLoopEnv",
]
