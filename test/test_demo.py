"""The main job's phase logic (``ivrl_ros.nodes.team_demo``, what ``scripts/demo.sh`` runs): its
budgets are checked before anything starts, and end to end on a tiny budget it trains in-process,
warm-starts the team over ROS from that checkpoint, plays exactly its episodes and prints and
writes what it did."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ivrl_ros.nodes import procs, team_demo

pytestmark = pytest.mark.timeout(600)
REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "args, line",
    [
        (["--fast-env-steps", "0"], "--fast-env-steps must be > 0, got 0"),
        (["--ros-episodes", "-3"], "--ros-episodes must be > 0, got -3"),
        (["--eval-episodes", "0"], "--eval-episodes must be > 0, got 0"),
        (["--fast-lr", "0"], "--fast-lr must be > 0, got 0"),
        (["--time-cap", "-1"], "--time-cap must be > 0 seconds, got -1"),
        (["--scenario", "procedural_mele"], "did you mean 'procedural_melee'?"),
        (["--backend", "onnxx"], "invalid choice: 'onnxx'"),  # an option for team, checked here
        (["--no-such-option"], "unrecognized arguments: --no-such-option"),
    ],
)
def test_bad_arguments_are_one_line_before_anything_starts(args, line, tmp_path, capsys):
    run = tmp_path / "demo"
    with pytest.raises(SystemExit) as e:
        team_demo.main(["--run-dir", str(run), *args])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert line in err[-1] and "Traceback" not in "\n".join(err)
    assert not run.exists(), "nothing ran"


def test_last_train_win_weights_the_last_rows_by_their_episodes(tmp_path):
    f = tmp_path / "train.csv"
    rows = [(100, 0.0), (160, 1.0), (220, 0.5), (300, 0.25)]  # (episodes so far, win rate)
    with open(f, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["env_steps", "episodes", "train_win_rate"])
        w.writerows([(1000 * k, e, r) for k, (e, r) in enumerate(rows)])
    # the last 100: rows of 80 (0.25) and 60 (0.5) episodes -> 140 episodes
    assert team_demo.last_train_win(f, last=100) == pytest.approx(
        ((80 * 0.25 + 60 * 0.5) / 140, 140)
    )
    assert team_demo.last_train_win(f, last=1000) == pytest.approx(
        ((60 * 1.0 + 60 * 0.5 + 80 * 0.25) / 300, 300)
    )


@pytest.mark.slow
def test_demo_phases_end_to_end_on_a_tiny_budget(tmp_path):
    run = tmp_path / "demo"
    env = procs.ros_env(procs.unique_domain_id())
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run(
        [sys.executable, "-m", "ivrl_ros.nodes.team_demo", "--run-dir", str(run)]
        + ["--fast-env-steps", "2000", "--eval-episodes", "4", "--ros-episodes", "6"]
        + ["--batch-episodes", "2", "--no-gif", "--no-plot", "--progress-every", "2"],
        env=env,
        cwd=str(REPO),
        capture_output=True,
        text=True,
        timeout=540,
    )
    out = p.stdout
    assert p.returncode == 0, out[-3000:] + p.stderr[-3000:]
    # phase 1: the in-process fast trainer ran its budget (whole batches) and was evaluated
    fast = run / "fast"
    assert (fast / "checkpoint.pt").exists() and (fast / "train.csv").exists()
    with open(fast / "eval.csv", newline="") as f:
        evals = list(csv.DictReader(f))
    assert int(evals[0]["env_steps"]) == 0 and int(evals[-1]["env_steps"]) >= 2000
    best = max(float(r["win_rate"]) for r in evals)
    # phase 2: the team started from best.pt and played exactly its episodes
    ros = run / "ros"
    assert f"warm start {fast / 'best.pt'}" in (ros / "logs" / "trainer.log").read_text()
    with open(ros / "episodes.csv", newline="") as f:
        episodes = list(csv.DictReader(f))
    assert 6 <= len(episodes) <= 7  # the arena may end one more before it is stopped
    assert [int(e["episode"]) for e in episodes][:6] == list(range(6))
    s = json.loads((run / "summary.json").read_text())
    assert s["fast"]["env_steps"] >= 2000 and s["fast"]["scenario"] == "procedural_melee"
    assert s["fast"]["best_win_rate"] == pytest.approx(best)
    assert s["ros"]["episodes"] == len(episodes) and not s["ros"]["time_cap_reached"]
    assert s["ros"]["env_steps"] == sum(int(e["steps"]) for e in episodes)
    won = [e["battle_won"] == "True" for e in episodes]
    assert s["ros"]["win_rate_last"] == pytest.approx(sum(won) / len(won))
    # what it did is printed: both phases, env steps, win rates, folders
    lines = [ln for ln in out.splitlines() if ln.startswith("[demo] ")]
    assert any(ln.startswith("[demo] phase 1, fast trainer") and str(fast) in ln for ln in lines)
    assert any(
        ln.startswith(f"[demo] phase 2, team over ROS from best.pt: {len(episodes)} episodes")
        and str(ros) in ln
        for ln in lines
    )
    assert (
        lines[-1].startswith(
            f"[demo] result: win rate over the last {len(episodes)} episodes over ROS "
            f"{s['ros']['win_rate_last']:.2f}"
        )
        and str(run / "summary.json") in lines[-1]
    )
    assert "greedy win rate" in out and "[team] result:" in out


def test_phase_2_continues_phase_1s_schedules():
    """A warm start restarts the learner's clocks; the demo's overrides put them back."""
    from ivrl_ros.learning.algo_config import algo_with_overrides

    cfg = algo_with_overrides(team_demo.ALGORITHM, [])
    T, W = cfg.entropy_anneal_steps, cfg.needs_warmup_steps
    assert T > 0 and W > 0  # else there is nothing to continue
    assert team_demo.continued_schedule(0.001, 2 * T) == [
        "lr=0.001",
        "entropy_coef=0",
        "entropy_anneal_steps=0",
        "needs_warmup_steps=0",
    ]
    half = team_demo.continued_schedule(0.002, T // 2)
    assert half[:3] == ["lr=0.002", f"entropy_coef={cfg.entropy_coef / 2:.6g}"] + [
        f"entropy_anneal_steps={T - T // 2}"
    ]
    assert half[3] == f"needs_warmup_steps={max(W - T // 2, 0)}"
    cont = algo_with_overrides(team_demo.ALGORITHM, half)  # valid overrides
    assert cont.lr == 0.002
