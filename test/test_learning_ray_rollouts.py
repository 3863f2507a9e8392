"""ivrl_train --ray: two rollout workers on a local Ray head feed the learner, which corrects
their policy lag with V-trace (or, --ray-sync, share each batch on-policy); a short run learns
(beats random play) and logs the lags."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest
from ray_cluster import local_ray_head
from test_learning_slow import random_policy_metrics

pytestmark = pytest.mark.timeout(600)


@pytest.mark.parametrize("sync", [False, True], ids=["async", "sync"])
@pytest.mark.slow
def test_two_ray_workers_learn_homogeneous_long_range(tmp_path, sync):
    pytest.importorskip("ray")
    run = tmp_path / "run"
    with local_ray_head(num_cpus=2) as (address, env):
        cmd = [
            sys.executable,
            "-m",
            "ivrl_ros.learning.train",
            "--algo",
            "vdac_mix",
            "--scenario",
            "homogeneous_long_range",
            "--ray",
            address,
            "--workers",
            "2",
            "--run-dir",
            str(run),
            "--set",
            "total_env_steps=20000",
            "--set",
            "eval_every=1000000",
            "--set",
            "log_every=1000",
            "--set",
            "tensorboard=false",
            "--set",
            "progress=false",
        ]
        out = subprocess.run(
            cmd + (["--ray-sync"] if sync else []),
            env=env,
            capture_output=True,
            text=True,
            timeout=500,
        )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    with open(run / "eval.csv") as f:
        final = list(csv.DictReader(f))[-1]
    with open(run / "train.csv") as f:
        rows = list(csv.DictReader(f))
    rand_win, _ = random_policy_metrics()
    assert float(final["win_rate"]) >= rand_win + 0.3, final
    lags = [float(r["policy_lag"]) for r in rows]
    if sync:
        # every update is on one whole batch (8 episodes, 4 from each worker) of the newest policy
        assert max(lags) == 0.0
        assert [int(r["episodes"]) for r in rows][-1] == 8 * int(rows[-1]["updates"])
        return
    assert max(lags) >= 0.5  # the workers did act with older policies (the corrected case)
    # batches beyond max_policy_lag (4) are dropped: rare with 2 workers (2-3 of ~130 under load)
    dropped, updates = float(rows[-1]["dropped_batches"]), float(rows[-1]["updates"])
    assert dropped <= 0.05 * (updates + dropped), (dropped, updates)


@pytest.mark.slow
def test_one_sync_worker_reproduces_the_single_process_run(tmp_path):
    # ray_sync is the single-process algorithm with collection moved to workers: with one worker
    # (sampling from the trainer's seed) every batch, update and weight is the same, up to float
    # rounding (the batch arrives as fresh contiguous arrays, not views of the arenas' buffer)
    pytest.importorskip("ray")
    import torch

    from ivrl_ros.learning.acting import Actor

    base = [
        sys.executable,
        "-m",
        "ivrl_ros.learning.train",
        "--algo",
        "vdac_mix",
        "--scenario",
        "homogeneous_long_range",
        "--set",
        "total_env_steps=3000",
        "--set",
        "eval_every=1000000",
        "--set",
        "eval_episodes=4",
        "--set",
        "log_every=500",
        "--set",
        "tensorboard=false",
        "--set",
        "progress=false",
    ]
    with local_ray_head(num_cpus=1) as (address, env):
        runs = {}
        for name, extra in (
            ("inproc", []),
            ("sync", ["--ray", address, "--workers", "1", "--ray-sync"]),
        ):
            runs[name] = tmp_path / name
            out = subprocess.run(
                base + ["--run-dir", str(runs[name])] + extra,
                env=env,
                capture_output=True,
                text=True,
                timeout=300,
            )
            assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    rows = {}
    for name, run in runs.items():
        with open(run / "train.csv") as f:
            rows[name] = list(csv.DictReader(f))
    learned = (
        "env_steps",
        "episodes",
        "updates",
        "loss",
        "policy",
        "critic",
        "entropy",
        "train_win_rate",
    )
    assert len(rows["inproc"]) == len(rows["sync"]) > 3
    for a, b in zip(rows["inproc"], rows["sync"]):
        assert [a[k] for k in learned[:3]] == [b[k] for k in learned[:3]]  # the same episodes
        assert [float(a[k]) for k in learned[3:]] == pytest.approx(
            [float(b[k]) for k in learned[3:]], rel=1e-4, abs=1e-5
        )
    w = [Actor.from_checkpoint(run / "checkpoint.pt").state_dict() for run in runs.values()]
    for k in w[0]:
        torch.testing.assert_close(w[0][k], w[1][k], rtol=1e-4, atol=1e-5)
