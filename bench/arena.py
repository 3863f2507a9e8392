"""Arena throughput: the project's scenarios as ``sim.VecEnv`` at E envs, beside VMAS
``navigation`` (5 agents, torch-vectorised, CPU) at the same E and raw pymunk stepping of the
same bodies, all measured in this run.

    bash bench/setup.sh                               # once: the VMAS bench extra
    PYTHONPATH=. python bench/arena.py [--envs 1,8,64,512] [--seconds 1.5] [--scenarios a,b] [--no-vmas]

env steps/s = steps of one env per second (a VecEnv step of E envs counts E), random valid
actions, and every step also the obs, state, avail and utilities of every env (what a runner
reads); finished episodes auto-reset. ``single`` is ``sim.make_env`` (one env, its own tuned
code path) for reference. VMAS: random discrete actions, all envs reset every 80 steps (its
navigation rarely ends on random actions). raw pymunk: ``space.step`` only, ``physics_substeps``
calls per env step, on the scenario's own spaces (the physical floor). Rates are per second of
this process's CPU time (the machine is shared; wall-clock rates are printed too); torch uses
one thread.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sim


def _rate(step, n_per_call: int, seconds: float) -> tuple[float, float]:
    """(cpu, wall) calls of ``step`` per second, times ``n_per_call``."""
    step()
    calls = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while time.process_time() - c0 < seconds:
        for _ in range(10):
            step()
        calls += 10
    return calls * n_per_call / (time.process_time() - c0), calls * n_per_call / (
        time.perf_counter() - t0
    )


def bench_vec(name: str, n_envs: int, seconds: float) -> tuple[float, float]:
    venv = sim.VecEnv(name, n_envs, seed=0)
    rng = np.random.default_rng(0)

    def step():
        av = venv.get_avail_actions()
        venv.step(np.argmax(rng.random(av.shape) * av, axis=2))
        venv.get_obs(), venv.get_state(), venv.get_utilities()

    return _rate(step, n_envs, seconds)


def bench_single(name: str, seconds: float) -> tuple[float, float]:
    env = sim.make_env(name, seed=0)
    rng = np.random.default_rng(0)

    def step():
        av = env.get_avail_actions()
        _, done, _ = env.step(np.argmax(rng.random(av.shape) * av, axis=1))
        env.get_obs(), env.get_state(), env.get_avail_actions(), env.get_utilities()
        if done:
            env.reset()

    return _rate(step, 1, seconds)


def bench_raw(name: str, n_envs: int, seconds: float) -> tuple[float, float]:
    envs = [sim.make_env(name, seed=e) for e in range(min(n_envs, 64))]  # the floor is per env
    rng = np.random.default_rng(0)
    for env in envs:
        for b in env.arena.bodies:  # moving bodies, like in an episode
            b.velocity = tuple(rng.uniform(-1.0, 1.0, 2))
    spaces = [env.arena.space for env in envs]
    sub = envs[0].arena.substeps
    dt = envs[0].dt / sub

    def step():
        for space in spaces:
            for _ in range(sub):
                space.step(dt)

    return _rate(step, len(spaces), seconds)


def bench_vmas(n_envs: int, seconds: float, n_agents: int = 5) -> tuple[float, float]:
    import torch
    import vmas

    env = vmas.make_env(
        "navigation",
        num_envs=n_envs,
        device="cpu",
        continuous_actions=False,
        seed=0,
        n_agents=n_agents,
    )
    env.reset()
    count = [0]

    def step():
        env.step([torch.randint(0, 9, (n_envs,)) for _ in range(n_agents)])
        count[0] += 1
        if count[0] % 80 == 0:
            env.reset()

    return _rate(step, n_envs, seconds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="1,8,64,512", help="batch sizes E")
    ap.add_argument("--seconds", type=float, default=1.5, help="CPU seconds per measurement")
    ap.add_argument("--scenarios", default=",".join(sim.SCENARIOS))
    ap.add_argument(
        "--no-vmas", action="store_true", help="skip VMAS (not installed: bash bench/setup.sh)"
    )
    args = ap.parse_args()
    sizes = [int(x) for x in args.envs.split(",")]
    vmas_rate = {}
    if not args.no_vmas:
        import torch

        torch.set_num_threads(1)
        try:
            import vmas  # noqa: F401
        except ImportError:
            sys.exit(
                "bench/arena.py: vmas is not installed; run `bash bench/setup.sh` or pass --no-vmas"
            )
        vmas_rate = {E: bench_vmas(E, args.seconds) for E in sizes}
    print(
        "env steps/s per CPU second of this process (wall-clock in brackets); "
        "ratio = VecEnv / VMAS navigation (5 agents) at the same E, measured in this run"
    )
    if vmas_rate:
        print(
            "VMAS navigation (5 agents): "
            + ", ".join(f"E={E} {vmas_rate[E][0]:,.0f}/s ({vmas_rate[E][1]:,.0f})" for E in sizes)
        )
    for name in args.scenarios.split(","):
        env = sim.make_env(name)
        single = bench_single(name, args.seconds)
        raw = bench_raw(name, max(sizes), args.seconds)
        print(
            f"\n{name}: {env.n_agents} agents, {env.n_bodies} bodies; single env "
            f"{single[0]:,.0f}/s ({single[1]:,.0f}); raw pymunk {raw[0]:,.0f}/s ({raw[1]:,.0f})"
        )
        print(
            f"  {'E':>5} {'VecEnv cpu/s':>13} {'(wall/s)':>10} {'x VMAS':>7} {'x single':>8} {'/ pymunk':>8}"
        )
        for E in sizes:
            cpu, wall = bench_vec(name, E, args.seconds)
            vm = f"{cpu / vmas_rate[E][0]:>7.2f}" if vmas_rate else f"{'-':>7}"
            print(
                f"  {E:>5} {cpu:>13,.0f} {wall:>10,.0f} {vm} {cpu / single[0]:>8.2f} {cpu / raw[0]:>8.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
