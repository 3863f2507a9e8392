"""SMACv2's open-loop check against the comparison, from the study's tables alone.

    python studies/procedural/open_loop_check.py            (prints the markdown table)

Per procedural scenario: the open-loop runs (``open_loop.csv``: ``vdac_mix`` and ``mappo`` seeing
only agent id and time step) against their closed-loop twins on the same seeds and against the
best closed-loop algorithm of the comparison (``results.csv``, its mean over the seeds done), and
whether the issue's bar holds: open loop <= 0.25, the best closed loop >= 0.6 and >= 0.4 above
the best open loop. Read two ways: against every open-loop run (strict: the best single run), and
mean against mean (each open-loop algorithm's mean over its seeds, the statistic the closed-loop
side uses). Partial grids are shown as such (the seeds column).
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from statistics import mean

HERE = Path(__file__).resolve().parent
OPEN_MAX, CLOSED_MIN, MARGIN = 0.25, 0.6, 0.4
COMBAT = ("procedural_melee", "procedural_long_range")


def wins(path: Path) -> dict[tuple[str, str], dict[int, float]]:
    """{(scenario, algorithm): {seed: final greedy win rate}} of a results table."""
    out: dict[tuple[str, str], dict[int, float]] = defaultdict(dict)
    if path.exists():
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                out[r["scenario"], r["algorithm"]][int(r["seed"])] = float(r["final_win_rate"])
    return out


def fmt(by_seed: dict[int, float]) -> str:
    return f"{mean(by_seed.values()):.3f} ({len(by_seed)})" if by_seed else "-"


def _bar(scenario: str, closed_best: float | None, blind: float) -> str:
    """Whether the bar holds with ``blind`` as the open-loop score."""
    if scenario not in COMBAT:
        return "n/a (not combat)"
    if closed_best is None:
        return "-"
    ok = blind <= OPEN_MAX and closed_best >= CLOSED_MIN and closed_best - blind >= MARGIN
    return "holds" if ok else "fails"


def table(closed: dict, blind: dict) -> list[str]:
    """Markdown rows: one per scenario of the open-loop runs."""
    rows = [
        "| scenario | open loop `vdac_mix` | open loop `mappo` | closed loop `vdac_mix` / `mappo`, "
        "same seeds | best closed loop (mean) | bar: every run | bar: means |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for sc in sorted({s for s, _ in blind}, key=lambda s: (s not in COMBAT, s)):
        cells, twins, blind_best, blind_mean = [], [], 0.0, 0.0
        for algo in ("vdac_mix", "mappo"):
            b = blind.get((sc, algo), {})
            c = {s: w for s, w in closed.get((sc, algo), {}).items() if s in b}
            cells.append(fmt(b))
            twins.append(fmt(c))
            blind_best = max([blind_best, *b.values()])
            blind_mean = max(blind_mean, mean(b.values()) if b else 0.0)
        means = {a: mean(v.values()) for (s, a), v in closed.items() if s == sc and v}
        best = max(means, key=means.get) if means else None
        best_cell = f"{best} {means[best]:.3f} ({len(closed[sc, best])})" if best else "-"
        bars = [_bar(sc, best and means[best], blind) for blind in (blind_best, blind_mean)]
        rows.append(
            f"| `{sc}` | {cells[0]} | {cells[1]} | {' / '.join(twins)} | {best_cell} | "
            + " | ".join(bars)
            + " |"
        )
    return rows


def main() -> None:
    closed, blind = wins(HERE / "results.csv"), wins(HERE / "open_loop.csv")
    print("\n".join(table(closed, blind)))
    print("\nmean final win rate (seeds done); bar: open loop <= 0.25, the best closed-loop mean")
    print(">= 0.6 and >= 0.4 above the open-loop score: the best single open-loop run (every run)")
    print("or the better open-loop algorithm's mean (means)")
    mirrors = wins(HERE / "mirrors_open_loop.csv")
    if mirrors:
        print("\n| fixed mirror (`vdac_mix`, seed 0, 200k) | closed loop | open loop |")
        print("| --- | --- | --- |")
        with open(HERE / "mirrors_open_loop.csv", newline="") as f:
            by = defaultdict(dict)
            for r in csv.DictReader(f):
                by[r["scenario"]][r["variant"]] = float(r["final_win_rate"])
        for sc, v in sorted(by.items()):
            print(f"| `{sc}` | {v.get('default', '-')} | {v.get('open_loop', '-')} |")


if __name__ == "__main__":
    main()
