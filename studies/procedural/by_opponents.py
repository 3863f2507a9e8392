"""Win rate by the episode's opponent count: trained runs (greedy) and the scripted heuristic,
on the same evaluation episodes (run seed 777, ``sim.episode_seed(777, e)``).

    . install/setup.bash
    python studies/procedural/by_opponents.py RUN [RUN ...] [--episodes 200]

Prints one line per run and one for the heuristic of the first run's scenario: the overall win
rate and {opponents: (win rate, episodes)}.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

import sim
from ivrl_ros.learning import evaluate as ev


def split(won: np.ndarray, count: np.ndarray) -> dict[int, tuple[float, int]]:
    return {
        int(k): (round(float(won[count == k].mean()), 3), int((count == k).sum()))
        for k in sorted(set(count.tolist()))
    }


def of_run(path: str, episodes: int, seed: int) -> tuple[str, float, dict]:
    actor, s = ev.episode_stats(path, episodes, seed)
    return actor.env_info["scenario"], float(s.won.mean()), split(s.won, s.n_enemies)


def of_heuristic(scenario: str, episodes: int, seed: int) -> tuple[float, dict]:
    env, policy = sim.make_env(scenario, seed=seed), sim.heuristic_policy(scenario)
    won, count = [], []
    for e in range(episodes):
        env.reset(seed=sim.episode_seed(seed, e))
        done = False
        while not done:
            _, done, info = env.step(policy(env))
        won.append(info["battle_won"])
        count.append(info["n_enemies"])
    won, count = np.array(won, dtype=float), np.array(count)
    return float(won.mean()), split(won, count)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=777)
    a = ap.parse_args()
    torch.set_num_threads(1)
    scenario = None
    for run in a.runs:
        scenario, win, by = of_run(run, a.episodes, a.seed)
        print(f"{run.rstrip('/').split('/')[-1]}: {win:.3f} {by}")
    win, by = of_heuristic(scenario, a.episodes, a.seed)
    print(f"heuristic ({scenario}): {win:.3f} {by}")


if __name__ == "__main__":
    main()
