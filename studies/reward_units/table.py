"""The study's table: scenario x algorithm x utility scale -> mean 200-episode greedy win.

    python studies/reward_units/table.py [results.csv] > studies/reward_units/results.md

Each cell: the mean of the final re-evaluations (``final_win_rate``, 200 episodes, seed 777) and
the per-seed values in seed order; seeds missing from a cell are simply absent (the cell says n).
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCALES = ["x1", "team_x10", "team_x0.1"]


def main() -> int:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "results.csv"
    cells: dict[tuple[str, str, str], dict[int, float]] = defaultdict(dict)
    for r in csv.DictReader(path.open()):
        key = (r["scenario"], r["algorithm"], r["variant"])
        cells[key][int(r["seed"])] = float(r["final_win_rate"])
    rows = sorted({(s, a) for s, a, _ in cells})
    print("| scenario | algorithm | " + " | ".join(SCALES) + " |")
    print("|---|---|" + "---|" * len(SCALES))
    for scen, algo in rows:
        out = []
        for v in SCALES:
            c = cells.get((scen, algo, v), {})
            if not c:
                out.append("-")
                continue
            mean = sum(c.values()) / len(c)
            per = " / ".join(f"{c[s]:.3f}" for s in sorted(c))
            out.append(f"**{mean:.3f}** ({per}; n={len(c)})")
        print(f"| {scen} | {algo} | " + " | ".join(out) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
