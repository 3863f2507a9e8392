"""What the learned needs weights respond to: each robot's w(o_t) beside its health, battery and
the enemies it sees, over greedy episodes of a checkpoint.

    python -m ivrl_ros.learning.needs_trace RUN_DIR_OR_CKPT [--episodes 50] [--seed 777]
        [--plot docs/img/x.png] [--csv x.csv] [--json x.json]

The policy is the checkpoint's :class:`~ivrl_ros.learning.acting.Actor` (the code a robot node
runs); the world is read through ``env.snapshot()``. Output: one row per live robot-step
(``--csv``), the statistics below (``--json``, and printed), and a plot of the first episode, one
panel per robot (``--plot``).

Statistics, pooled over live robot-steps: the Pearson correlation of each category's weight with
the robot's health fraction, its battery and the number of live enemies within its sight range;
and each weight's mean by health band (so "does safety rise when a robot is hurt?" is a number).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

import sim

from .acting import Actor
from .runner import EnvFactory

HEALTH_BANDS = ((0.0, 0.5), (0.5, 0.9), (0.9, 1.01))
"""health-fraction bands [lo, hi) of the per-band mean weights"""


def enemies_in_sight(snap, sight: np.ndarray) -> np.ndarray:
    """(n_agents,) live opponents within each robot's sight range (distance only, no occlusion)."""
    n = snap.n_agents
    d = np.linalg.norm(snap.pos[:n, None, :] - snap.pos[None, n:, :], axis=-1)  # [n, n_opp]
    return ((d <= sight[:n, None]) & snap.alive[None, n:]).sum(1)


def trace(
    path: str | Path, episodes: int = 50, seed: int = 777
) -> tuple[list[dict[str, Any]], list[str]]:
    """Greedy episodes of the checkpoint at ``path``; -> (rows, need names), one row per live
    robot-step: episode, t, agent, kind, health (fraction), battery, enemies (in sight), w_<need>."""
    actor = Actor.from_checkpoint(path)
    info = actor.env_info
    names = list(info.get("need_names") or [f"need{k}" for k in range(actor.n_needs)])
    env = EnvFactory(info["scenario"])(seed)
    sight = env.units.sight
    actor.seed(seed)
    ids = torch.arange(actor.n_agents)
    rows: list[dict[str, Any]] = []
    for ep in range(episodes):
        env.reset(seed=sim.episode_seed(seed, ep))
        h = actor.initial_hidden(actor.n_agents)
        for t in range(int(info["episode_limit"])):
            snap = env.snapshot()
            seen = enemies_in_sight(snap, sight)
            obs = torch.as_tensor(np.asarray(env.get_obs(), np.float32))
            avail = torch.as_tensor(np.asarray(env.get_avail_actions(), np.float32))
            a, w, h = actor.act_torch(obs, avail, ids, h, greedy=True)
            for i in range(actor.n_agents):
                if snap.alive[i]:
                    row = {
                        "episode": ep,
                        "t": t,
                        "agent": i,
                        "kind": env.agent_kinds[i],
                        "health": float(snap.health[i] / snap.max_health[i]),
                        "battery": float(snap.battery[i]),
                        "enemies": int(seen[i]),
                    }
                    row.update({f"w_{k}": float(w[i, j]) for j, k in enumerate(names)})
                    rows.append(row)
            env.step(a.numpy())
            if env.done:
                break
    env.close()
    return rows, names


def _corr(x: np.ndarray, y: np.ndarray) -> float | None:
    if len(x) < 3 or x.std() == 0 or y.std() == 0:
        return None  # undefined (e.g. battery is constant in combat)
    return float(np.corrcoef(x, y)[0, 1])


def statistics(rows: list[dict[str, Any]], names: list[str]) -> dict[str, Any]:
    """Correlations of each weight with health / battery / enemies in sight, and per-band means."""
    col = {k: np.array([r[k] for r in rows], float) for k in ("health", "battery", "enemies")}
    out: dict[str, Any] = {
        "robot_steps": len(rows),
        "episodes": len({r["episode"] for r in rows}),
        "corr": {},
        "by_health": {},
    }
    for k in names:
        w = np.array([r[f"w_{k}"] for r in rows], float)
        out["corr"][k] = {c: _corr(w, v) for c, v in col.items()}
        out["by_health"][k] = {}
        for lo, hi in HEALTH_BANDS:
            sel = (col["health"] >= lo) & (col["health"] < hi)
            out["by_health"][k][f"{lo:.1f}-{min(hi, 1.0):.1f}"] = (
                {"mean": float(w[sel].mean()), "n": int(sel.sum())} if sel.any() else None
            )
        out.setdefault("mean", {})[k] = float(w.mean())
        out.setdefault("std", {})[k] = float(w.std())
    return out


def plot_episode(
    rows: list[dict[str, Any]],
    names: list[str],
    path: str | Path,
    title: str = "",
    episode: int = 0,
) -> None:
    """One panel per robot: its needs weights (left axis) beside health, battery and the enemies
    in sight / 10 (right axis) over the steps of ``episode``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [r for r in rows if r["episode"] == episode]
    agents = sorted({r["agent"] for r in ep})
    # one weight scale for all panels, zoomed to the weights' range (they may stay near the prior)
    ws = [r[f"w_{k}"] for r in ep for k in names]
    lim = (max(0.0, min(ws) - 0.05), min(1.0, max(ws) + 0.05))
    fig, axes = plt.subplots(
        len(agents), 1, figsize=(8, 1.9 * len(agents) + 0.6), sharex=True, squeeze=False
    )
    for ax, i in zip(axes[:, 0], agents):
        mine = [r for r in ep if r["agent"] == i]
        t = [r["t"] for r in mine]
        for k in names:
            ax.plot(t, [r[f"w_{k}"] for r in mine], label=f"w {k}")
        ax.set_ylabel(f"{mine[0]['kind']} {i}\nweight")
        ax.set_ylim(*lim)
        ax2 = ax.twinx()
        ax2.plot(t, [r["health"] for r in mine], "k--", lw=1, label="health")
        if len({r["battery"] for r in mine}) > 1:
            ax2.plot(t, [r["battery"] for r in mine], ":", color="grey", label="battery")
        ax2.step(
            t,
            [r["enemies"] / 10 for r in mine],
            where="post",
            color="tab:red",
            alpha=0.4,
            label="enemies in sight / 10",
        )
        ax2.set_ylim(0, 1.05)
        if i == agents[0]:
            h1, l1 = ax.get_legend_handles_labels()
            h2, l2 = ax2.get_legend_handles_labels()
            ax.legend(
                h1 + h2, l1 + l2, fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, 1.5)
            )
    axes[-1, 0].set_xlabel("step")
    fig.suptitle(title, y=0.995, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("path")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=777)
    p.add_argument("--plot", help="PNG of the first episode")
    p.add_argument("--csv", help="one row per live robot-step")
    p.add_argument("--json", help="the statistics")
    a = p.parse_args(argv)
    if a.episodes < 1:
        p.error("--episodes must be >= 1")
    torch.set_num_threads(1)
    rows, names = trace(a.path, a.episodes, a.seed)
    stats = statistics(rows, names)
    stats.update(checkpoint=str(a.path), seed=a.seed)
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=list(rows[0]))
            wr.writeheader()
            wr.writerows(rows)
    if a.json:
        Path(a.json).write_text(json.dumps(stats, indent=2))
    if a.plot:
        plot_episode(
            rows,
            names,
            a.plot,
            f"needs weights, {a.path} (greedy, episode seed {sim.episode_seed(a.seed, 0)})",
        )
    print(json.dumps(stats, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
