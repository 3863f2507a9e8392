#!/usr/bin/env python3
"""Learning per env step of several training settings (each a folder of runs, one per seed), from
their greedy evaluations: a table and one plot.

    PYTHONPATH=. python scripts/learning_compare.py --name heterogeneous_melee_speed \
        --setting "default=runs/speed_base" --setting "fast=runs/speed_fast" [--budget 150000]

Per setting (over its seeds): first evaluation >= 0.8 (median), the mean greedy win rate over
the evaluation points up to the budget (the area under the learning curve: learning per env
step in one number), the final win rate, and wall time. Writes docs/results/<name>.{md,csv},
every evaluation point in docs/results/<name>_curves.csv, and docs/img/<name>_win_rate.png (mean
over seeds on a common grid of env steps, band min..max).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load_runs(folder: Path) -> list[dict]:
    """Every run under ``folder`` with an eval.csv: seed, eval points, summary."""
    out = []
    for ev in sorted(folder.glob("*/eval.csv")):
        rows = list(csv.DictReader(open(ev)))
        if not rows:
            continue
        summ = ev.parent / "summary.json"
        out.append(
            {
                "dir": ev.parent,
                "steps": np.array([float(r["env_steps"]) for r in rows]),
                "win": np.array([float(r["win_rate"]) for r in rows]),
                "summary": json.loads(summ.read_text()) if summ.exists() else {},
            }
        )
    return out


def stats(run: dict, budget: int) -> dict:
    keep = run["steps"] <= budget * 1.05
    s, w = run["steps"][keep], run["win"][keep]
    first = next((int(x) for x, y in zip(s, w) if y >= 0.8), None)
    summ = run["summary"]
    return {
        "seed": summ.get("seed", run["dir"].name.rsplit("_s", 1)[-1]),
        "points": len(s),
        "first_80": first,
        "mean_win": float(w.mean()),
        "final_win": float(w[-1]),
        "env_steps": int(s[-1]),
        "wall_s": summ.get("wall_s", ""),
        "peak_rss_mib": summ.get("peak_rss_mib", ""),
        "finished": bool(summ),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--name", required=True)
    p.add_argument("--setting", action="append", required=True, metavar="LABEL=FOLDER")
    p.add_argument("--budget", type=int, default=150_000)
    p.add_argument(
        "--note",
        action="append",
        default=[],
        metavar="LABEL=TEXT",
        help="what a setting is (its command line)",
    )
    a = p.parse_args(argv)
    notes = dict(n.split("=", 1) for n in a.note)
    settings = []
    for spec in a.setting:
        label, folder = spec.split("=", 1)
        runs = load_runs(ROOT / folder if not Path(folder).is_absolute() else Path(folder))
        settings.append((label, folder, runs, [stats(r, a.budget) for r in runs]))
    rows = [{"setting": label, **s} for label, _, _, ss in settings for s in ss]
    out_csv = ROOT / "docs" / "results" / f"{a.name}.csv"
    with open(out_csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [
        f"# {a.name}: learning per env step",
        "",
        f"Budget {a.budget:,} env steps per run; greedy evaluation of 32 episodes every 10k env steps.",
        "`mean win` = mean greedy win rate over the evaluation points up to the budget (area under",
        "the learning curve). Reproduce: `PYTHONPATH=. python scripts/learning_compare.py "
        + " ".join(f'--setting "{s}"' for s in a.setting)
        + f" --name {a.name}`.",
        "",
        "| setting | seeds | first >= 0.8 at (per seed) | median first >= 0.8 | mean win (per seed) | mean of mean win | final win (per seed) | wall s (per seed) | peak RSS MiB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, _folder, _runs, ss in settings:
        if not ss:
            continue
        firsts = [s["first_80"] for s in ss]
        med = np.median([f if f is not None else np.inf for f in firsts])
        lines.append(
            f"| {label} | {', '.join(str(s['seed']) for s in ss)} | "
            f"{' / '.join('-' if f is None else f'{f / 1e3:.0f}k' for f in firsts)} | "
            f"{'-' if not np.isfinite(med) else f'{med / 1e3:.0f}k'} | "
            f"{' / '.join(format(s['mean_win'], '.2f') for s in ss)} | {np.mean([s['mean_win'] for s in ss]):.2f} | "
            f"{' / '.join(format(s['final_win'], '.2f') for s in ss)} | "
            f"{' / '.join(str(s['wall_s']) for s in ss)} | "
            f"{max((s['peak_rss_mib'] for s in ss if s['peak_rss_mib'] != ''), default='-')} |"
        )
    base_label, _, _, base_ss = settings[0]
    rng = np.random.default_rng(0)
    for label, _, _, ss in settings[1:]:
        if not ss or not base_ss:
            continue
        x = np.array([s["mean_win"] for s in ss])
        y = np.array([s["mean_win"] for s in base_ss])
        boot = [rng.choice(x, len(x)).mean() - rng.choice(y, len(y)).mean() for _ in range(10_000)]
        lo, hi = np.percentile(boot, [2.5, 97.5])
        lines += [
            "",
            f"Mean win of `{label}` minus `{base_label}`: {x.mean() - y.mean():+.3f} "
            f"(bootstrap 95% interval over seeds {lo:+.3f} .. {hi:+.3f}, 10,000 resamples).",
        ]
    if notes:
        lines += [""] + [f"- `{k}`: {v}" for k, v in notes.items()]
    with open(ROOT / "docs" / "results" / f"{a.name}_curves.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["setting", "seed", "env_steps", "win_rate"])
        for label, _, runs, ss in settings:
            for r, st in zip(runs, ss):
                w.writerows([label, st["seed"], int(x), y] for x, y in zip(r["steps"], r["win"]))
    out_md = ROOT / "docs" / "results" / f"{a.name}.md"
    out_md.write_text("\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.arange(0, a.budget + 1, 10_000)
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, _, runs, _ in settings:
        if not runs:
            continue
        curves = np.stack([np.interp(grid, r["steps"], r["win"]) for r in runs])
        ax.plot(grid, curves.mean(0), label=f"{label} ({len(runs)} seeds)")
        ax.fill_between(grid, curves.min(0), curves.max(0), alpha=0.15)
    ax.set_xlabel("env steps")
    ax.set_ylabel("greedy win rate")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{a.name}: mean over seeds, band min..max")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "img" / f"{a.name}_win_rate.png", dpi=90)
    print(out_md.read_text())
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
