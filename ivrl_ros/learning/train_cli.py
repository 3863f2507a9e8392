"""The ``ivrl_train`` command line: flags, run-folder rules, one-line errors (exit 2).

A run folder holds one run and is never overwritten: a new run into a folder that holds one is
refused, naming ``--resume`` (continue it) and ``--force`` (replace it). The run folder is
printed at the start and at the end. ``python -m ivrl_ros.learning.train`` runs :func:`main`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

import sim
from sim.config import ConfigError, apply_overrides, from_dict, load_yaml

from . import checkpoint as ckpt
from . import envs, run_folder, train
from .config import CONFIG_DIR, TrainConfig, build_train_config, list_choices, to_dict
from .train import Trainer, default_run_dir
from .training_state import TrainingCounters

DESCRIPTION = (train.__doc__ or "").split("\n\n")[0]

#: (field, what it is) of the TrainConfig fields set most, for --help
COMMON_FIELDS = (
    ("total_env_steps", "training budget in env (team) steps"),
    ("eval_every", "greedy evaluation every this many env steps"),
    ("eval_episodes", "episodes per greedy evaluation"),
    ("batch_episodes", "episodes collected per batch (one arena each)"),
    ("checkpoint_every", "checkpoint.pt every this many env steps (and at the end)"),
    ("log_every", "train.csv row every this many env steps"),
    ("vec_mode", "inproc | subproc | batched (how the arenas are stepped)"),
    ("max_wall_minutes", "stop after this much wall time (null: no limit)"),
    ("stop_win_rate", "stop once a greedy evaluation reaches it (null: full budget)"),
    ("runs_dir", "parent folder of run folders (relative to the working directory)"),
    ("run_name", "run folder name (null: <algo>_<scenario>_s<seed>)"),
    ("tensorboard", "also write TensorBoard events under tb/"),
    ("progress", "print a progress line every 10 s"),
)


def help_epilog() -> str:
    """The --help epilog: the config fields a user sets most, with train.yaml's values."""
    try:
        values = {**to_dict(TrainConfig()), **load_yaml(CONFIG_DIR / "train.yaml")}
    except (OSError, ConfigError, yaml.YAMLError):
        values = to_dict(TrainConfig())
    lines = ["config fields (--set FIELD=VALUE, the value in YAML; train.yaml's value shown):"]
    for name, what in COMMON_FIELDS:
        value = values.get(name)
        value = (
            "null" if value is None else str(value).lower() if isinstance(value, bool) else value
        )
        lines.append(f"  {name:<17} {str(value):<8} {what}")
    lines += [
        "  algo.FIELD        an algorithm field (config/algorithms/<algo>.yaml), e.g.",
        "                    --set algo.lr=1e-3 --set algo.model.hidden=32",
        "  env_overrides.KEY a scenario keyword for sim.make_env, e.g. env_overrides.episode_limit=40",
        "every field: TrainConfig in ivrl_ros/learning/config.py, each learner's algorithm "
        "fields in algo_config.py; --list: the algorithms and scenarios",
        "",
        "run folders: one run per folder, never overwritten. A second run into a folder that holds",
        "one is refused: continue it with --resume RUN_DIR (a larger budget: --set",
        "total_env_steps=N), replace it with --force, or pick another folder (--run-dir, --set",
        "run_name=NAME). The run folder is printed at the start and at the end.",
        "",
        "example: ivrl_train --algo vdac_mix --scenario heterogeneous_melee --seed 1 \\",
        "           --set total_env_steps=200000 --set algo.lr=1e-3",
    ]
    return "\n".join(lines)


def parse_args(argv=None) -> argparse.Namespace:
    """ivrl_train's command line."""
    p = argparse.ArgumentParser(
        prog="ivrl_train",
        description=DESCRIPTION,
        epilog=help_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--config",
        default=str(CONFIG_DIR / "train.yaml"),
        help="training YAML (a TrainConfig); a relative path is looked for in the working "
        "directory, then in the installed config folder, e.g. config/train_fast.yaml "
        "(default: config/train.yaml)",
    )
    p.add_argument(
        "--algo",
        default=None,
        help="algorithm file name in config/algorithms/, e.g. ivdac_mix (default: the config's)",
    )
    p.add_argument(
        "--scenario", default=None, help=f"one of {list(sim.SCENARIOS)} (default: the config's)"
    )
    p.add_argument(
        "--env",
        default=None,
        metavar="MODULE:FUNCTION",
        help="train on your own SMAC-style env instead: FUNCTION(seed=..., **env_overrides) "
        "in MODULE returns it (docs/interfaces.md, 'Your own environment')",
    )
    p.add_argument("--seed", type=int, default=None, help="run seed (default: the config's)")
    p.add_argument("--list", action="store_true", help="list the algorithms and scenarios; exit")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a config field (below), e.g. --set total_env_steps=200000 "
        "--set algo.lr=1e-3",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR from its checkpoint, with its config.yaml (--set may "
        "change fields, e.g. raise total_env_steps)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="start anew in a run folder that holds a run, deleting that run's files",
    )
    p.add_argument(
        "--run-dir", default=None, help="run folder (default: <runs_dir>/<run_name>, see below)"
    )
    p.add_argument(
        "--ray",
        default=None,
        metavar="auto|ADDRESS",
        help="collect episodes with rollout workers on a Ray cluster (ray_address)",
    )
    p.add_argument("--workers", type=int, default=None, help="Ray rollout workers (ray_workers)")
    p.add_argument(
        "--ray-sync",
        action="store_true",
        help="Ray workers share each batch and act with the newest weights (ray_sync)",
    )
    return p.parse_args(argv)


def build_trainer(args: argparse.Namespace) -> Trainer:
    """The Trainer the command line asks for; a run folder that holds a run is refused unless
    ``--resume`` continues it or ``--force`` replaces it (ConfigError, CheckpointError)."""
    ray_over = (
        ([f"ray_address={args.ray}"] if args.ray else [])
        + ([f"ray_workers={args.workers}"] if args.workers else [])
        + (["ray_sync=true"] if args.ray_sync else [])
    )
    if args.resume:
        given = [f for f in ("algo", "scenario", "env", "seed", "run_dir") if getattr(args, f)]
        if args.force or given:
            flags = ["--force"] if args.force else []
            flags += ["--" + f.replace("_", "-") for f in given]
            raise ConfigError(
                f"--resume continues a run with its own config.yaml: drop {', '.join(flags)} "
                "(change a field with --set FIELD=VALUE; start anew with --force, no --resume)"
            )
        run_dir = Path(args.resume)
        run_folder.check_resume(run_dir)
        data = load_yaml(run_dir / "config.yaml")
        cfg = from_dict(TrainConfig, apply_overrides(data, ray_over + args.overrides))
        done = TrainingCounters.from_train_state(
            ckpt.load_checkpoint(run_dir / "checkpoint.pt").get("train_state") or {}
        ).env_steps
        if done >= cfg.total_env_steps:
            raise ConfigError(
                f"--resume {run_dir}: the run has trained {done} env steps, its whole budget "
                f"(total_env_steps {cfg.total_env_steps}): raise it, e.g. --set "
                f"total_env_steps={max(2 * done, 1)}"
            )
        return Trainer(cfg, run_dir=run_dir, resume=True)
    if args.env and args.scenario:
        raise ConfigError("give --scenario or --env, not both")
    cfg = build_train_config(
        run_folder.find_config(args.config),
        args.algo,
        args.env or args.scenario,
        args.seed,
        ray_over + args.overrides,
    )
    envs.check_scenario(cfg.scenario)
    run_dir = Path(args.run_dir) if args.run_dir else default_run_dir(cfg)
    run_folder.check_new_run(run_dir, args.force)
    return Trainer(cfg, run_dir=run_dir, replace=args.force)


def one_line(e: BaseException) -> str:
    """An error's message on one line (YAML parser errors span several)."""
    return " ".join(part.strip() for part in str(e).splitlines() if part.strip())


def main(argv=None) -> int:
    """``ivrl_train``: 0 when the run finished, 2 on a configuration error (one line)."""
    args = parse_args(argv)
    if args.list:
        print(list_choices())
        return 0
    errors = (ConfigError, ValueError, ckpt.CheckpointError, OSError, yaml.YAMLError)
    try:
        trainer = build_trainer(args)
    except errors as e:
        print(f"ivrl_train: error: {one_line(e)}", file=sys.stderr)
        return 2
    start = f"resumed at {trainer.env_steps} env steps" if args.resume else "new run"
    print(f"ivrl_train: run folder {trainer.run_dir} ({start})", flush=True)
    try:
        summary = trainer.train()
    except KeyboardInterrupt:
        trainer.close()
        print(
            f"ivrl_train: interrupted; the last checkpoint is in {trainer.run_dir} "
            f"(continue with --resume {trainer.run_dir})",
            file=sys.stderr,
        )
        return 130
    except ConfigError as e:  # e.g. an env of your own that breaks its contract mid-run
        trainer.close()
        print(f"ivrl_train: error: {one_line(e)}", file=sys.stderr)
        return 2
    print(
        f"ivrl_train: run folder {trainer.run_dir}: {summary['env_steps']} env steps, best "
        f"greedy win rate {summary['best_win_rate']:.3f} (best.pt), last policy in "
        "checkpoint.pt, evaluations in eval.csv",
        flush=True,
    )
    return 0
