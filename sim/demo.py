"""Run the scripted heuristic team in the arena, print episode statistics, render an episode.

    ivrl_arena_demo [--scenario NAME] [--episodes N] [--seed S] [--out DIR]

The default is the heterogeneous melee scenario (2 UAVs + 3 UGVs vs the same, scripted).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import sim
from sim.render import save_gif, save_png


def run_episode(env, policy, record: bool = False) -> tuple[dict, list[np.ndarray]]:
    """Play one episode with ``policy``; return its statistics and (optionally) its frames."""
    env.reset()
    frames = [env.render_frame()] if record else []
    done, ret, steps, info = False, 0.0, 0, {}
    utilities = np.zeros(env.n_needs)
    while not done:
        reward, done, info = env.step(policy(env))
        ret += reward
        steps += 1
        utilities += info["utilities"].sum(axis=0)
        if record:
            frames.append(env.render_frame())
    stats = {
        "won": bool(info["battle_won"]),
        "return": ret,
        "steps": steps,
        "enemies_killed": int(info["enemies_killed"]),
        "n_enemies": int(info["n_enemies"]),
        "allies_dead": int(info["allies_dead"]),
        "utilities": utilities,
    }
    return stats, frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ivrl_arena_demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=sim.DEFAULT_SCENARIO, choices=sim.SCENARIOS)
    parser.add_argument("--episodes", type=int, default=20, help="episodes to play")
    parser.add_argument("--seed", type=int, default=0, help="arena seed")
    parser.add_argument("--out", default="runs/arena_demo", help="where the PNG/GIF go")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")

    env = sim.make_env(args.scenario, seed=args.seed)
    policy = sim.heuristic_policy(args.scenario)
    info = env.get_env_info()
    print(
        f"scenario {args.scenario}: agents {info['agent_names']}, obs {info['obs_shape']}, "
        f"state {info['state_shape']}, actions {info['n_actions']}, "
        f"needs {info['need_names']}, episode limit {info['episode_limit']}"
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for episode in range(args.episodes):
        stats, frames = run_episode(env, policy, record=episode == 0)
        results.append(stats)
        if frames:
            save_gif(frames, out / f"{args.scenario}_episode0.gif")
            save_png(frames[len(frames) // 2], out / f"{args.scenario}_frame.png")
        print(
            f"episode {episode:3d}: {'won ' if stats['won'] else 'lost'} return {stats['return']:6.2f} "
            f"steps {stats['steps']:3d} killed {stats['enemies_killed']}/{stats['n_enemies']} "
            f"lost {stats['allies_dead']}"
        )
    won = np.mean([r["won"] for r in results])
    kills = np.mean([r["enemies_killed"] for r in results]) / env.n_agents
    util = np.mean([r["utilities"] for r in results], axis=0)
    print(
        f"\nheuristic team on {args.scenario}: win rate {won:.0%} over {args.episodes} episodes "
        f"(seed {args.seed}), enemies killed per unit {kills:.2f}, mean return "
        f"{np.mean([r['return'] for r in results]):.2f}"
    )
    print(
        "mean episode utility per category: "
        + ", ".join(f"{n} {u:+.2f}" for n, u in zip(info["need_names"], util))
    )
    print(f"rendered episode: {out / (args.scenario + '_episode0.gif')}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
