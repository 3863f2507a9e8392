"""Benchmark: end-to-end training throughput beside the arena-only rate at the same E, in one run.

    PYTHONPATH=. python bench/train.py [--scenario heterogeneous_melee] [--seconds 20]
        [--settings default,fast] [--subproc]

Settings (each measured with its own arena-only rate at the same number of arenas E):
  default  today's trainer: ivdac_mix (GRU), 8 arenas stepped one by one, one update per 8 episodes
  default_tbptt  the default with truncated BPTT over 8-step windows (model.bptt_window=8)
  fast     ivdac_mix_ff (feed-forward), one sim.VecEnv of 32 arenas, 4 updates of 8 episodes per
           collection (the updates per env step of the default)
  fast_vtrace  fast, its later minibatch updates corrected by V-trace (minibatch_vtrace)
  fast64   fast with 64 arenas, 8 updates of 8 episodes per collection
  fast_gru ivdac_mix (GRU) on fast64's collection (64 arenas, 8 updates of 8)
  fast_big ivdac_mix_ff, 64 arenas, one update per 64 episodes (the cheapest update per step)
  fast_frames  config/train_fast.yaml: fast_vtrace with frame stacking (ivdac_mix_fast: the networks
           see the last 3 observations)
  fast_tbptt   ivdac_mix (GRU) on fast_vtrace's collection, truncated BPTT over 8-step windows
arena-only = random available actions through the same arenas (the floor of collection);
end-to-end = collection with the policy + the updates. Also the peak resident memory
(ru_maxrss) of this process and the end-to-end ratio to the default setting measured here.
Rates are per second of this process's CPU time (the machine is shared: wall-clock rates move
with the other load; ``--seconds`` is CPU seconds too).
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

import sim
from ivrl_ros.learning.config import build_train_config
from ivrl_ros.learning.train import Trainer

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {  # name: (algorithm, --set overrides[, training YAML in config/, default train.yaml])
    "default": ("ivdac_mix", ["batch_episodes=8", "vec_mode=inproc"]),
    "default_tbptt": (
        "ivdac_mix",
        ["batch_episodes=8", "vec_mode=inproc", "algo.model.bptt_window=8"],
    ),
    "fast": ("ivdac_mix_ff", ["batch_episodes=32", "vec_mode=batched", "minibatch_episodes=8"]),
    "fast_vtrace": (
        "ivdac_mix_ff",
        ["batch_episodes=32", "vec_mode=batched", "minibatch_episodes=8", "minibatch_vtrace=true"],
    ),
    "fast64": ("ivdac_mix_ff", ["batch_episodes=64", "vec_mode=batched", "minibatch_episodes=8"]),
    "fast_gru": ("ivdac_mix", ["batch_episodes=64", "vec_mode=batched", "minibatch_episodes=8"]),
    "fast_big": ("ivdac_mix_ff", ["batch_episodes=64", "vec_mode=batched"]),
    "fast_frames": (None, [], "train_fast.yaml"),  # its algorithm, ivdac_mix_fast, comes with it
    "fast_tbptt": (
        "ivdac_mix",
        [
            "batch_episodes=32",
            "vec_mode=batched",
            "minibatch_episodes=8",
            "minibatch_vtrace=true",
            "algo.model.bptt_window=8",
        ],
    ),
    "subproc": ("ivdac_mix", ["batch_episodes=8", "vec_mode=subproc", "n_workers=2"]),
}


def arena_only(arenas, seconds: float) -> float:
    """Random available actions through the trainer's own arenas: env steps/s."""
    rng = np.random.default_rng(0)
    steps = 0
    t0 = time.process_time()
    while time.process_time() - t0 < seconds:
        _, _, avail = arenas.reset()
        live = np.arange(arenas.n)
        while len(live):
            acts = np.argmax(rng.random(avail.shape) * avail, -1)
            st = arenas.step(live, acts)
            steps += len(live)
            keep = ~(st.terminated | st.truncated)
            live, avail = live[keep], st.avail[keep]
    return steps / (time.process_time() - t0)


def train_rate(scenario: str, setting: str, seconds: float, tmp: Path) -> dict[str, float]:
    algo, sets, *yaml = SETTINGS[setting]
    cfg = build_train_config(
        ROOT / "config" / (yaml or ["train.yaml"])[0],
        algo,
        scenario,
        0,
        sets
        + ["tensorboard=false", "progress=false", f"runs_dir={tmp}", f"run_name=bench_{setting}"],
    )
    tr = Trainer(cfg)
    floor = arena_only(tr.arenas, seconds / 2)
    tr.update(tr.runner.run()[0])  # warm-up
    steps, t_col, t_upd = 0, 0.0, 0.0
    t0 = time.process_time()
    while time.process_time() - t0 < seconds:
        a = time.process_time()
        batch, _ = tr.runner.run()
        b = time.process_time()
        tr.update(batch)
        c = time.process_time()
        steps += batch.env_steps
        t_col += b - a
        t_upd += c - b
    dt = time.process_time() - t0
    tr.close()
    return {
        "sps": steps / dt,
        "collect_sps": steps / t_col,
        "update_us": 1e6 * t_upd / steps,
        "collect_share": t_col / dt,
        "steps": steps,
        "floor": floor,
        "E": cfg.batch_episodes,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=sim.DEFAULT_SCENARIO)
    p.add_argument(
        "--seconds", type=float, default=20.0, help="CPU seconds per training measurement"
    )
    p.add_argument("--settings", default="default,fast", help=f"comma list of {list(SETTINGS)}")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    names = a.settings.split(",")
    unknown = [s for s in names if s not in SETTINGS]
    if unknown:
        p.error(f"unknown settings {unknown}; known: {list(SETTINGS)}")
    torch.set_num_threads(a.threads)
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / "ivrl_bench_train"
    print(
        f"scenario {a.scenario}, {a.seconds:.0f} s per measurement, torch threads {a.threads}, "
        f"cpus {os.cpu_count()}, load {os.getloadavg()[0]:.2f}"
    )
    w = max(11, *map(len, names))
    print(
        f"  {'setting':<{w}} {'E':>4} {'arena-only/s':>12} {'end-to-end/s':>12} {'e2e/arena':>9} "
        f"{'collect/s':>9} {'update us/step':>14} {'x default':>9}"
    )
    base = None
    for name in names:
        r = train_rate(a.scenario, name, a.seconds, tmp)
        base = r["sps"] if name == "default" else base
        x = f"{r['sps'] / base:>9.2f}" if base else f"{'-':>9}"
        print(
            f"  {name:<{w}} {r['E']:>4} {r['floor']:>12,.0f} {r['sps']:>12,.0f} {r['sps'] / r['floor']:>9.2f} "
            f"{r['collect_sps']:>9,.0f} {r['update_us']:>14.0f} {x}",
            flush=True,
        )
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    line = f"  peak RSS: this process {me:.0f} MiB (the largest of the settings)"
    if "subproc" in names:
        line += f", largest worker {resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024:.0f} MiB"
    print(line + "; per training run: summary.json peak_rss_mib")
    return 0


if __name__ == "__main__":
    sys.exit(main())
