"""Greedy evaluation of a checkpoint on fresh episodes (extrinsic metrics, as in the paper).

    ivrl_eval RUN_DIR_OR_CKPT [--episodes 200] [--seed 777] [--write]
    (or python -m ivrl_ros.learning.evaluate ...)

The env is the one the run trained on: its scenario with the run's ``env_overrides`` (from the
checkpoint's train config, else the run folder's config.yaml). ``--write`` stores the result as
``final_eval.json`` in the run folder (read by ``report``). A missing, damaged or ONNX file is
one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

import sim
from sim.config import ConfigError, apply_overrides

from . import checkpoint as ckpt
from .acting import Actor
from .episodes import EpisodeStats
from .runner import EnvFactory, EpisodeRunner, InprocArenas


def run_env_overrides(path: str | Path) -> dict[str, Any]:
    """The ``env_overrides`` a checkpoint's run trained with: its train config (fast trainer),
    else ``config.yaml`` beside it; {} when neither has them (e.g. a central_trainer run)."""
    path = Path(path)
    data = ckpt.load_checkpoint(path)
    train_cfg = (data.get("train_state") or {}).get("train_config")
    if isinstance(train_cfg, dict) and "env_overrides" in train_cfg:
        return dict(train_cfg["env_overrides"] or {})
    folder = path if path.is_dir() else path.parent
    try:
        cfg = yaml.safe_load((folder / "config.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return {}
    return dict(cfg.get("env_overrides") or {}) if isinstance(cfg, dict) else {}


def episode_stats(
    path: str | Path,
    episodes: int = 200,
    seed: int = 777,
    n_envs: int = 25,
    greedy: bool = True,
    env_overrides: dict[str, Any] | None = None,
) -> tuple[Actor, EpisodeStats]:
    """The checkpoint's actor and its per-episode metrics on ``episodes`` fresh episodes of run
    seed ``seed`` (episode e is ``sim.episode_seed(seed, e)``), in the run's env
    (``env_overrides``: None = the run's own, :func:`run_env_overrides`)."""
    if episodes < 1:
        raise ConfigError(f"episodes: must be >= 1, got {episodes}")
    actor = Actor.from_checkpoint(path)
    info = actor.env_info
    overrides = run_env_overrides(path) if env_overrides is None else dict(env_overrides)
    n_envs = min(max(1, n_envs), episodes)
    arenas = InprocArenas(EnvFactory(info["scenario"], overrides), n_envs, seed)
    runner = EpisodeRunner(arenas, actor, info)
    actor.seed(seed)
    # the evaluation is a run of its own with seed ``seed`` (sim.episode_seed)
    stats = [
        runner.run(
            greedy=greedy, seeds=[sim.episode_seed(seed, r * n_envs + e) for e in range(n_envs)]
        )[1]
        for r in range(math.ceil(episodes / n_envs))
    ]
    arenas.close()
    return actor, EpisodeStats.concat(stats, limit=episodes)


def evaluate(
    path: str | Path,
    episodes: int = 200,
    seed: int = 777,
    n_envs: int = 25,
    greedy: bool = True,
    env_overrides: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Greedy (or sampling) evaluation of the checkpoint at ``path`` on ``episodes`` fresh
    episodes of run seed ``seed``, in the run's env (``env_overrides``: None = the run's own,
    :func:`run_env_overrides`); raises CheckpointError for what is not a checkpoint."""
    actor, all_stats = episode_stats(path, episodes, seed, n_envs, greedy, env_overrides)
    info = actor.env_info
    names = info.get("need_names") or [f"need{k}" for k in range(actor.n_needs)]
    out = all_stats.summary(actor.n_agents, names)
    n = len(all_stats.won)
    out.update(
        episodes=n,
        seed=seed,
        policy_version=actor.version,
        win_rate_stderr=float(np.sqrt(out["win_rate"] * (1 - out["win_rate"]) / n)),
    )
    return out


def eval_env_overrides(path: str | Path, sets: list[str]) -> dict[str, Any]:
    """The run's env overrides with ``env_overrides.KEY=VALUE`` items applied on top
    (ConfigError for an item outside ``env_overrides``)."""
    bad = [x for x in sets if not x.startswith("env_overrides.")]
    if bad:
        raise ConfigError(
            f"--set {bad[0]}: ivrl_eval changes only the world it evaluates in "
            "(hint: --set env_overrides.robustness.standin_bases=true)"
        )
    data = {"env_overrides": dict(run_env_overrides(path) or {})}
    return apply_overrides(data, sets)["env_overrides"]


def main(argv=None) -> int:
    """``ivrl_eval``: the result as JSON on stdout; 2 with one line on stderr for a bad path."""
    p = argparse.ArgumentParser(
        prog="ivrl_eval",
        description="Greedy evaluation of a checkpoint on fresh episodes of the env its run "
        "trained on (the run's env_overrides included); prints the metrics as JSON.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("path", help="run folder (its checkpoint.pt) or a checkpoint file (best.pt)")
    p.add_argument("--episodes", type=int, default=200, help="evaluation episodes")
    p.add_argument("--seed", type=int, default=777, help="seed of the evaluation episodes")
    p.add_argument(
        "--write", action="store_true", help="also write final_eval.json into the run folder"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="env_overrides.KEY=VALUE",
        help="evaluate in another world than the run's: an env override on top of the run's own "
        "(e.g. env_overrides.robustness.standin_bases=true); repeatable",
    )
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    try:
        overrides = eval_env_overrides(a.path, a.overrides)
        res = evaluate(a.path, a.episodes, a.seed, env_overrides=overrides)
        if overrides:
            res["env_overrides"] = overrides  # the env it ran in was not the scenario's default
        if a.write:
            d = Path(a.path)
            d = d if d.is_dir() else d.parent
            (d / "final_eval.json").write_text(json.dumps(res, indent=2))
    except (ckpt.CheckpointError, ConfigError, OSError) as e:
        print(f"ivrl_eval: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
