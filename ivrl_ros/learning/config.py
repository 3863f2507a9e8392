"""Typed configuration of a training run (:class:`TrainConfig`, ``config/train.yaml``).

Loaded from YAML with ``sim.config.from_dict`` (unknown keys are errors). A run names its
algorithm, a file in ``config/algorithms/`` whose learner family is a dataclass of
:mod:`ivrl_ros.learning.algo_config`, and may override single algorithm fields.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import sim
from sim.config import ConfigError, apply_overrides, from_dict, load_yaml
from sim.paths import CONFIG_DIR

from .algo_config import (
    AlgoConfig,
    IVDACConfig,
    VDACConfig,
    algorithm_list,
    describe,
    load_algo,
    merge_algo,
)

REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass
class TrainConfig:
    """One training run on the fast (in-process, vectorised) path."""

    algorithm: str = "ivdac_mix"
    """algorithm file config/algorithms/<algorithm>.yaml"""
    algo: AlgoConfig = field(default_factory=IVDACConfig)
    """the algorithm: its learner family's config (from a mapping: algo_config.algo_from_dict),
    filled from the algorithm file; train.yaml 'algo:' keys override it"""
    scenario: str = "homogeneous_long_range"
    """sim scenario, or your own SMAC-style env as 'package.module:function' (see learning.envs;
    ``--env`` on the command line)"""
    seed: int = 0
    """seed of torch, numpy and the arenas"""
    env_overrides: dict[str, Any] = field(default_factory=dict)
    """keyword overrides passed to sim.make_env"""
    batch_episodes: int = 8
    """episodes collected per batch (one parallel arena per episode)"""
    minibatch_episodes: int = 0
    """episodes per gradient step: 0 = the whole batch (one update per batch); k > 0 splits each
    batch into batch_episodes / k updates of k episodes (in collection order), so many arenas
    collect at once while the updates per env step stay those of batches of k"""
    minibatch_vtrace: bool = False
    """minibatch_episodes: record the collecting policy's log-probabilities so that V-trace
    corrects the later updates of a batch, whose episodes an older version acted (IVDAC / VDAC
    learners with off_policy vtrace); False: every split is learned from as if on-policy"""
    vec_mode: Literal["inproc", "subproc", "batched"] = "inproc"
    """arenas stepped one by one in this process, in worker processes, or as one sim.VecEnv
    (batched rules; the same episodes as inproc, faster)"""
    n_workers: int = 2
    """worker processes for vec_mode='subproc'"""
    total_env_steps: int = 500_000
    """stop after this many environment (team) steps"""
    eval_every: int = 25_000
    """greedy evaluation every this many env steps"""
    eval_episodes: int = 32
    """episodes per greedy evaluation"""
    eval_envs: int | None = None
    """arenas of the greedy evaluations. None: arenas of their own, min(eval_episodes,
    batch_episodes) of them (32 with Ray), so that how often a run is evaluated does not change
    its training; k > 0: k arenas of their own; 0: reuse the training arenas (fewer env copies,
    for a heavy env of your own; an evaluation then changes the training after it, since a
    pymunk arena carries contact state from one episode to the next; the runs made from 45e83cf
    to efd5de5, 2026-12-15 to 2026-12-17)"""
    checkpoint_every: int = 50_000
    """atomic checkpoint every this many env steps (and at the end)"""
    log_every: int = 5_000
    """training-metric CSV row every this many env steps"""
    runs_dir: str = "runs"
    """parent folder of run folders"""
    run_name: str | None = None
    """run folder name (default: <algo>_<scenario>_s<seed>)"""
    torch_threads: int = 1
    """torch intra-op threads (1 on the shared 2-core machine)"""
    tensorboard: bool = True
    """also write TensorBoard events (if the tensorboard package is installed)"""
    progress: bool = True
    """print a progress line"""
    stop_win_rate: float | None = None
    """stop early once a greedy evaluation reaches this win rate (None: run the full budget)"""
    ray_address: str | None = None
    """collect episodes with rollout workers on this Ray cluster ('auto' or host:port; None: in
    this process); see learning.ray_rollouts"""
    ray_workers: int = 2
    """rollout workers on Ray (each holds batch_episodes arenas, or its share of them with
    ray_sync, and asks for one CPU)"""
    ray_sync: bool = False
    """Ray rollouts: split each batch across the workers, all acting with the newest weights, and
    update on the joined batch (on-policy, the single-process algorithm; workers wait for the
    update), instead of workers that never wait and act a version or two behind (V-trace)"""
    max_policy_lag: int = 4
    """Ray rollouts: batches acted by policies more than this many versions old are dropped
    (younger ones are corrected by V-trace)"""
    max_wall_minutes: float | None = None
    """stop (evaluated and checkpointed) once the run has trained this long, wall clock
    (a resumed run counts its earlier time; None: no limit)"""

    def __post_init__(self):
        positive = (
            "total_env_steps",
            "eval_every",
            "eval_episodes",
            "checkpoint_every",
            "log_every",
            "batch_episodes",
            "n_workers",
            "torch_threads",
        )
        for name in positive:
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}: must be >= 1, got {getattr(self, name)}")
        if self.max_wall_minutes is not None and self.max_wall_minutes <= 0:
            raise ConfigError(f"max_wall_minutes: must be > 0 or null, got {self.max_wall_minutes}")
        if self.stop_win_rate is not None and not 0.0 <= self.stop_win_rate <= 1.0:
            raise ConfigError(f"stop_win_rate: must be in [0, 1] or null, got {self.stop_win_rate}")
        if not self.runs_dir or (self.run_name is not None and not self.run_name.strip("./")):
            raise ConfigError("runs_dir and run_name: must name a folder")
        if self.ray_workers < 1 or self.max_policy_lag < 0:
            raise ConfigError("ray_workers must be >= 1 and max_policy_lag >= 0")
        if self.ray_sync and self.ray_workers > self.batch_episodes:
            raise ConfigError(
                f"ray_sync splits each batch across the workers: ray_workers "
                f"({self.ray_workers}) must be <= batch_episodes ({self.batch_episodes})"
            )
        if self.ray_address and not isinstance(self.algo, VDACConfig):
            raise ConfigError(
                f"Ray rollouts act with policies a few versions old; learner "
                f"{self.algo.learner!r} does not correct for that (V-trace is in "
                "the IVDAC / VDAC learner): train it in one process"
            )
        if self.eval_envs is not None and self.eval_envs < 0:
            raise ConfigError(f"eval_envs: must be None or >= 0, got {self.eval_envs}")
        k, n = self.minibatch_episodes, self.batch_episodes
        if k < 0 or (k and n % k):
            raise ConfigError(
                f"minibatch_episodes: must be 0 or divide batch_episodes ({n}), got {k}"
            )


def build_train_config(
    path: str | Path | None = None,
    algorithm: str | None = None,
    scenario: str | None = None,
    seed: int | None = None,
    overrides: list[str] | None = None,
) -> TrainConfig:
    """train.yaml + its algorithm file + CLI flags + ``--set key=value`` overrides -> TrainConfig.

    Precedence (low -> high): dataclass defaults, algorithm file, train.yaml ``algo:`` block,
    CLI flags, ``--set`` overrides.
    """
    data: dict[str, Any] = load_yaml(path) if path is not None else {}
    data = copy.deepcopy(data)
    if algorithm is not None:
        data["algorithm"] = algorithm
    if scenario is not None:
        data["scenario"] = scenario
    if seed is not None:
        data["seed"] = seed
    overrides = list(overrides or [])
    # an --set algorithm=... must pick the file before the algo block is merged
    for o in overrides:
        if o.startswith("algorithm="):
            apply_overrides(data, [o])
    algo_name = data.get("algorithm", TrainConfig.algorithm)
    data["algo"] = merge_algo(load_algo(algo_name), data.get("algo") or {})
    apply_overrides(data, [o for o in overrides if not o.startswith("algorithm=")])
    return from_dict(TrainConfig, data)


def list_choices() -> str:
    """What ``ivrl_train --list`` prints: the supported algorithms and the scenarios, one line
    each with its description (the opening comment of its config file)."""
    width = max(len(n) for n in [*sim.SCENARIOS, *(a for a, _ in algorithm_list())])
    lines = ["algorithms (--algo, config/algorithms/):"]
    lines += [f"  {name:<{width}}  {text}" for name, text in algorithm_list()]
    lines.append("scenarios (--scenario, config/scenarios/):")
    for name in sim.SCENARIOS:
        path = CONFIG_DIR / "scenarios" / f"{name}.yaml"
        lines.append(f"  {name:<{width}}  {describe(path) if path.exists() else ''}".rstrip())
    return "\n".join(lines)


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)
