#!/usr/bin/env python3
"""Train several algorithms x seeds on one scenario, then write the comparison table and plot.

    PYTHONPATH=. python scripts/train_compare.py --scenario homogeneous_long_range \
        --algos ivdac_mix ivdac_sum vdac_mix --seeds 0 1 2 --steps 500000 --parallel 2

Each run is ``python -m ivrl_ros.learning.train`` in its own (niced, 1-thread) process, at most
``--parallel`` at a time, logging to ``runs/<tag>/logs/``. Finished runs are skipped (their
``summary.json`` reaches ``--steps``), so the script can be re-run after an interruption, and an
unfinished run (or one finished with a smaller budget) is resumed from its checkpoint. Results: ``docs/results/<scenario>.{md,csv}`` and
``docs/img/<scenario>_win_rate.png`` (median over seeds, band min..max). ``--reeval N`` also
re-evaluates every finished run's final checkpoint on N greedy episodes (``final_eval.json``, what
the tables report) and the tables are rewritten after every finished job, so result rows can be
committed as they come.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="homogeneous_long_range")
    p.add_argument("--algos", nargs="+", default=["ivdac_mix", "ivdac_sum", "vdac_mix"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=500_000)
    p.add_argument("--parallel", type=int, default=2)
    p.add_argument("--tag", default="compare")
    p.add_argument("--set", dest="overrides", action="append", default=[])
    p.add_argument(
        "--config", default=None, help="training YAML for every run (default: config/train.yaml)"
    )
    p.add_argument(
        "--results-name", default=None, help="basename of the docs/results and docs/img files"
    )
    p.add_argument("--report-only", action="store_true")
    p.add_argument(
        "--reeval",
        type=int,
        default=0,
        metavar="EPISODES",
        help="re-evaluate each finished run on this many greedy episodes (0: off)",
    )
    a = p.parse_args(argv)

    runs_dir = ROOT / "runs" / a.tag
    logs = runs_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    env = dict(
        os.environ,
        PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        OMP_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
    )
    jobs = []
    for seed in a.seeds:
        for algo in a.algos:
            name = f"{algo}_{a.scenario}_s{seed}"
            run = runs_dir / name
            if (run / "summary.json").exists():
                if json.loads((run / "summary.json").read_text()).get("env_steps", 0) >= a.steps:
                    if a.reeval and not _reevaluated(run, a.reeval):
                        jobs.append((f"{name}_reeval", _reeval_cmd(run, a.reeval)))
                    continue  # finished with this budget; a larger --steps resumes it
            cmd = [
                sys.executable,
                "-m",
                "ivrl_ros.learning.train",
                "--algo",
                algo,
                "--scenario",
                a.scenario,
                "--seed",
                str(seed),
                "--set",
                f"total_env_steps={a.steps}",
                "--set",
                f"runs_dir={runs_dir}",
                "--set",
                f"run_name={name}",
            ]
            if a.config:
                cmd += ["--config", a.config]
            for o in a.overrides:
                cmd += ["--set", o]
            if (run / "checkpoint.pt").exists():
                cmd = [
                    sys.executable,
                    "-m",
                    "ivrl_ros.learning.train",
                    "--resume",
                    str(run),
                    "--set",
                    f"total_env_steps={a.steps}",
                ]
            jobs.append((name, ["nice", "-n", "10"] + cmd))
    running: list[tuple[str, subprocess.Popen, float]] = []
    while (jobs or running) and not a.report_only:
        while jobs and len(running) < a.parallel:
            name, cmd = jobs.pop(0)
            print(f"start {name}: {' '.join(cmd[3:])}", flush=True)
            f = open(logs / f"{name}.log", "a")
            running.append(
                (
                    name,
                    subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT),
                    time.time(),
                )
            )
        time.sleep(2)
        for item in list(running):
            name, proc, t0 = item
            if proc.poll() is not None:
                print(f"done  {name}: rc {proc.returncode}, {time.time() - t0:.0f} s", flush=True)
                running.remove(item)
                if proc.returncode == 0 and a.reeval and not name.endswith("_reeval"):
                    jobs.insert(0, (f"{name}_reeval", _reeval_cmd(runs_dir / name, a.reeval)))
                write_report(a, runs_dir)
    return write_report(a, runs_dir)


def _reeval_cmd(run: Path, episodes: int) -> list[str]:
    return [
        "nice",
        "-n",
        "10",
        sys.executable,
        "-m",
        "ivrl_ros.learning.evaluate",
        str(run),
        "--episodes",
        str(episodes),
        "--seed",
        "777",
        "--write",
    ]


def _reevaluated(run: Path, episodes: int) -> bool:
    """final_eval.json exists for this checkpoint's policy version and episode count."""
    fe, ck = run / "final_eval.json", run / "summary.json"
    if not fe.exists():
        return False
    ev, summary = json.loads(fe.read_text()), json.loads(ck.read_text())
    return ev.get("episodes") == episodes and ev.get("policy_version") == summary.get("updates")


def write_report(a: argparse.Namespace, runs_dir: Path) -> int:
    """docs/results/<base>.{csv,md} and docs/img/<base>_win_rate.png from the runs so far."""
    base = a.results_name or a.scenario
    dirs = sorted(
        str(d) for d in runs_dir.glob(f"*_{a.scenario}_s*") if (d / "summary.json").exists()
    )
    cmdline = (
        "PYTHONPATH=. python scripts/train_compare.py --scenario "
        + a.scenario
        + " --algos "
        + " ".join(a.algos)
        + " --seeds "
        + " ".join(map(str, a.seeds))
        + f" --steps {a.steps}"
        + "".join(f" --set {o}" for o in a.overrides)
        + (f" --tag {a.tag}" if a.tag != "compare" else "")
        + (f" --reeval {a.reeval}" if a.reeval else "")
    )
    if not dirs:
        return 0
    from ivrl_ros.learning import report

    return report.main(
        dirs
        + [
            "--csv",
            str(ROOT / "docs" / "results" / f"{base}.csv"),
            "--md",
            str(ROOT / "docs" / "results" / f"{base}.md"),
            "--plot",
            str(ROOT / "docs" / "img" / f"{base}_win_rate.png"),
            "--title",
            f"{a.scenario}: greedy win rate",
            "--command",
            cmdline,
        ]
    )


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
