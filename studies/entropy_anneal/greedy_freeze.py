"""Where a greedy policy loses that its sampled self wins: play a checkpoint's policy greedily and
sampled on the same episodes and count, in the episodes each loses, the live robots' actions over
the last steps (a robot that picks 'stop' while nothing in its observation changes picks it again:
a greedy policy can freeze where a sampled one walks on).

    PYTHONPATH=. python studies/entropy_anneal/greedy_freeze.py runs/x/checkpoint.pt [more.pt ...] \\
        [--episodes 40] [--last 20] [--seed 777]

prints one row per checkpoint: greedy and sampled win rate, and for each the share of 'stop'
(action 1) among the live robots' actions over the last ``--last`` steps of the lost episodes.
"""

from __future__ import annotations

import argparse
from collections import deque
from pathlib import Path

import numpy as np
import torch

import sim
from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.selection import select

STOP = 1  # sim action ids: 0 no-op (dead), 1 stop, 2-5 moves, 6+ engage


def play(actor: Actor, episodes: int, seed: int, greedy: bool, last: int) -> dict[str, object]:
    """Win rate and the stop share late in the lost episodes, over ``episodes`` episodes."""
    info = actor.env_info
    env = sim.make_env(info["scenario"], seed=seed)
    n = int(info["n_agents"])
    ids = np.arange(n)
    rng = np.random.default_rng(seed)
    actor.seed(seed)
    wins, late_stop, late_all = 0, 0, 0
    for e in range(episodes):
        env.reset(seed=sim.episode_seed(seed, e))
        h = np.asarray(actor.initial_hidden(n))
        tail: deque = deque(maxlen=last)  # (actions, alive) of the last steps
        done, info_step = False, {}
        while not done:
            out = actor.step(env.get_obs(), env.get_avail_actions(), ids, h)
            actions, _ = select(out, greedy, rng)
            h = out.hidden
            alive = np.asarray(env.alive[:n], bool).copy()
            _, done, info_step = env.step(actions)
            tail.append((actions, alive))
        if info_step.get("battle_won", False):
            wins += 1
            continue
        for actions, alive in tail:
            late_stop += int(((actions == STOP) & alive).sum())
            late_all += int(alive.sum())
    env.close()
    return {
        "win_rate": wins / episodes,
        "late_stop_share": f"{late_stop / late_all:.2f}" if late_all else "-",
    }  # - : none lost


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", nargs="+", type=Path)
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--last", type=int, default=20)
    ap.add_argument("--seed", type=int, default=777)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    print(
        "| checkpoint | greedy win | sampled win | 'stop' share, last steps of lost episodes: "
        "greedy | sampled |\n|---|---|---|---|---|"
    )
    for path in a.checkpoints:
        actor = Actor.from_checkpoint(path)
        g = play(actor, a.episodes, a.seed, True, a.last)
        s = play(actor, a.episodes, a.seed, False, a.last)
        print(
            f"| {path} | {g['win_rate']:.3f} | {s['win_rate']:.3f} | "
            f"{g['late_stop_share']} | {s['late_stop_share']} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
