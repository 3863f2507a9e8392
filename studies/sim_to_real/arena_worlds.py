"""The same checkpoints in the fast evaluator's arena with the stand-in bases' motion models and
noise switched on (``sim.robustness``), so the bridge's loss can be set beside what the arena
reproduces of it. One row per (run, world) in ``arena_worlds.csv`` beside this file (rows
already there are skipped).

    PYTHONPATH=. python studies/sim_to_real/arena_worlds.py RUN_DIR [RUN_DIR ...] [--episodes 200]

Each world is greedy ``ivrl_eval`` (run seed 777, 200 episodes) with these env overrides in
place of the run's own; the run name ``heuristic`` plays the scripted team on
``procedural_mission`` instead (the same episodes).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from rows import append, done

import sim
from ivrl_ros.learning.evaluate import evaluate

HERE = Path(__file__).resolve().parent
HEURISTIC = "heuristic"  # a run name that plays the scripted team instead of a checkpoint
OUT = HERE / "arena_worlds.csv"
FIELDS = ["run", "world", "episodes", "win_rate", "steps_mean", "eval_seed"]
MOTION = {"base_motion": True}
WORLDS = {
    "clean": {},
    "base_motion": {"robustness": MOTION},
    "base_motion_noisy": {"robustness": {**MOTION, "obs_pos_noise": 0.05, "action_repeat": 0.2}},
    # standin_base's own bases in the arena: its motion, goal following and stops
    "standin_bases": {"robustness": {"standin_bases": True}},
}


def heuristic(scenario: str, episodes: int, seed: int, overrides: dict) -> dict:
    """The scripted team (``sim.heuristic_policy``) on the same episodes: win rate and length."""
    env = sim.make_env(scenario, seed=seed, **overrides)
    policy = sim.heuristic_policy(scenario)
    won, steps = 0, 0
    for e in range(episodes):
        env.reset(seed=sim.episode_seed(seed, e))
        done = False
        while not done:
            _, done, info = env.step(np.asarray(policy(env)))
            steps += 1
        won += bool(info.get("battle_won"))
    return {"episodes": episodes, "win_rate": won / episodes, "ep_len": steps / episodes}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "runs", nargs="+", type=Path, help=f"run folders (their checkpoint.pt), or {HEURISTIC}"
    )
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=777)
    a = ap.parse_args()
    have = done(OUT, "run", "world")
    for run in a.runs:
        for world, overrides in WORLDS.items():
            if (run.name, world) in have:
                continue
            if run.name == HEURISTIC:
                m = heuristic("procedural_mission", a.episodes, a.seed, overrides)
            else:
                m = evaluate(run, a.episodes, a.seed, env_overrides=overrides)
            row = {
                "run": run.name,
                "world": world,
                "episodes": m["episodes"],
                "win_rate": round(m["win_rate"], 4),
                "steps_mean": round(m["ep_len"], 2),
                "eval_seed": a.seed,
            }
            append(OUT, FIELDS, row)
            print(f"[arena_worlds] {run.name} {world}: win {row['win_rate']:.3f}", flush=True)


if __name__ == "__main__":
    main()
