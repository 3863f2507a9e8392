"""How much of a seed's final result is the seed, and how much the draw.

Two draws of the same runs (same algorithm config, scenario, seed and budget) that differ only by
a perturbation that should not matter, here the arenas of the periodic evaluations (shared with
the training before 2026-12-17, their own since: a ~1e-5 m difference in the training episodes'
physics). If a seed's final win rate were a property of the seed, the two draws would agree; the
spread of their differences measures the draw noise of one run, sd(A - B) / sqrt(2), to set
beside the spread between seeds.

    python studies/evalown/paired_draws.py --a studies/mission_gap/close_quarters_swarm_ext5.csv \\
        --b studies/evalown/close_quarters_swarm_evalown.csv --alias ivdac_mix_ext5=ivdac_mix
"""

from __future__ import annotations

import argparse

import numpy as np
from criterion_power import result_values  # its folder is on sys.path when run as a script


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", nargs="+", required=True, help="result CSVs of the first draw")
    ap.add_argument("--b", nargs="+", required=True, help="result CSVs of the second draw")
    ap.add_argument("--alias", nargs="*", default=[], help="OLD=NEW algorithm names (same config)")
    ap.add_argument("--column", default="final_win_200")
    a = ap.parse_args()
    alias = dict(s.split("=", 1) for s in a.alias)
    A, B = result_values(a.a, a.column, alias), result_values(a.b, a.column, alias)
    keys = sorted(set(A) & set(B))
    if not keys:
        raise SystemExit("no (algo, scenario, seed) is in both draws")
    print("| algo | scenario | seed | draw A | draw B | B - A |\n|---|---|---|---|---|---|")
    for k in keys:
        print(f"| {k[0]} | {k[1]} | {k[2]} | {A[k]:.3f} | {B[k]:.3f} | {B[k] - A[k]:+.3f} |")
    print()
    for group in sorted({k[:2] for k in keys}):
        ks = [k for k in keys if k[:2] == group]
        a_, b_ = np.array([A[k] for k in ks]), np.array([B[k] for k in ks])
        d = b_ - a_
        noise = d.std(ddof=1) / np.sqrt(2) if len(ks) > 1 else float("nan")
        between = np.concatenate([a_, b_]).std(ddof=1) if len(ks) > 1 else float("nan")
        varied = len(ks) > 2 and a_.std() > 0 and b_.std() > 0
        corr = float(np.corrcoef(a_, b_)[0, 1]) if varied else float("nan")
        print(
            f"{group[0]} on {group[1]}: {len(ks)} seeds, mean A {a_.mean():.3f} B {b_.mean():.3f}, "
            f"mean |B - A| {np.abs(d).mean():.3f}, draw noise sd {noise:.3f} against sd over "
            f"all runs {between:.3f}, correlation of the draws {corr:+.2f}"
        )


if __name__ == "__main__":
    main()
