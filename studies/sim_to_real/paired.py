"""The rig against its replica, episode by episode: which episodes the ROS rig (``gap.py``'s
bridge settings) loses that ``standin_loop.py`` wins on the same checkpoint, and how much longer
the rig takes over the episodes both win.

    PYTHONPATH=. python studies/sim_to_real/paired.py RUN_DIR RIG_DIR [RIG_DIR ...] [--agile]

RIG_DIR is a bridge setting's folder of ``gap.py`` (``--work``/<run>/<setting>); its
``logs/standin_referee.log`` holds one line per episode (won or not, rescues, steps). The replica
plays the same episodes (run seed 777, as ``gap.py``) with the default bases (``--agile``: the
agile ones, for ``bridge_agile``). One markdown row per RIG_DIR.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
import torch
from standin_loop import PRESETS, build_parser, run_episode

from ivrl_ros.learning.acting import Actor
from sim.bridge_world import MissionObserver
from sim.standin.referee import MissionReferee

#: standin_referee's end-of-episode log line
EPISODE_LINE = re.compile(r"episode (\d+): (won|not won), rescued (\d+)/\d+ targets in (\d+) steps")


def rig_episodes(rig: Path, n: int) -> list[tuple[bool, int, int]]:
    """(won, rescued, steps) of the rig's episodes 0..n-1, from its referee's log."""
    eps = {}
    for line in (rig / "logs" / "standin_referee.log").read_text().splitlines():
        m = EPISODE_LINE.search(line)
        if m:
            eps[int(m.group(1))] = (m.group(2) == "won", int(m.group(3)), int(m.group(4)))
    missing = [e for e in range(n) if e not in eps]
    if missing:
        raise SystemExit(f"paired: {rig}: no result for episodes {missing[:5]}...")
    return [eps[e] for e in range(n)]


def replica_episodes(run: Path, n: int, seed: int, agile: bool) -> list[tuple[bool, int, int]]:
    """(won, rescued, steps) of episodes 0..n-1 through ``standin_loop``'s replica."""
    limits = {name: lim for lim, name in PRESETS.items()}["agile" if agile else "default"]
    flags = [f"--{k}={v:g}" for k, v in zip(("accel", "turn", "tau"), limits)]
    a = build_parser().parse_args([str(run), *flags])  # standin_loop's defaults otherwise
    actor = Actor.from_checkpoint(run / "checkpoint.pt")
    actor.seed(seed)
    scenario = actor.env_info["scenario"]
    ref, obs = MissionReferee(scenario, seed=seed), MissionObserver(scenario)
    return [
        (bool(w), int(k), int(t))
        for w, k, t in (run_episode(e, actor, ref, obs, a) for e in range(n))
    ]


def paired_row(name: str, replica: list, rig: list) -> str:
    """One markdown row: both win rates, the discordant episodes, the extra steps."""
    both = [b[2] - r[2] for r, b in zip(replica, rig) if r[0] and b[0]]
    lost = [r[2] for r, b in zip(replica, rig) if r[0] and not b[0]]
    gained = sum(b[0] and not r[0] for r, b in zip(replica, rig))
    late = sum(s >= 70 for s in lost)
    return (
        f"| {name} | {np.mean([r[0] for r in replica]):.2f} | {np.mean([b[0] for b in rig]):.2f} "
        f"| {len(both)} | {gained} | {len(lost)} ({late} of them in >= 70 steps in the replica) "
        f"| {np.mean(both):+.1f} (median {np.median(both):+.1f}) |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="the checkpoint's run folder")
    ap.add_argument("rigs", nargs="+", type=Path, help="gap.py bridge setting folders")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--agile", action="store_true", help="the replica with the agile bases")
    a = ap.parse_args()
    torch.set_num_threads(1)
    replica = replica_episodes(a.run, a.episodes, a.seed, a.agile)
    print(
        "| rig cell | replica | rig | both won | rig only | replica only "
        "| rig - replica steps, both won |\n| --- | --- | --- | --- | --- | --- | --- |"
    )
    for rig in a.rigs:
        name = f"{a.run.name} {rig.name}"
        print(paired_row(name, replica, rig_episodes(rig, a.episodes)), flush=True)


if __name__ == "__main__":
    main()
