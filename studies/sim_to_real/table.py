"""The sim-to-real gap table from ``gap.csv`` alone (the rows ``gap.py`` writes).

    python studies/sim_to_real/table.py            (prints the markdown tables)

One row per checkpoint, one column per setting (greedy win rate over the episodes played), then
the mean over the checkpoints of each training variant (plain, ``_robust``, ...) and its difference
from ``arena_lockstep``, the issue's measure: through the bridge with noise and latency within
10 points of the arena. Settings not yet measured show as ``-``.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from statistics import mean

from rows import DEFAULT_SETTINGS, SYNCED_SETTINGS
from rows import FACTOR_SETTINGS as FACTORS

SETTINGS = DEFAULT_SETTINGS + SYNCED_SETTINGS

HERE = Path(__file__).resolve().parent
GOAL = 0.10  # the largest gap to the arena the issue accepts


def load(path: Path) -> dict[str, dict[str, dict]]:
    """{run: {setting: row}} of the gap table."""
    out: dict[str, dict[str, dict]] = defaultdict(dict)
    if path.exists():
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                out[r["run"]][r["setting"]] = r
    return out


VARIANTS = {  # run-name suffix (robust.yaml's variants, finetune.py's) -> how it was trained
    "_robust_motion": "randomised: perception, timing, motion",
    "_robust": "randomised: perception, timing",
    "_standin_ft": "+300k on the stand-in bases",
    "_standin": "trained on the stand-in bases",
    "_more": "+300k in the arena (the control)",
    "_long": "2M in the arena",
}


def variant(run: str) -> str:
    return next((v for suffix, v in VARIANTS.items() if run.endswith(suffix)), "plain")


def table(rows: dict[str, dict[str, dict]]) -> list[str]:
    """Markdown lines: per checkpoint, then per variant the mean and the gap to the arena."""
    head = "| checkpoint | " + " | ".join(f"`{s}`" for s in SETTINGS) + " |"
    lines = [head, "|" + " --- |" * (len(SETTINGS) + 1)]
    by_variant: dict[str, list[str]] = defaultdict(list)
    order = ["plain", *reversed(VARIANTS.values())]
    for run in sorted(rows, key=lambda r: (order.index(variant(r)), r)):
        by_variant[variant(run)].append(run)
        cells = []
        for s in SETTINGS:
            r = rows[run].get(s)
            cells.append(f"{float(r['win_rate']):.2f} ({r['episodes']})" if r else "-")
        lines.append(f"| {run} | " + " | ".join(cells) + " |")
    win = lambda run, s: float(rows[run][s]["win_rate"])
    for v, runs in by_variant.items():
        cells = []
        for s in SETTINGS:
            have = [r for r in runs if s in rows[r]]
            if not have:
                cells.append("-")
                continue
            paired = [
                win(r, s) - win(r, "arena_lockstep") for r in have if "arena_lockstep" in rows[r]
            ]
            gap = f", {mean(paired):+.2f}" if paired and s != "arena_lockstep" else ""
            cells.append(f"**{mean(win(r, s) for r in have):.2f}**{gap} ({len(have)})")
        lines.append(f"| mean, {v} | " + " | ".join(cells) + " |")
    return lines


def factors(rows: dict[str, dict[str, dict]]) -> list[str]:
    """Markdown lines: the runs with single-factor diagnostics, beside clean and agile."""
    cols = ("bridge_clean", *FACTORS, "bridge_agile")
    lines = ["| checkpoint | " + " | ".join(f"`{c}`" for c in cols) + " |"]
    lines.append("|" + " --- |" * (len(cols) + 1))
    for run in sorted(r for r in rows if any(f in rows[r] for f in FACTORS)):
        cells = [f"{float(rows[run][c]['win_rate']):.2f}" if c in rows[run] else "-" for c in cols]
        lines.append(f"| {run} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    rows = load(HERE / "gap.csv")
    print("\n".join(table(rows)))
    print(
        "\nwin rate (episodes); mean rows: the mean over the checkpoints measured (count), then "
        "its mean difference from `arena_lockstep` on the same checkpoints; the goal: "
        f"`bridge_noisy` (or `bridge_noisy_synced`) within {GOAL:.2f}"
    )
    if any(f in per for per in rows.values() for f in FACTORS):
        print("\nOne agile limit at a time (win rate, 100 episodes each):\n")
        print("\n".join(factors(rows)))


if __name__ == "__main__":
    main()
