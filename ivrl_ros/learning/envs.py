"""Which environment a run trains on: a project scenario, or your own SMAC-style env.

A run's ``scenario`` is either a name in ``sim.SCENARIOS`` or a factory spec
``package.module:function`` (``--env`` on the command line): ``function(seed=..., **env_overrides)``
returns an env with the SMAC-style API (docs/interfaces.md, "Your own environment"). Such an env
is wrapped in :class:`ContractEnv`, which checks its ``get_env_info()`` once and translates its
step infos into the keys the trainer reads, so the learning core needs nothing else from it:

* need utilities are optional: ``env_info`` without ``n_needs`` gets one placeholder need and zero
  utilities; an innate-value algorithm (``needs`` learned / fixed) refuses such an env, and one
  whose ``info["utilities"]`` goes missing mid-run stops with a clear error;
* SMAC's ``dead_enemies`` / ``dead_allies`` count as ``enemies_killed`` / ``allies_dead``;
* an episode that ends at ``episode_limit`` steps without ``info["episode_limit"]`` is a time-limit
  truncation (bootstrapped), not a terminal state, with a warning the first time;
* without ``agent_kinds`` every agent is one kind (parameter sharing across all), with a warning;
* ``step`` receives a list of ``n_agents`` plain Python ints (never numpy integers).
"""

from __future__ import annotations

import importlib
import os
import sys
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

import sim
from sim.config import ConfigError, did_you_mean

REQUIRED_INFO = ("n_agents", "obs_shape", "state_shape", "n_actions", "episode_limit")
NO_NEEDS = "none"
"""the placeholder need of an env without utilities"""


class EnvContractError(ConfigError):
    """An env does not follow the contract the trainer needs (what is missing, and where)."""


def is_factory_spec(scenario: str) -> bool:
    """``package.module:function`` rather than a project scenario name."""
    return ":" in scenario


def load_factory(spec: str) -> Callable[..., Any]:
    """The callable that ``package.module:function`` names (the working directory is on the
    import path, as for ``python -m``, so a module beside you needs no install)."""
    module, _, name = spec.partition(":")
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.append(os.getcwd())
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise ConfigError(f"env factory {spec!r}: {e}") from None
    if not callable(fn):
        raise ConfigError(f"env factory {spec!r} is not callable")
    return fn


def check_scenario(scenario: str) -> None:
    """A project scenario name or an importable factory spec, else ConfigError."""
    if is_factory_spec(scenario):
        load_factory(scenario)
    elif scenario not in sim.SCENARIOS:
        raise ConfigError(
            f"scenario {scenario!r} is not one of {list(sim.SCENARIOS)} "
            f"nor an env factory 'package.module:function'{did_you_mean(scenario, sim.SCENARIOS)}"
        )


def normalise_env_info(info: Mapping[str, Any], where: str) -> dict[str, Any]:
    """A third-party env_info with the keys the learning core reads (see the module docstring)."""
    missing = [k for k in REQUIRED_INFO if k not in info]
    if missing:
        raise EnvContractError(
            f"{where}: get_env_info() lacks {missing} (needs {list(REQUIRED_INFO)})"
        )
    out = dict(info)
    n = int(out["n_agents"])
    out.setdefault("agent_names", [f"agent_{i}" for i in range(n)])
    if "agent_kinds" not in out:
        warnings.warn(
            f"{where}: env_info has no agent_kinds, so every agent is one kind and "
            "parameter sharing spans all agents",
            stacklevel=3,
        )
    has_needs = "n_needs" in out or "need_names" in out
    if has_needs:
        if not ("n_needs" in out and "need_names" in out) or len(out["need_names"]) != int(
            out["n_needs"]
        ):
            raise EnvContractError(
                f"{where}: env_info needs both n_needs and need_names, of equal length"
            )
    else:
        out["n_needs"], out["need_names"] = 1, [NO_NEEDS]
    out["reports_utilities"] = has_needs
    return out


class ContractEnv:
    """A SMAC-style env as the trainer reads it (see the module docstring)."""

    def __init__(self, env: Any, where: str):
        self.env, self.where = env, where
        self.info = normalise_env_info(env.get_env_info(), where)
        self.n_agents, self.n_needs = int(self.info["n_agents"]), int(self.info["n_needs"])
        self.limit = int(self.info["episode_limit"])
        self.t = 0
        self._warned_timeout = False

    def get_env_info(self) -> dict[str, Any]:
        return dict(self.info)

    def reset(self, seed: int | None = None):
        out = self.env.reset() if seed is None else self.env.reset(seed=seed)
        self.t = 0
        if isinstance(out, tuple) and len(out) == 2:
            return out
        return self.env.get_obs(), self.env.get_state()

    def get_obs(self):
        return np.asarray(self.env.get_obs(), np.float32)

    def get_state(self):
        return np.asarray(self.env.get_state(), np.float32)

    def get_avail_actions(self):
        return np.asarray(self.env.get_avail_actions())

    def step(self, actions):
        # plain Python ints, what a third-party env expects (not numpy integers)
        reward, terminated, info = self.env.step([int(a) for a in actions])
        self.t += 1
        info = dict(info or {})
        if "utilities" not in info:
            if self.info["reports_utilities"]:
                raise EnvContractError(
                    f"{self.where}: step {self.t}: env_info declares n_needs but "
                    "info['utilities'] (n_agents, n_needs) is missing"
                )
            info["utilities"] = np.zeros((self.n_agents, self.n_needs), np.float32)
        info.setdefault("enemies_killed", info.get("dead_enemies", 0))
        info.setdefault("allies_dead", info.get("dead_allies", 0))
        info.setdefault("n_enemies", self.info.get("n_enemies", 0))
        info.setdefault("battle_won", False)
        if "episode_limit" not in info:
            info["episode_limit"] = bool(terminated) and self.t >= self.limit
            if info["episode_limit"] and not self._warned_timeout:
                self._warned_timeout = True
                warnings.warn(
                    f"{self.where}: an episode ended at episode_limit ({self.limit}) steps "
                    "without info['episode_limit']: treated as a time-limit truncation "
                    "(bootstrapped), not a terminal state",
                    stacklevel=2,
                )
        return reward, terminated, info

    def close(self):
        close = getattr(self.env, "close", None)
        if close is not None:
            close()


def make_env(scenario: str, seed: int, overrides: Mapping[str, Any] | None = None):
    """The env of a run: ``sim.make_env`` for a project scenario, else the factory's env wrapped
    in :class:`ContractEnv` (and in ``sim.OpenLoopEnv`` with the override ``open_loop: true``,
    which the factory never sees: the open-loop check works on any env)."""
    overrides = dict(overrides or {})
    if not is_factory_spec(scenario):
        return sim.make_env(scenario, seed=int(seed), **overrides)
    open_loop = bool(overrides.pop("open_loop", False))
    env = ContractEnv(load_factory(scenario)(seed=int(seed), **overrides), scenario)
    return sim.OpenLoopEnv(env) if open_loop else env


def require_utilities(env_info: Mapping[str, Any], algo_name: str, needs: str) -> None:
    """Innate-value algorithms learn from need utilities: refuse an env that reports none."""
    if needs != "none" and not env_info.get("reports_utilities", True):
        raise EnvContractError(
            f"algorithm {algo_name!r} (needs: {needs}) learns from need utilities, but env "
            f"{env_info.get('scenario')!r} reports none: its get_env_info() needs n_needs and "
            "need_names and every step's info needs 'utilities' (n_agents, n_needs); "
            "algorithms with needs: none (vdac_mix, qmix, mappo, ...) train without them"
        )
