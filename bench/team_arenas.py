"""Benchmark: episodes per second of the ROS team with 1 and 2 arenas feeding one trainer (issue 10).

    PYTHONPATH=. python bench/team_arenas.py [--scenario heterogeneous_melee] [--duration 90]
        [--arenas 1 2] [--no-trainer]

In one run, for each arena count N: ``team --arenas N`` (N arena_nodes, N x n agent_nodes, one
central_trainer learning from all of them; fresh weights, seed 0) for ``--duration`` seconds.
From the run's episodes.csv it counts the episodes that ended after a warm-up (the first episode
end + ``--warmup`` s: start-up is process launch, not throughput) and prints episodes/s and env
steps/s, the ratio to the first setting, the trainer's updates and dropped episodes, and the
fallback actions (agents too slow for the lockstep time-out). Every process competes for the
same CPUs, so on a machine with few cores the figures show where the team is CPU-bound.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_team(arenas: int, a: argparse.Namespace, tmp: Path) -> dict:
    run_dir = tmp / f"arenas{arenas}"
    cmd = [
        sys.executable,
        "-m",
        "ivrl_ros.nodes.team",
        "--scenario",
        a.scenario,
        "--arenas",
        str(arenas),
        "--duration",
        str(a.duration),
        "--run-dir",
        str(run_dir),
        "--no-gif",
        "--no-plot",
        "--progress-every",
        "30",
    ]
    if a.no_trainer:
        cmd += ["--no-trainer"]
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}  # a fresh domain each
    out = subprocess.run(
        cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=a.duration + 180
    )
    if out.returncode != 0:
        raise SystemExit(
            f"team --arenas {arenas} failed ({out.returncode}):\n{out.stdout[-3000:]}"
            f"\n{out.stderr[-3000:]}"
        )
    with open(run_dir / "episodes.csv") as f:
        eps = list(csv.DictReader(f))
    if not eps:
        raise SystemExit(f"team --arenas {arenas}: no episode finished in {a.duration} s")
    t_first = min(float(e["t"]) for e in eps)
    start = t_first + a.warmup
    counted = [e for e in eps if float(e["t"]) > start]
    end = max(float(e["t"]) for e in eps)
    window = max(end - start, 1e-9)
    metrics = []
    if (run_dir / "metrics.jsonl").exists():
        metrics = [
            json.loads(line)
            for line in (run_dir / "metrics.jsonl").read_text().splitlines()
            if line.strip()
        ]
    last = metrics[-1] if metrics else {}
    return {
        "arenas": arenas,
        "episodes": len(counted),
        "window_s": window,
        "episodes_per_s": len(counted) / window,
        "steps_per_s": sum(int(e["steps"]) for e in counted) / window,
        "by_arena": {
            w or "/": sum(1 for e in counted if e["arena"] == w)
            for w in sorted({e["arena"] for e in eps})
        },
        "fallbacks": sum(int(e["fallbacks"]) for e in eps),
        "updates": int(last.get("updates", 0)),
        "dropped": last.get("dropped", {}),
        "first_episode_s": t_first,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="heterogeneous_melee")
    ap.add_argument("--duration", type=float, default=90.0, help="seconds per setting")
    ap.add_argument(
        "--warmup",
        type=float,
        default=10.0,
        help="seconds after the first episode end before counting",
    )
    ap.add_argument("--arenas", type=int, nargs="+", default=[1, 2])
    ap.add_argument(
        "--no-trainer",
        action="store_true",
        help="agents with their start weights, no central_trainer",
    )
    a = ap.parse_args(argv)
    print(
        f"team with 1..N arenas on {a.scenario}, {a.duration:.0f} s each, "
        f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}",
        flush=True,
    )
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.arenas:
            r = run_team(n, a, Path(tmp))
            rows.append(r)
            base = rows[0]["episodes_per_s"]
            print(
                f"  arenas={n}: {r['episodes_per_s']:.2f} episodes/s ({r['episodes']} in "
                f"{r['window_s']:.0f} s, {r['by_arena']}), {r['steps_per_s']:.0f} env steps/s, "
                f"x{r['episodes_per_s'] / base:.2f} vs arenas={a.arenas[0]}; "
                f"updates {r['updates']}, dropped {r['dropped']}, fallbacks {r['fallbacks']}, "
                f"first episode after {r['first_episode_s']:.0f} s",
                flush=True,
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
