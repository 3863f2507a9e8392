"""Arena throughput per scenario, printed beside raw pymunk stepping of the same bodies.

    PYTHONPATH=. python bench/arena.py [--seconds 2.0] [--scenarios a,b]

env steps/s: one process, random valid actions, and every step also get_obs, get_state,
get_avail_actions and get_utilities (what a SMAC-style runner calls); resets included.
raw pymunk: ``space.step`` only (``physics_substeps`` calls per env step) on the same space and
bodies, measured in the same run: the floor the arena's Python and numpy work adds to.
Both wall-clock and process-CPU rates are printed: on a shared, loaded machine the CPU rate is the
steadier figure.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import sim


def bench_env(name: str, seconds: float, seed: int = 0) -> tuple[float, float, int]:
    env = sim.make_env(name, seed=seed)
    rng = np.random.default_rng(seed)
    env.reset()
    steps = episodes = 0
    t0, c0 = time.perf_counter(), time.process_time()
    deadline = t0 + seconds
    while True:
        for _ in range(200):
            av = env.get_avail_actions()
            a = np.argmax(rng.random(av.shape) * av, axis=1)      # uniform over valid actions
            _, term, _ = env.step(a)
            env.get_obs()
            env.get_state()
            env.get_avail_actions()
            env.get_utilities()
            steps += 1
            if term:
                env.reset()
                episodes += 1
        if time.perf_counter() > deadline:
            break
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0), episodes


def bench_raw(name: str, seconds: float, seed: int = 0) -> tuple[float, float]:
    env = sim.make_env(name, seed=seed)
    space, sub = env.arena.space, env.arena.substeps
    dt = env.dt / sub
    rng = np.random.default_rng(seed)
    for b in env.arena.bodies:                     # moving bodies, like in an episode
        b.velocity = tuple(rng.uniform(-1.0, 1.0, 2))
    steps = 0
    t0, c0 = time.perf_counter(), time.process_time()
    deadline = t0 + seconds
    while True:
        for _ in range(500):
            for _ in range(sub):
                space.step(dt)
            steps += 1
        if time.perf_counter() > deadline:
            break
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    ap.add_argument("--scenarios", default=",".join(sim.SCENARIOS))
    args = ap.parse_args()
    print("wall = wall-clock steps/s; cpu = steps per second of this process's CPU time (fairer on a "
          "shared machine)")
    print(f"{'scenario':<24} {'agents':>6} {'bodies':>6} {'env wall/s':>11} {'env cpu/s':>10} "
          f"{'pymunk wall/s':>14} {'pymunk cpu/s':>13} {'ratio(cpu)':>10} {'episodes':>8}")
    for name in args.scenarios.split(","):
        env = sim.make_env(name)
        raw_w, raw_c = bench_raw(name, args.seconds / 2)
        sps_w, sps_c, eps = bench_env(name, args.seconds)
        print(f"{name:<24} {env.n_agents:>6} {env.n_bodies:>6} {sps_w:>11,.0f} {sps_c:>10,.0f} "
              f"{raw_w:>14,.0f} {raw_c:>13,.0f} {sps_c / raw_c:>10.3f} {eps:>8}")


if __name__ == "__main__":
    main()
