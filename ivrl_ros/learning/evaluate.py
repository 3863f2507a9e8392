"""Greedy evaluation of a checkpoint on fresh episodes (extrinsic metrics, as in the paper).

    python -m ivrl_ros.learning.evaluate RUN_DIR_OR_CKPT [--episodes 200] [--seed 777] [--write]

``--write`` stores the result as ``final_eval.json`` in the run folder (read by ``report``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

import sim

from .acting import Actor
from .episodes import EpisodeStats
from .runner import EnvFactory, EpisodeRunner, InprocArenas


def evaluate(
    path: str | Path, episodes: int = 200, seed: int = 777, n_envs: int = 25, greedy: bool = True
) -> dict[str, float]:
    actor = Actor.from_checkpoint(path)
    info = actor.env_info
    n_envs = min(n_envs, episodes)
    arenas = InprocArenas(EnvFactory(info["scenario"]), n_envs, seed)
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
    all_stats = EpisodeStats.concat(stats, limit=episodes)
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


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("path")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=777)
    p.add_argument("--write", action="store_true")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    res = evaluate(a.path, a.episodes, a.seed)
    print(json.dumps(res, indent=2))
    if a.write:
        d = Path(a.path)
        d = d if d.is_dir() else d.parent
        (d / "final_eval.json").write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
