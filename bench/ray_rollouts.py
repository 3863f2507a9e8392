"""Benchmark: fast-trainer throughput in one process beside Ray rollout workers (issue 10).

    PYTHONPATH=. python bench/ray_rollouts.py [--scenario heterogeneous_melee] [--steps 30000]
        [--workers 1 2]

In one run: the same training (vdac_mix, batch 8, seed 0) for ``--steps`` env steps in this
process and with 1, 2, ... rollout workers on a local Ray instance (one CPU each), first
asynchronous (workers never wait, V-trace), then synchronous (``ray_sync``: the workers share each
batch, on-policy). Prints end-to-end env steps/s and the ratio to the single process, the
learner's update time per batch, each worker's collection rate, the mean policy lag and the
dropped batches, and scaling estimates: asynchronous workers keep the learner busy while
N x (worker rate) < (batch env steps) / (update time); synchronous ones are bounded by Amdahl's
law, (batch env steps) / (collection time / N + update time + the per-batch overhead measured
with the fewest workers).
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ivrl_ros.learning.config import build_train_config  # noqa: E402
from ivrl_ros.learning.train import Trainer  # noqa: E402


def run(
    scenario: str,
    steps: int,
    tmp: Path,
    workers: int | None,
    address: str | None,
    sync: bool = False,
) -> dict:
    name = "inproc" if workers is None else f"ray{workers}{'_sync' if sync else ''}"
    over = [
        f"total_env_steps={steps}",
        "eval_every=100000000",
        "eval_episodes=1",
        "tensorboard=false",
        "progress=false",
        "log_every=2000",
        f"runs_dir={tmp}",
        f"run_name={name}",
    ]
    if workers is not None:
        over += [
            f"ray_address={address}",
            f"ray_workers={workers}",
            f"ray_sync={str(sync).lower()}",
        ]
    cfg = build_train_config(ROOT / "config" / "train.yaml", "vdac_mix", scenario, 0, over)
    trainer = Trainer(cfg)
    t0 = time.perf_counter()
    summary = trainer.train()
    wall = time.perf_counter() - t0
    with open(Path(summary["run_dir"]) / "train.csv") as f:
        rows = list(csv.DictReader(f))
    col = lambda k: np.array([float(r[k]) for r in rows if r.get(k, "") != ""])
    batch_steps = summary["env_steps"] / max(summary["updates"], 1)
    out = {
        "sps": summary["env_steps"] / wall,
        "update_s": float(col("update_s").mean()),
        "batch_steps": batch_steps,
    }
    if workers is not None:
        out.update(lag=float(col("policy_lag").mean()), dropped=int(col("dropped_batches")[-1]))
    else:
        out["collect_s"] = float(col("collect_s").mean())
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="heterogeneous_melee")
    p.add_argument("--steps", type=int, default=30_000)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    a = p.parse_args(argv)
    import ray

    # a local instance on loopback only; the trainers below join it (ray.is_initialized)
    ray.init(
        num_cpus=max(a.workers),
        include_dashboard=False,
        log_to_driver=False,
        _node_ip_address="127.0.0.1",
    )
    address = "auto"
    with tempfile.TemporaryDirectory() as tmp:
        base = run(a.scenario, a.steps, Path(tmp), None, None)
        worker_rate = base["batch_steps"] / base["collect_s"]
        print(f"{a.scenario}, vdac_mix, batch 8, {a.steps} env steps each")
        print(
            f"  {'one process':<19} {base['sps']:7.0f} env steps/s  (1.00x)  update {base['update_s'] * 1e3:.0f} ms "
            f"per batch of {base['batch_steps']:.0f} steps, collection {worker_rate:.0f} steps/s"
        )
        measured = {}
        for sync in (False, True):
            for w in a.workers:
                r = measured[w, sync] = run(a.scenario, a.steps, Path(tmp), w, address, sync)
                label = f"ray {w} worker{'s' if w > 1 else ''}{', sync' if sync else ''}"
                print(
                    f"  {label:<19} {r['sps']:7.0f} env steps/s  "
                    f"({r['sps'] / base['sps']:.2f}x)  update {r['update_s'] * 1e3:.0f} ms, "
                    f"mean policy lag {r['lag']:.2f}, dropped batches {r['dropped']}"
                )
        cap = base["batch_steps"] / base["update_s"]
        print(
            f"  scaling estimate, async: the learner absorbs {cap:.0f} env steps/s (batch / update "
            f"time); one worker collects ~{worker_rate:.0f}/s, so ~{cap / worker_rate:.0f} workers "
            "saturate it (beyond that, raise batch_episodes or the learner's speed)"
        )
        # the per-batch cost a sync worker adds (dispatch, weights, transfer, waiting), measured
        # with the fewest workers: the batch time beyond collection / N + update
        w0 = min(a.workers)
        extra = (
            base["batch_steps"] / measured[w0, True]["sps"]
            - base["collect_s"] / w0
            - measured[w0, True]["update_s"]
        )
        sync_cap = ", ".join(
            f"{n} workers {base['batch_steps'] / (base['collect_s'] / n + base['update_s'] + max(extra, 0.0)):.0f}"
            for n in (2, 4, 8)
        )
        print(
            f"  scaling estimate, sync (collection / N + update + {extra * 1e3:.0f} ms measured "
            f"overhead per batch): {sync_cap} env steps/s, at most {cap:.0f}"
        )
    ray.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
