"""Paired comparisons of two algorithms on the same seeds (``ivrl_report --paired A B``).

Runs of two algorithms with the same seed on the same scenario share their episodes' seeds, so
the per-seed difference is the comparison with the least noise: its mean, a 95% bootstrap
interval over seeds (percentile, ``REPS`` resamples) and the seeds each algorithm wins.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

REPS = 10_000
"""bootstrap resamples of a paired interval"""
ALL = "all scenarios"
"""the pooled row's name: every (scenario, seed) pair of the comparison"""


@dataclass
class Paired:
    """The per-seed differences ``a - b`` of one metric on one scenario (or pooled)."""

    scenario: str
    a: str
    b: str
    metric: str
    seeds: list[tuple[str, int]]
    """(scenario, seed) of each pair"""
    a_values: list[float]
    b_values: list[float]

    @property
    def diffs(self) -> np.ndarray:
        return np.array(self.a_values) - np.array(self.b_values)

    def interval(self, reps: int = REPS, seed: int = 0) -> tuple[float, float]:
        """95% percentile bootstrap interval of the mean difference (seeds resampled)."""
        d = self.diffs
        means = d[np.random.default_rng(seed).integers(0, len(d), (reps, len(d)))].mean(1)
        lo, hi = np.percentile(means, [2.5, 97.5])
        return float(lo), float(hi)

    def record(self) -> str:
        """wins / losses / ties of ``a``, e.g. '12 / 3 / 0'."""
        d = self.diffs
        return f"{int((d > 0).sum())} / {int((d < 0).sum())} / {int((d == 0).sum())}"


def label(row: dict) -> str:
    """A row's algorithm, plus its variant unless 'default' (``algo[variant]``)."""
    v = row.get("variant") or "default"
    return row["algorithm"] + ("" if v == "default" else f"[{v}]")


def values(rows: Sequence[dict], metric: str) -> dict[tuple[str, str, int], float]:
    """{(label, scenario, seed): value}; a later row of the same key replaces an earlier one (so a
    later table given after an earlier one overrides it). Rows without the value are left out."""
    out = {}
    for r in rows:
        v = r.get(metric)
        if v in (None, ""):
            continue
        out[(label(r), r["scenario"], int(r["seed"]))] = float(v)
    return out


def compare(cells: dict[tuple[str, str, int], float], a: str, b: str, metric: str) -> list[Paired]:
    """Per scenario where both ran on a common seed, then pooled over scenarios (when more than
    one): the pairs of ``a`` and ``b``. Empty when they share no (scenario, seed)."""
    keys = sorted({(s, k) for (x, s, k) in cells if x == a and (b, s, k) in cells})
    out = []
    for scen in sorted({s for s, _ in keys}):
        ks = [(s, k) for s, k in keys if s == scen]
        out.append(_pairs(cells, scen, a, b, metric, ks))
    if len(out) > 1:
        out.append(_pairs(cells, ALL, a, b, metric, keys))
    return out


def _pairs(cells, scenario, a, b, metric, keys) -> Paired:
    return Paired(
        scenario,
        a,
        b,
        metric,
        keys,
        [cells[(a, s, k)] for s, k in keys],
        [cells[(b, s, k)] for s, k in keys],
    )


def paired_lines(pairs: Sequence[Paired]) -> list[str]:
    """A markdown table of the comparisons: seeds, means, the difference with its interval,
    wins / losses / ties, and every seed's difference."""
    if not pairs:
        return []
    p0 = pairs[0]
    lines = [
        f"\n### Paired: {p0.a} - {p0.b} ({p0.metric}, per seed)\n",
        f"| scenario | pairs | {p0.a} mean | {p0.b} mean | difference [95% bootstrap] | "
        f"{p0.a} wins / losses / ties | per seed |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in pairs:
        lo, hi = p.interval()
        per_seed = ", ".join(
            (f"s{k}" if p.scenario != ALL else f"{s} s{k}") + f" {d:+.3f}"
            for (s, k), d in zip(p.seeds, p.diffs)
        )
        lines.append(
            f"| {p.scenario} | {len(p.seeds)} | {np.mean(p.a_values):.3f} | "
            f"{np.mean(p.b_values):.3f} | {p.diffs.mean():+.3f} [{lo:+.3f}, {hi:+.3f}] | "
            f"{p.record()} | {per_seed if p.scenario != ALL else '(the rows above)'} |"
        )
    return lines
