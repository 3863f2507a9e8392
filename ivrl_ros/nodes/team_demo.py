"""The main job (``scripts/demo.sh``): two phases with fixed budgets, so what it learns does not
depend on the machine's speed (a slower machine takes longer; it does not learn less).

    python -m ivrl_ros.nodes.team_demo                      # the defaults below
    python -m ivrl_ros.nodes.team_demo --fast-env-steps 200000 --ros-episodes 300 --backend onnx

1. **fast trainer, in-process** (``ivrl_train`` with ``config/train_fast.yaml``: one batched
   ``sim.VecEnv``, ~10x the ROS graph's env steps/s) for ``--fast-env-steps`` env steps, with
   :data:`EVALS` greedy evaluations on fresh episodes; prints them and leaves its run folder in
   ``<run-dir>/fast``;
2. **the team over ROS** (``team``: arena_node + one agent_node per robot + central_trainer)
   warm-started from phase 1's best greedy policy (``best.pt``, ``--init-checkpoint``; phase 1's
   step size, its entropy anneal and needs warm-up continued where they were), learning on for
   ``--ros-episodes`` episodes (sampled actions, as in training) on fresh episode seeds (run
   seed + 1); its run folder is ``<run-dir>/ros``. The result is the win rate over its last 100
   episodes.

Every argument, the ones passed on to ``team`` included, is checked before phase 1 starts (one
line, exit code 2). The summary (phases, env steps, win rates, wall time, folders) is printed at the
end and written to ``<run-dir>/summary.json``. ``--time-cap`` only guards against a stalled graph:
reaching it is reported as such, never taken as the budget.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

from ivrl_ros.nodes import team_checks
from ivrl_ros.nodes.team_options import build_parser as team_parser

#: what phase 1 trains; lr and budget measured in studies/demo/README.md
FAST_CONFIG = "config/train_fast.yaml"
ALGORITHM = "ivdac_mix_fast"
FAST_LR = 0.001
SCENARIO = "procedural_melee"
FAST_ENV_STEPS = 600_000
ROS_EPISODES = 150
#: phase 2's learning: the fast setting's step size, an update every 8 episodes
ROS_BATCH_EPISODES = 8
EVAL_EPISODES = 100
#: greedy evaluations in phase 1 (and one at 0); phase 2 starts from the best (best.pt): the
#: training curve dips at this step size, and the next policy is not always the better one
EVALS = 6
LAST = 100  # the main job's figure: win rate over the last LAST episodes


def build_parser() -> argparse.ArgumentParser:
    """The demo's own options; any other option is passed on to ``team`` (checked first)."""
    ap = argparse.ArgumentParser(
        prog="team_demo",
        description="the main job: the fast trainer in-process for a fixed number of env steps, "
        "then the team over ROS from its best policy for a fixed number of episodes. Other "
        "options (e.g. --backend onnx, --record, --no-gif) go to team.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    ap.add_argument("--scenario", default=SCENARIO, help="scenario of both phases")
    ap.add_argument(
        "--seed", type=int, default=0, help="phase 1's run seed; phase 2 plays seed + 1"
    )
    ap.add_argument(
        "--fast-env-steps",
        type=int,
        default=FAST_ENV_STEPS,
        help="phase 1's budget: env steps of the in-process fast trainer (> 0)",
    )
    ap.add_argument(
        "--ros-episodes",
        type=int,
        default=ROS_EPISODES,
        help="phase 2's budget: episodes the team plays (and learns from) over ROS (> 0)",
    )
    ap.add_argument(
        "--fast-lr", type=float, default=FAST_LR, help="step size of both phases (algo lr)"
    )
    ap.add_argument(
        "--eval-episodes",
        type=int,
        default=EVAL_EPISODES,
        help=f"fresh episodes per greedy evaluation in phase 1 ({EVALS} of them, and one at 0; > 0)",
    )
    ap.add_argument(
        "--run-dir",
        default="runs/team_demo",
        help="<run-dir>/fast (phase 1), <run-dir>/ros (phase 2), <run-dir>/summary.json; "
        "a previous demo's files there are replaced",
    )
    ap.add_argument(
        "--time-cap",
        type=float,
        default=1200.0,
        help="seconds after which phase 2 is stopped even if its episodes are not played "
        "(a stalled graph; reported as such)",
    )
    return ap


def parse(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """(demo options, phase 2's ``team`` argv); a bad value: one line and exit code 2."""
    a, rest = build_parser().parse_known_args(argv)
    problems = [
        (a.fast_env_steps <= 0, f"--fast-env-steps must be > 0, got {a.fast_env_steps}"),
        (a.ros_episodes <= 0, f"--ros-episodes must be > 0, got {a.ros_episodes}"),
        (a.eval_episodes <= 0, f"--eval-episodes must be > 0, got {a.eval_episodes}"),
        (not a.fast_lr > 0, f"--fast-lr must be > 0, got {a.fast_lr:g}"),
        (not a.time_cap > 0, f"--time-cap must be > 0 seconds, got {a.time_cap:g}"),
        (a.seed < 0, f"--seed must be >= 0, got {a.seed}"),
    ]
    for bad, line in problems:
        if bad:
            print(f"team_demo: error: {line}", file=sys.stderr, flush=True)
            raise SystemExit(team_checks.USAGE)
    run = Path(a.run_dir)
    team_argv = [
        "--scenario",
        a.scenario,
        "--seed",
        str(a.seed + 1),
        "--algorithm",
        ALGORITHM,
        "--init-checkpoint",
        str(run / "fast" / "best.pt"),
        "--algo-overrides",
        " ".join(continued_schedule(a.fast_lr, a.fast_env_steps)),
        "--batch-episodes",
        str(ROS_BATCH_EPISODES),
        "--episodes",
        str(a.ros_episodes),
        "--duration",
        f"{a.time_cap:g}",
        "--run-dir",
        str(run / "ros"),
        *rest,  # the user's team options come last: they win
    ]
    ta = team_parser().parse_args(team_argv)  # an unknown option exits 2 here, as team does
    team_checks.checked_or_exit(ta)
    return a, team_argv


def continued_schedule(lr: float, done_steps: int) -> list[str]:
    """Phase 2's algorithm overrides: phase 1's step size, and its schedules continued where phase
    1 left them after ``done_steps`` env steps (a warm start restarts the learner's clocks: the
    entropy bonus would come back and the needs objective pause for its warm-up)."""
    from ivrl_ros.learning.algo_config import algo_with_overrides

    cfg = algo_with_overrides(ALGORITHM, [f"lr={lr:g}"])
    out = [f"lr={lr:g}"]
    anneal = int(getattr(cfg, "entropy_anneal_steps", 0))
    if anneal > 0:  # linear to 0 over `anneal` steps: the same line from done_steps on
        coef = cfg.entropy_coef * max(0.0, 1.0 - done_steps / anneal)
        out += [f"entropy_coef={coef:.6g}", f"entropy_anneal_steps={max(anneal - done_steps, 0)}"]
    warmup = int(getattr(cfg, "needs_warmup_steps", 0))
    if warmup > 0:
        out.append(f"needs_warmup_steps={max(warmup - done_steps, 0)}")
    return out


def fast_phase(a: argparse.Namespace) -> dict:
    """Phase 1: ``ivrl_train`` in-process; -> its summary plus the last training episodes' win
    rate (sampled actions). Exits with ivrl_train's code if it fails."""
    from ivrl_ros.learning import train_cli

    run = Path(a.run_dir) / "fast"
    sets = {
        "total_env_steps": a.fast_env_steps,
        "algo.lr": a.fast_lr,
        "eval_every": max(a.fast_env_steps // EVALS, 1),
        "eval_episodes": a.eval_episodes,
        "checkpoint_every": a.fast_env_steps,
        "log_every": min(5000, a.fast_env_steps),  # a train.csv row per ~90 episodes
        "tensorboard": "false",
    }
    argv = ["--config", FAST_CONFIG, "--algo", ALGORITHM, "--scenario", a.scenario]
    argv += ["--seed", str(a.seed), "--run-dir", str(run), "--force"]
    argv += [arg for k, v in sets.items() for arg in ("--set", f"{k}={v}")]
    t0 = time.monotonic()
    rc = train_cli.main(argv)
    if rc != 0:
        raise SystemExit(rc)
    summary = json.loads((run / "summary.json").read_text())
    summary["wall_s"] = round(time.monotonic() - t0, 1)
    summary["train_win_rate_last"], summary["train_episodes_last"] = last_train_win(
        run / "train.csv"
    )
    summary["run_dir"] = str(run)
    summary["eval_episodes"] = a.eval_episodes
    summary["best_at"] = best_eval_step(run / "eval.csv")
    return summary


def best_eval_step(eval_csv: Path) -> int:
    """Env steps of the first greedy evaluation with the highest win rate: where best.pt was
    saved (ivrl_train keeps the first of equals)."""
    with open(eval_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    best = max(float(r["win_rate"]) for r in rows)
    return next(int(r["env_steps"]) for r in rows if float(r["win_rate"]) == best)


def last_train_win(train_csv: Path, last: int = LAST) -> tuple[float, int]:
    """Win rate (sampled actions) of the fast run's last ``>= last`` training episodes, from the
    last rows of ``train.csv`` (each row covers the episodes since the row before); -> (rate,
    episodes)."""
    if not train_csv.exists():
        return float("nan"), 0
    with open(train_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return float("nan"), 0
    won = n = 0.0
    for k in range(len(rows) - 1, -1, -1):
        before = int(rows[k - 1]["episodes"]) if k > 0 else 0
        eps = int(rows[k]["episodes"]) - before
        won += float(rows[k]["train_win_rate"]) * eps
        n += eps
        if n >= last:
            break
    return (won / n if n else float("nan")), int(n)


def ros_phase(team_argv: list[str]) -> dict:
    """Phase 2: ``team`` with ``team_argv`` (checked by :func:`parse`); -> its exit code and
    what its episodes show."""
    from ivrl_ros.nodes.team import Team

    ta = team_parser().parse_args(team_argv)
    t0 = time.monotonic()
    team = Team(ta)
    rc = team.main()
    wall = time.monotonic() - t0
    episodes = team.episodes
    won = [bool(e["battle_won"]) for e in episodes]
    tail = won[-LAST:]
    steps = sum(int(e["steps"]) for e in episodes)
    last_t = max((float(e["t"]) for e in episodes), default=0.0)
    return {
        "exit_code": rc,
        "episodes": len(episodes),
        "episodes_wanted": ta.episodes,
        "env_steps": steps,
        "win_rate_last": sum(tail) / len(tail) if tail else float("nan"),
        "episodes_last": len(tail),
        "win_rate_all": sum(won) / len(won) if won else float("nan"),
        "steps_per_s": round(steps / last_t, 1) if last_t > 0 else 0.0,
        "wall_s": round(wall, 1),
        "time_cap_reached": len(episodes) < ta.episodes,
        "run_dir": ta.run_dir,
    }


def summary_lines(fast: dict, ros: dict, total_s: float, out: Path) -> list[str]:
    """What the demo did, one line per phase and one for the whole."""
    ev = fast.get("final_eval", {})
    lines = [
        f"[demo] phase 1, fast trainer in-process ({fast['algo']}, {fast['scenario']}, seed "
        f"{fast['seed']}): {fast['env_steps']} env steps, {fast['episodes']} episodes, "
        f"{fast['updates']} updates in {fast['wall_s']:.0f} s "
        f"({fast['env_steps'] / max(fast['wall_s'], 1e-9):.0f} env steps/s); training win rate "
        f"(sampled) over its last {fast['train_episodes_last']} episodes "
        f"{fast['train_win_rate_last']:.2f}; greedy win rate over {fast['eval_episodes']} fresh "
        f"episodes: final {ev.get('win_rate', float('nan')):.2f}, best "
        f"{fast['best_win_rate']:.2f} at {fast['best_at']} env steps (best.pt); run folder "
        f"{fast['run_dir']}",
        f"[demo] phase 2, team over ROS from best.pt: {ros['episodes']} episodes, "
        f"{ros['env_steps']} env steps in {ros['wall_s']:.0f} s ({ros['steps_per_s']:.0f} "
        f"lockstep steps/s); win rate (sampled, learning on) over the last {ros['episodes_last']} "
        f"episodes {ros['win_rate_last']:.2f} (all: {ros['win_rate_all']:.2f}); run folder "
        f"{ros['run_dir']}",
    ]
    if ros["time_cap_reached"]:
        lines.append(
            f"[demo] phase 2 stopped at the time cap with {ros['episodes']} of its "
            f"{ros['episodes_wanted']} episodes (a stalled or very slow graph: see "
            f"{ros['run_dir']}/logs)"
        )
    lines.append(
        f"[demo] result: win rate over the last {ros['episodes_last']} episodes over ROS "
        f"{ros['win_rate_last']:.2f}; {fast['env_steps'] + ros['env_steps']} env steps in all, "
        f"{total_s / 60:.1f} min; summary in {out}"
    )
    return lines


def main(argv: list[str] | None = None) -> int:
    """``python -m ivrl_ros.nodes.team_demo``: both phases, then the summary; team's exit code."""
    a, team_argv = parse(sys.argv[1:] if argv is None else list(argv))
    t0 = time.monotonic()
    print(
        f"[demo] phase 1: {ALGORITHM} on {a.scenario}, {a.fast_env_steps} env steps in-process "
        f"(the fast trainer), then phase 2: the team over ROS from its best policy for "
        f"{a.ros_episodes} episodes; everything under {a.run_dir}",
        flush=True,
    )
    fast = fast_phase(a)
    print(f"[demo] phase 1 done in {fast['wall_s']:.0f} s; phase 2: team {' '.join(team_argv)}")
    sys.stdout.flush()
    ros = ros_phase(team_argv)
    total = time.monotonic() - t0
    out = Path(a.run_dir) / "summary.json"
    out.write_text(
        json.dumps({"fast": fast, "ros": ros, "total_s": round(total, 1)}, indent=2) + "\n"
    )
    for line in summary_lines(fast, ros, total, out):
        print(line, flush=True)
    return int(ros["exit_code"])


if __name__ == "__main__":
    raise SystemExit(main())
