"""How often a k-seed median criterion passes, given the per-seed results already measured.

Issue 8's mission criterion reads "IVDAC-mix's median final win over 3 seeds >= VDAC-mix's
median - 0.05". This resamples k seeds (with replacement, paired by seed: both algorithms get the
same seeds) from the seeds where both ran, and reports how often the criterion holds; and, as a
reference, how often it holds when both samples come from the pooled results (two algorithms of
the same distribution). Reads train_compare result CSVs (a later file's row replaces an earlier
one of the same algo and seed).

    python studies/evalown/criterion_power.py studies/mission_gap/mission_scale_ref.csv \\
        studies/mission_gap/cooperative_mission_needs_reserve.csv \\
        studies/mission_gap/cooperative_mission_needs_reserve_confirm.csv studies/mission_gap/mission_reserve03.csv
"""

from __future__ import annotations

import argparse
import csv

import numpy as np


def result_values(
    paths: list[str], column: str, alias: dict[str, str] | None = None
) -> dict[tuple[str, str, int], float]:
    """{(algo, scenario, seed): value} from train_compare result CSVs, later files overriding
    earlier ones; rows without a value are skipped, algorithm names renamed by ``alias``."""
    alias = alias or {}
    out: dict[tuple[str, str, int], float] = {}
    for path in paths:
        with open(path) as f:
            for row in csv.DictReader(f):
                if row.get(column) not in ("", None):
                    algo = alias.get(row["algo"], row["algo"])
                    out[(algo, row["scenario"], int(row["seed"]))] = float(row[column])
    return out


def final_wins(paths: list[str], column: str) -> dict[str, dict[int, float]]:
    """{algo: {seed: value}} from the result CSVs (one scenario), later files overriding earlier ones."""
    out: dict[str, dict[int, float]] = {}
    for (algo, _, seed), value in result_values(paths, column).items():
        out.setdefault(algo, {})[seed] = value
    return out


def pass_rates(
    new: np.ndarray, ref: np.ndarray, k: int, margin: float, draws: int, seed: int = 0
) -> tuple[float, float]:
    """P(median of k new >= median of k ref - margin): paired seeds, and both from the pool."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(new), (draws, k))
    paired = float(np.mean(np.median(new[idx], 1) >= np.median(ref[idx], 1) - margin))
    pool = np.concatenate([new, ref])
    a, b = (np.median(rng.choice(pool, (draws, k)), 1) for _ in range(2))
    return paired, float(np.mean(a >= b - margin))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+", help="train_compare result CSVs")
    ap.add_argument("--new", default="ivdac_mix")
    ap.add_argument("--ref", default="vdac_mix")
    ap.add_argument("--column", default="final_win_200")
    ap.add_argument("--k", type=int, default=3, help="seeds per criterion check")
    ap.add_argument("--margin", type=float, default=0.05)
    ap.add_argument("--draws", type=int, default=200000)
    a = ap.parse_args()
    wins = final_wins(a.csv, a.column)
    seeds = sorted(set(wins[a.new]) & set(wins[a.ref]))
    new = np.array([wins[a.new][s] for s in seeds])
    ref = np.array([wins[a.ref][s] for s in seeds])
    paired, same = pass_rates(new, ref, a.k, a.margin, a.draws)
    print(f"seeds {seeds}")
    print(f"{a.new}: mean {new.mean():.3f} median {np.median(new):.3f} sd {new.std(ddof=1):.3f}")
    print(f"{a.ref}: mean {ref.mean():.3f} median {np.median(ref):.3f} sd {ref.std(ddof=1):.3f}")
    diff = new - ref
    boot = np.random.default_rng(1).choice(diff, (20000, len(diff))).mean(1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    print(f"paired mean difference {diff.mean():+.3f} (95% bootstrap {lo:+.3f} .. {hi:+.3f})")
    print(
        f"P({a.k}-seed median criterion holds): {paired:.2f} as measured, "
        f"{same:.2f} for two algorithms of the pooled distribution"
    )


if __name__ == "__main__":
    main()
