"""What a ROS team run (``ivrl_ros.nodes.team``) leaves behind, and its progress line (no ROS).

The team gathers the arena's episode-end events and the trainer's metrics (plain dicts decoded
from ``/arena/episode`` and ``/trainer/metrics``); from them this module writes, into the run
directory, ``episodes.csv``, ``metrics.jsonl``, ``learning_curve.png`` (win rate and needs
weights vs episodes) and ``episode.gif`` (one greedy episode of the final policy, with each
robot's needs weights as a bar chart and a legend).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

#: columns of episodes.csv (keys of the arena's episode-end event, plus the team's clock ``t`` and
#: the arena's world: '' for the one arena, /arena_k with ``team --arenas``)
EPISODE_COLUMNS = (
    "episode",
    "steps",
    "return",
    "battle_won",
    "enemies_killed",
    "n_enemies",
    "allies_dead",
    "fallbacks",
    "arena",
    "t",
)


def progress_line(episodes: list[dict], metrics: list[dict], t: float, restarts: int) -> str:
    """One progress line: episodes, recent win rate, policy version, steps/s, needs weights."""
    last = episodes[-20:]
    win = sum(e["battle_won"] for e in last) / len(last) if last else float("nan")
    steps = sum(e["steps"] for e in episodes if e["t"] >= t - 10.0)  # the last 10 s
    span = min(10.0, t)
    m = metrics[-1] if metrics else {}
    wtxt = " ".join(f"{k}={v:.2f}" for k, v in m.get("needs_w", {}).items()) or "-"
    return (
        f"[team] t={t:5.0f}s episodes={len(episodes)} win_rate(last {len(last)})={win:.2f} "
        f"policy_version={m.get('policy_version', 0)} steps/s={steps / max(span, 1e-9):.0f} "
        f"needs_w[{wtxt}] dropped={m.get('dropped', {})} restarts={restarts}"
    )


def summary_line(episodes: list[dict], metrics: list[dict], last: int = 100) -> str:
    """The run's result: win rate over its last ``last`` episodes (the main job's figure) and overall."""
    tail = episodes[-last:]
    win = sum(e["battle_won"] for e in tail) / len(tail) if tail else float("nan")
    total = sum(e["battle_won"] for e in episodes) / len(episodes) if episodes else float("nan")
    m = metrics[-1] if metrics else {}
    return (
        f"[team] result: win rate over the last {len(tail)} episodes {win:.2f} "
        f"(all {len(episodes)}: {total:.2f}); trained on {m.get('env_steps', 0)} env steps, "
        f"policy_version={m.get('policy_version', 0)}"
    )


def write_episodes_csv(path: Path, episodes: list[dict]) -> None:
    """``episodes.csv``: one row per finished episode (:data:`EPISODE_COLUMNS`)."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(EPISODE_COLUMNS), extrasaction="ignore")
        w.writeheader()
        w.writerows(episodes)


def write_metrics_jsonl(path: Path, metrics: list[dict]) -> None:
    """``metrics.jsonl``: the trainer's metrics, one JSON object per update."""
    with open(path, "w") as f:
        for m in metrics:
            f.write(json.dumps(m) + "\n")


def plot_curve(episodes: list[dict], metrics: list[dict], path: Path, title: str) -> Path:
    """Win rate (rolling 20) and extrinsic return, above the mean needs weights, vs episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    if episodes:
        won = np.array([float(e["battle_won"]) for e in episodes])
        k = max(1, min(20, len(won)))
        roll = np.convolve(won, np.ones(k) / k, mode="valid")
        ax1.plot(np.arange(k, len(won) + 1), roll, label=f"win rate (rolling {k})")
        ret = np.array([e["return"] for e in episodes])
        ax1b = ax1.twinx()
        ax1b.plot(np.arange(1, len(ret) + 1), ret, color="tab:gray", alpha=0.4, lw=0.8)
        ax1b.set_ylabel("extrinsic return")
    ax1.set_ylabel("win rate")
    ax1.set_ylim(-0.05, 1.05)
    ax1.legend(loc="upper left")
    ax1.set_title(f"team on ROS: {title}")
    if metrics:
        x = [m["episodes_seen"] for m in metrics]
        for n in metrics[-1].get("needs_w", {}):
            ax2.plot(x, [m.get("needs_w", {}).get(n, np.nan) for m in metrics], label=f"w_{n}")
        ax2.legend(loc="upper left", fontsize=8)
    ax2.set_xlabel("episodes")
    ax2.set_ylabel("mean needs weight")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def render_gif(
    checkpoint: str, scenario: str, seed: int, path: Path, max_frames: int = 200
) -> Path:
    """One greedy episode with the checkpoint's policy (heuristic team if none), as a GIF."""
    import numpy as np

    import sim
    from sim.render import save_gif

    env = sim.make_env(scenario, seed=seed)
    env.reset(seed=seed)
    actor = None
    if checkpoint and Path(checkpoint).exists():
        from ivrl_ros.learning.acting import Actor

        actor = Actor.from_checkpoint(checkpoint)
    policy = None if actor is not None else sim.heuristic_policy(scenario)
    n = env.n_agents
    h = actor.initial_hidden(n) if actor is not None else None
    # the needs weights the robots chose at the last step (bar charts; none before the first)
    needs = None if actor is None else np.zeros((n, int(env.get_env_info()["n_needs"])), np.float32)
    frames = [env.render_frame(needs=needs)]
    done = False
    while not done and len(frames) < max_frames:
        if actor is not None:
            a, needs, h = actor.act(
                env.get_obs(), env.get_avail_actions(), np.arange(n), h, greedy=True
            )
        else:
            a = policy(env)
        _, done, _ = env.step(a)
        frames.append(env.render_frame(needs=needs))
    save_gif(frames, path, fps=12)
    return path


def write_report(
    run: Path,
    episodes: list[dict],
    metrics: list[dict],
    scenario: str,
    seed: int,
    checkpoint: str,
    plot: bool = True,
    gif: bool = True,
    say: Callable[[str], None] = print,
) -> None:
    """Everything a team run writes into ``run``; ``checkpoint`` is the policy the GIF plays.

    The plot and the GIF are reports, never a reason to fail the run: their errors are said,
    not raised.
    """
    write_episodes_csv(run / "episodes.csv", episodes)
    write_metrics_jsonl(run / "metrics.jsonl", metrics)
    say(summary_line(episodes, metrics))
    if plot:
        try:
            say(
                f"[team] learning curve: {plot_curve(episodes, metrics, run / 'learning_curve.png', scenario)}"
            )
        except Exception as e:
            say(f"[team] no learning curve: {type(e).__name__}: {e}")
    if gif:
        try:
            say(
                f"[team] episode GIF: {render_gif(checkpoint, scenario, seed, run / 'episode.gif')}"
            )
        except Exception as e:
            say(f"[team] no episode GIF: {type(e).__name__}: {e}")
