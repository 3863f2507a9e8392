"""Run folders of the fast trainer CLI: one folder holds one run, never overwritten silently.

``ivrl_train`` starts a new run only in a folder that holds none; a folder that does is either
continued (``--resume RUN_DIR``: its config and checkpoint) or replaced (``--force``: the Trainer
deletes the old run's files, :func:`clear_run`, and nothing else in the folder). :func:`find_config` resolves a
relative ``--config`` against the working directory, then against the installed config folder.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from sim.config import ConfigError, did_you_mean
from sim.paths import CONFIG_DIR

from .config import REPO_ROOT

#: what a run writes into its folder (``--force`` deletes exactly these)
RUN_FILES = (
    "checkpoint.pt",
    "best.pt",
    "train.csv",
    "eval.csv",
    "config.yaml",
    "summary.json",
    "final_eval.json",
    "provenance.json",
    "provenance_resume.json",
    "learning_curve.png",
    "needs_weights.png",
    "row.json",
)
#: a folder holding any of these holds a run
RUN_MARKERS = ("checkpoint.pt", "best.pt", "eval.csv", "train.csv", "summary.json", "config.yaml")
TB_DIR = "tb"


class RunExistsError(ConfigError):
    """A new run was asked for in a folder that already holds one."""


def describe_run(run_dir: Path) -> str | None:
    """What run ``run_dir`` holds, in a few words, or None when it holds none."""
    if not any((run_dir / f).exists() for f in RUN_MARKERS):
        return None
    try:
        s = json.loads((run_dir / "summary.json").read_text())
        return (
            f"a finished run of {s['env_steps']} env steps, "
            f"best greedy win rate {float(s['best_win_rate']):.2f}"
        )
    except (OSError, ValueError, KeyError, TypeError):
        pass
    if (run_dir / "checkpoint.pt").exists():
        return "an unfinished run with a checkpoint"
    return "the files of an earlier run"


def check_new_run(run_dir: Path, force: bool) -> None:
    """A new run may start in ``run_dir``: it holds no run, or ``force`` is set (the Trainer then
    replaces it). Raises :class:`RunExistsError` naming ``--resume`` and ``--force``."""
    what = describe_run(run_dir)
    if what is not None and not force:
        raise RunExistsError(
            f"run folder {run_dir} already holds {what}; continue it with --resume {run_dir}, "
            "replace it with --force, or start another with --run-dir DIR (or --set run_name=NAME)"
        )


def clear_run(run_dir: Path) -> None:
    """Delete the files a run wrote into ``run_dir`` (RUN_FILES and its TensorBoard events)."""
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)
    tb = run_dir / TB_DIR
    if tb.is_dir():
        for ev in tb.glob("events.out.tfevents.*"):
            ev.unlink()
        if not any(tb.iterdir()):
            tb.rmdir()


def check_resume(run_dir: Path) -> None:
    """``--resume RUN_DIR`` needs the folder's config.yaml and checkpoint.pt."""
    if not run_dir.is_dir():
        raise ConfigError(f"--resume {run_dir}: no such run folder")
    for name in ("config.yaml", "checkpoint.pt"):
        if not (run_dir / name).exists():
            raise ConfigError(
                f"--resume {run_dir}: no {name} there (not a run folder, or the run stopped "
                "before its first checkpoint: start it again with --force)"
            )


def config_dirs() -> list[Path]:
    """Where a relative ``--config`` is looked for after the working directory."""
    dirs = [CONFIG_DIR]
    share = os.environ.get("IVRL_ROS_SHARE")
    if share and Path(share, "config") != CONFIG_DIR:
        dirs.append(Path(share, "config"))
    return dirs


def find_config(path: str | Path) -> Path:
    """A ``--config`` file: as given (absolute, or relative to the working directory), else
    relative to the installed config folder (``config/train_fast.yaml`` and ``train_fast.yaml``
    both name ``<share>/ivrl_ros/config/train_fast.yaml``). Raises ConfigError with the files
    there."""
    p = Path(path)
    if p.is_file():
        return p
    if not p.is_absolute():
        tail = Path(*p.parts[1:]) if len(p.parts) > 1 and p.parts[0] == "config" else p
        for d in config_dirs():
            for c in (d / p, d / tail):
                if c.is_file():
                    return c
    if p.is_dir():
        raise ConfigError(f"--config {path}: a folder, not a YAML file")
    known = sorted(q.name for q in CONFIG_DIR.glob("train*.yaml"))
    raise ConfigError(
        f"--config {path}: no such file here or in {CONFIG_DIR}{did_you_mean(p.name, known)}; "
        f"training configs there: {', '.join(known)}"
    )


def peak_rss_mib() -> float:
    """Peak resident memory of this process so far (MiB; Linux ru_maxrss is in KiB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo), or the platform's processor string."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def provenance() -> dict[str, Any]:
    """Which code and machine produced a run: git commit, whether sim/ or config/ had local
    changes, and the CPU with the vector unit torch dispatches to. The same seed and code give
    the same run bit for bit on one machine, but float rounding can differ between CPUs, so a
    run that does not replicate elsewhere can be told apart from a code change."""
    import platform
    import subprocess

    import torch

    def git(*a):
        try:
            return subprocess.run(
                ["git", *a], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10
            ).stdout.strip()
        except Exception:  # no git / not a checkout
            return ""

    return {
        "commit": git("rev-parse", "HEAD"),
        "dirty": git("status", "--porcelain", "sim", "config", "ivrl_ros/learning").splitlines(),
        "argv": sys.argv,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "cpu": _cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
