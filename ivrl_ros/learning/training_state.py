"""One training run's state, in one place for both trainers: the fast trainer (``train``) and
``central_trainer`` on ROS build, checkpoint and resume it with this module alone, so a
checkpoint written by either is resumed by the other, and a field added here reaches both.

Checkpoint schema (written atomically by :func:`checkpoint.save_checkpoint`, format 1)::

    policy_version  int          updates that produced these weights (a warm start's included)
    algo            dict         the algorithm config as a flat dict (algo_config.algo_from_dict)
    env_info        dict         sim env_info + 'scenario' (JSON-able)
    needs_preset    list | None  fixed / initial needs weights resolved at training time
    actor           dict         Actor state_dict (policy + needs networks): the learner's weights
    learner         dict | None  learner state_dict (utility value networks + mixer)
    optimizer       dict | None  optimiser state
    train_state     dict         TrainingCounters fields, torch_rng, numpy_rng, then the
                                 trainer's own metadata (train_config, source, best_eval, ...)

An actor spec (:func:`actor_spec`) is the checkpoint's header without tensors: what an agent
needs to build an Actor skeleton before a weight blob arrives.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sim.config import ConfigError

from . import checkpoint as ckpt
from . import envs
from .acting import Actor
from .algo_config import AlgoConfig, algo_from_dict, apply_algo_overrides, load_algo
from .config import to_dict
from .learners import make_learner


def jsonable(value: Any) -> Any:
    """``value`` with tuples, numpy arrays and numpy scalars turned into plain JSON types."""
    if isinstance(value, Mapping):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def env_info_of(scenario: str, env_overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The env_info of ``scenario`` (a project scenario or an env factory spec, see ``envs``; with
    overrides) plus its name, JSON-able."""
    env = envs.make_env(scenario, 0, env_overrides)
    try:
        info = dict(env.get_env_info())
    finally:
        env.close()
    info["scenario"] = scenario
    return jsonable(info)


def algo_config(algo: AlgoConfig | Mapping[str, Any] | str) -> AlgoConfig:
    """An AlgoConfig from itself, its dict, or a name / path in config/algorithms/."""
    if isinstance(algo, AlgoConfig):
        return algo
    if isinstance(algo, str):
        return algo_from_dict(load_algo(algo))
    return algo_from_dict(dict(algo))


def resolve_needs_preset(
    scenario: str | None, name: str | Sequence[float], need_names: Sequence[str]
) -> list[float]:
    """A character preset ordered like the env's ``need_names``: explicit weights (a list, one per
    need), or a name (Coward / Neutral / Reckless ...) from config/needs.yaml via sim.needs,
    which knows the project's scenarios only."""
    if isinstance(name, str):
        import sim.needs  # local: only needed when a preset is used

        if scenario is not None and ":" in scenario:
            raise ValueError(
                f"character {name!r}: named presets exist for the project's scenarios "
                f"only; for env {scenario!r} give the weights, one per need "
                f"{list(need_names)}, e.g. character: {[1.0] * len(need_names)}"
            )
        chars = sim.needs.load_needs(scenario).characters
        match = {k.lower(): k for k in chars}
        if name.lower() not in match:
            raise ValueError(f"unknown character {name!r}; known: {sorted(chars)}")
        w = chars[match[name.lower()]]
        if isinstance(w, Mapping):
            w = [float(w[c]) for c in need_names]
    else:
        w = list(name)
    w = [float(x) for x in w]
    if len(w) != len(need_names):
        raise ValueError(
            f"character {name!r} has {len(w)} weights, env has {len(need_names)} needs"
        )
    s = sum(w)
    if s <= 0 or min(w) < 0:
        raise ValueError(
            f"character {name!r} weights must be non-negative with a positive sum: {w}"
        )
    return [x / s for x in w]


def needs_preset_for(
    algo: AlgoConfig, scenario: str | None, need_names: Sequence[str]
) -> list[float] | None:
    """The preset an Actor of ``algo`` needs: the character's weights (needs='fixed') or the
    initial needs weights (needs='learned' with a ``needs_init`` character); else None."""
    if algo.needs == "fixed":
        return resolve_needs_preset(scenario, algo.character, need_names)
    if algo.needs == "learned" and not (
        isinstance(algo.needs_init, str) and algo.needs_init in ("", "uniform")
    ):
        return resolve_needs_preset(scenario, algo.needs_init, need_names)
    return None


def new_actor(
    scenario: str,
    algo: AlgoConfig | Mapping[str, Any] | str = "ivdac_mix",
    seed: int = 0,
    version: int = 0,
    env_overrides: Mapping[str, Any] | None = None,
) -> Actor:
    """Fresh Actor weights (torch seeded with ``seed``) for ``scenario`` trained with ``algo``."""
    cfg = algo_config(algo)
    env_info = env_info_of(scenario, env_overrides)
    envs.require_utilities(env_info, cfg.name, cfg.needs)
    torch.manual_seed(int(seed))
    actor = Actor(cfg, env_info, needs_preset_for(cfg, scenario, env_info["need_names"]))
    actor.version = int(version)
    return actor


def actor_spec(actor: Actor) -> dict[str, Any]:
    """What an agent needs to build an Actor skeleton before it loads a weight blob."""
    return {
        "algo": to_dict(actor.config),
        "env_info": jsonable(actor.env_info),
        "needs_preset": actor.needs_preset,
        "policy_version": actor.version,
    }


def actor_from_spec(spec: Mapping[str, Any]) -> Actor:
    """The Actor skeleton an :func:`actor_spec` describes (untrained weights, the spec's version)."""
    actor = Actor(spec["algo"], spec["env_info"], spec.get("needs_preset"))
    actor.version = int(spec.get("policy_version", 0))
    return actor


@dataclass
class TrainingCounters:
    """Progress of a training run; checkpointed with the weights and restored on resume."""

    env_steps: int = 0  # env steps the learner has trained on
    episodes: int = 0  # episodes the learner has trained on
    updates: int = 0  # learner updates in this run (policy_version also counts a warm start's)
    best_win: float = 0.0  # best greedy evaluation win rate so far (fast trainer)
    wall_s: float = 0.0  # training wall time up to the checkpoint
    last_eval: dict[str, float] = field(default_factory=dict)  # latest greedy evaluation

    def add_update(self, env_steps: int, episodes: int) -> None:
        """Count one learner update on ``episodes`` episodes of ``env_steps`` steps."""
        self.updates += 1
        self.env_steps += int(env_steps)
        self.episodes += int(episodes)

    @classmethod
    def from_train_state(cls, ts: Mapping[str, Any]) -> TrainingCounters:
        """The counters stored in a checkpoint's ``train_state`` (missing ones start at zero)."""
        out = cls()
        for f in fields(cls):
            if f.name in ts:
                default = getattr(out, f.name)
                setattr(
                    out,
                    f.name,
                    dict(ts[f.name]) if isinstance(default, dict) else type(default)(ts[f.name]),
                )
        return out


class TrainingState:
    """Actor + learner (with its optimiser) + counters of one run; builds, saves and restores.

    ``meta`` holds what a checkpoint's ``train_state`` carried besides counters and RNG states
    (e.g. the fast trainer's ``train_config``, central_trainer's ``source``).
    """

    def __init__(self, actor: Actor, counters: TrainingCounters | None = None):
        self.actor = actor
        self.learner = make_learner(actor, actor.env_info, actor.config)
        self.counters = counters or TrainingCounters()
        self.meta: dict[str, Any] = {}

    @property
    def algo(self) -> AlgoConfig:
        return self.actor.config

    @property
    def env_info(self) -> dict[str, Any]:
        return self.actor.env_info

    @property
    def scenario(self) -> str:
        return str(self.actor.env_info["scenario"])

    @property
    def need_names(self) -> list[str]:
        n = self.actor.n_needs
        return list(self.actor.env_info.get("need_names") or [f"need{k}" for k in range(n)])

    # ------------------------------------------------------------------ building
    @classmethod
    def fresh(
        cls,
        scenario: str,
        algo: AlgoConfig | Mapping[str, Any] | str,
        seed: int = 0,
        env_overrides: Mapping[str, Any] | None = None,
    ) -> TrainingState:
        """New weights for actor and learner, torch seeded with ``seed`` first."""
        return cls(new_actor(scenario, algo, seed, 0, env_overrides))

    @classmethod
    def from_checkpoint(
        cls, path: str | Path, resume: bool = True, algo_overrides: Sequence[str] = ()
    ) -> TrainingState:
        """The run a checkpoint holds, built from its own algo and env_info (see :meth:`restore`).
        A warm start (``resume=False``) may override algorithm fields (``lr=0.001``); a resumed
        run keeps its algorithm."""
        data = ckpt.load_checkpoint(path)
        algo = data["algo"]
        if algo_overrides:
            if resume:
                raise ConfigError(
                    "algorithm overrides apply to fresh weights or a warm start; "
                    "a resumed run keeps the algorithm of its checkpoint"
                )
            algo = apply_algo_overrides(copy.deepcopy(dict(algo)), list(algo_overrides))
        state = cls(Actor(algo, data["env_info"], data.get("needs_preset")))
        state.restore(data, resume=resume)
        return state

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_data(self, **meta: Any) -> dict[str, Any]:
        """The checkpoint dict (schema above); ``meta`` is stored in ``train_state``."""
        learner = self.learner
        return {
            "policy_version": self.actor.version,
            "algo": to_dict(self.algo),
            "env_info": jsonable(self.env_info),
            "needs_preset": self.actor.needs_preset,
            "actor": self.actor.state_dict(),
            "learner": learner.state_dict(),
            "optimizer": learner.optimizer.state_dict(),
            "train_state": {
                **asdict(self.counters),
                "torch_rng": torch.get_rng_state(),
                "numpy_rng": json.dumps(_numpy_rng_state()),
                **self.meta,
                **meta,
            },
        }

    def save(self, path: str | Path, **meta: Any) -> Path:
        """Write the checkpoint atomically to ``path``."""
        return ckpt.save_checkpoint(path, self.checkpoint_data(**meta))

    def restore(self, data: Mapping[str, Any], resume: bool = True) -> None:
        """Load a checkpoint dict into this state.

        Always: actor weights and policy version, learner weights and optimiser state (when the
        checkpoint has them). ``resume=True`` also restores counters, RNG states and ``meta``
        (continue the run); ``resume=False`` is a warm start (counters from zero).
        Raises CheckpointError when the checkpoint does not fit this state's networks."""
        try:
            self.actor.load_state_dict(data["actor"])
            if data.get("learner") is not None:
                self.learner.load_state_dict(data["learner"])
            if data.get("optimizer") is not None:
                self.learner.optimizer.load_state_dict(data["optimizer"])
        except (RuntimeError, ValueError, KeyError) as e:
            raise ckpt.CheckpointError(
                f"checkpoint does not fit the {self.algo.name} networks on "
                f"{self.env_info.get('scenario')}: {e}"
            ) from None
        self.actor.version = int(data.get("policy_version", 0))
        if not resume:
            return
        ts = dict(data.get("train_state") or {})
        self.counters = TrainingCounters.from_train_state(ts)
        self.learner.env_steps = self.counters.env_steps  # the warm-up / anneal clocks go on
        if "torch_rng" in ts:
            torch.set_rng_state(ts["torch_rng"])
        if "numpy_rng" in ts:
            _set_numpy_rng_state(json.loads(ts["numpy_rng"]))
        reserved = {f.name for f in fields(TrainingCounters)} | {"torch_rng", "numpy_rng"}
        self.meta = {k: v for k, v in ts.items() if k not in reserved}


def _numpy_rng_state() -> list[Any]:
    s = np.random.get_state()
    return [s[0], s[1].tolist(), s[2], s[3], s[4]]


def _set_numpy_rng_state(s: list[Any]) -> None:
    np.random.set_state((s[0], np.array(s[1], dtype=np.uint32), s[2], s[3], s[4]))
