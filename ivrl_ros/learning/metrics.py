"""Run logs: CSV files (always), TensorBoard events (when the package is installed) and plots."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any


class CSVLog:
    """Append-only CSV with a fixed header (taken from the first row, or the existing file)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.fields: list[str] | None = None
        if self.path.exists() and self.path.stat().st_size:
            with open(self.path, newline="") as f:
                self.fields = next(csv.reader(f), None)

    def write(self, row: dict[str, Any]) -> None:
        new = self.fields is None
        if new:
            self.fields = list(row)
        with open(self.path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)
            f.flush()

    def truncate_after(self, env_steps: int) -> None:
        """On --resume: drop rows logged after the checkpoint's env_steps."""
        rows = read_csv(self.path)
        if not rows:
            return
        keep = [r for r in rows if float(r.get("env_steps", 0)) <= env_steps]
        tmp = self.path.with_suffix(".tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields)
            w.writeheader()
            w.writerows(keep)
        os.replace(tmp, self.path)


def read_csv(path: str | Path) -> list[dict[str, str]]:
    p = Path(path)
    if not p.exists():
        return []
    with open(p, newline="") as f:
        return list(csv.DictReader(f))


class TBLog:
    """TensorBoard scalars if torch.utils.tensorboard (the tensorboard package) is importable."""

    def __init__(self, logdir: str | Path, enabled: bool = True):
        self.w = None
        if enabled:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.w = SummaryWriter(str(logdir))
            except Exception:  # tensorboard not installed
                self.w = None

    def scalars(self, row: dict[str, Any], step: int, prefix: str) -> None:
        if self.w is None:
            return
        for k, v in row.items():
            if isinstance(v, (int, float)) and math.isfinite(v) and k != "env_steps":
                self.w.add_scalar(f"{prefix}/{k}", v, step)
        self.w.flush()

    def close(self):
        if self.w is not None:
            self.w.close()


def _col(rows, key):
    return [float(r[key]) for r in rows if r.get(key) not in (None, "")]


def plot_run(run_dir: str | Path, title: str = "") -> list[Path]:
    """learning_curve.png (greedy win rate, kills/unit, return vs env steps) and
    needs_weights.png (mean needs weight per category vs env steps) from eval.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    rows = read_csv(run_dir / "eval.csv")
    if not rows:
        return []
    x = _col(rows, "env_steps")
    out = []
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    for a, key, lab in zip(
        ax,
        ("win_rate", "kills_per_unit", "ext_return"),
        ("greedy win rate", "enemies killed per unit", "extrinsic return"),
    ):
        a.plot(x, _col(rows, key), marker="o", ms=3)
        a.set_xlabel("env steps")
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
    ax[0].set_ylim(-0.02, 1.02)
    fig.suptitle(title or run_dir.name)
    fig.tight_layout()
    p = run_dir / "learning_curve.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append(p)
    wkeys = [k for k in rows[0] if k.startswith("w_")]
    if wkeys:
        fig, a = plt.subplots(figsize=(6, 3.6))
        for k in wkeys:
            a.plot(x, _col(rows, k), label=k[2:])
        a.set_xlabel("env steps")
        a.set_ylabel("mean needs weight (greedy eval)")
        a.set_ylim(0, 1)
        a.legend()
        a.grid(alpha=0.3)
        a.set_title(title or run_dir.name)
        fig.tight_layout()
        p = run_dir / "needs_weights.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        out.append(p)
    return out
