"""Benchmark: end-to-end IVDAC-mix training throughput beside the arena-only floor.

    PYTHONPATH=. python bench/train.py [--scenario heterogeneous_melee] [--envs 8] [--seconds 20]

Measured in the same run, with the same number of arenas:
  arena-only   random available actions, arenas stepped in this process (the floor)
  train inproc IVDAC-mix collection + one update per batch, arenas in this process
  train subproc same, arenas in --workers worker processes (optional, --subproc)
and the peak resident memory (resource.getrusage ru_maxrss) of this process (+ children).
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sim  # noqa: E402
from ivrl_ros.learning.config import build_train_config  # noqa: E402
from ivrl_ros.learning.runner import EnvFactory, InprocArenas  # noqa: E402
from ivrl_ros.learning.train import Trainer  # noqa: E402


def arena_only(scenario: str, n_envs: int, seconds: float) -> float:
    arenas = InprocArenas(EnvFactory(scenario, {}), n_envs, 123)
    rng = np.random.default_rng(0)
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        avail = [a for (_, _, a) in arenas.reset()]
        live = list(range(n_envs))
        while live:
            av = np.stack([avail[e] for e in live]).astype(np.float32)      # [E, n, A]
            acts = np.argmax(rng.random(av.shape) * av, -1)
            res = arenas.step(live, acts)
            steps += len(live)
            nxt = []
            for k, e in enumerate(live):
                _, term, trunc, _, _, _, _, av2 = res[k]
                avail[e] = av2
                if not (term or trunc):
                    nxt.append(e)
            live = nxt
    dt = time.perf_counter() - t0
    arenas.close()
    return steps / dt


def train_rate(scenario: str, n_envs: int, seconds: float, vec_mode: str, workers: int,
               tmp: Path) -> dict[str, float]:
    cfg = build_train_config(Path(__file__).resolve().parents[1] / "config" / "train.yaml", "ivdac_mix", scenario, 0,
                             [f"batch_episodes={n_envs}", f"vec_mode={vec_mode}", f"n_workers={workers}",
                              "tensorboard=false", "progress=false", f"runs_dir={tmp}",
                              f"run_name=bench_{vec_mode}"])
    tr = Trainer(cfg)
    tr.runner.run()  # warm-up
    steps, t_col, t_upd, n_upd = 0, 0.0, 0.0, 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a = time.perf_counter()
        batch, _ = tr.runner.run()
        b = time.perf_counter()
        tr.learner.update(batch)
        c = time.perf_counter()
        steps += batch.env_steps
        t_col += b - a
        t_upd += c - b
        n_upd += 1
    dt = time.perf_counter() - t0
    tr.close()
    return {"sps": steps / dt, "collect_sps": steps / t_col, "update_ms": 1e3 * t_upd / n_upd,
            "collect_share": t_col / dt, "updates": n_upd, "steps": steps}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=sim.DEFAULT_SCENARIO)
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--subproc", action="store_true", help="also measure worker-process arenas")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / "ivrl_bench_train"
    env = sim.make_env(a.scenario, seed=0)
    n_agents = env.n_agents
    env.close()
    print(f"scenario {a.scenario} ({n_agents} robots), {a.envs} arenas, {a.seconds:.0f} s per measurement, "
          f"torch threads {a.threads}, cpus {os.cpu_count()}, load {os.getloadavg()[0]:.2f}")
    floor = arena_only(a.scenario, a.envs, a.seconds)
    print(f"  arena-only (random actions, in-process)   {floor:8.0f} env steps/s")
    res = train_rate(a.scenario, a.envs, a.seconds, "inproc", a.workers, tmp)
    print(f"  IVDAC-mix train, in-process arenas        {res['sps']:8.0f} env steps/s  "
          f"(collection alone {res['collect_sps']:.0f}/s, update {res['update_ms']:.0f} ms / batch, "
          f"collection {100 * res['collect_share']:.0f}% of time; {res['steps']} steps, {res['updates']} updates)")
    if a.subproc:
        r2 = train_rate(a.scenario, a.envs, a.seconds, "subproc", a.workers, tmp)
        print(f"  IVDAC-mix train, {a.workers} worker processes       {r2['sps']:8.0f} env steps/s  "
              f"(collection alone {r2['collect_sps']:.0f}/s, update {r2['update_ms']:.0f} ms / batch)")
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    ch = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"  peak RSS: trainer {me:.0f} MiB, largest child {ch:.0f} MiB")
    print(f"  end-to-end / arena-only = {res['sps'] / floor:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
