"""The tables of a sweep: the results CSV (one row per run) and its curves CSV, and reading them.

A study folder keeps them as ``results.csv`` and ``curves.csv`` beside its ``sweep.yaml``; any
other results table ``<stem>.csv`` has its curves in ``<stem>_curves.csv``.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

RESULT_FIELDS = (
    "run",
    "algorithm",
    "variant",
    "scenario",
    "seed",
    "env_steps",
    "final_win_rate",
    "final_kills_per_unit",
    "final_allies_lost",
    "final_ep_len",
    "eval_episodes",
    "last_eval_win_rate",
    "best_win_rate",
    "steps_to_80",
    "policy_version",
    "wall_s",
)
"""columns of the results CSV: final_* are the re-evaluation of the final policy, last_eval /
best the run's own periodic greedy evaluations (``eval_episodes`` of train.yaml each)"""
CURVE_FIELDS = (
    "run",
    "algorithm",
    "variant",
    "scenario",
    "seed",
    "env_steps",
    "win_rate",
    "kills_per_unit",
)
DETERMINISTIC_FIELDS = tuple(f for f in RESULT_FIELDS if f != "wall_s")
"""what two executions of the same run must agree on (the same seed gives the same run)"""
COLUMN_ALIASES = {"algo": "algorithm"}
"""older tables' names of a column (the notebook's per-scenario tables say ``algo``)"""


class TableError(ValueError):
    """A table that cannot be read as a results table (missing file, columns or rows)."""


def curves_path(results: Path) -> Path:
    """Where the curves table of a results table lives: ``curves.csv`` beside a study's
    ``results.csv``, else ``<results stem>_curves.csv``."""
    if results.stem == "results":
        return results.with_name("curves.csv")
    return results.with_name(f"{results.stem}_curves.csv")


def read_rows(path: Path, required: Sequence[str] = ()) -> list[dict]:
    """The rows of a CSV table (values as text; ``variant`` 'default' where the table has none).
    Raises TableError naming the ``required`` columns the table lacks."""
    if not path.exists():
        raise TableError(f"{path} does not exist")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        header = [COLUMN_ALIASES.get(c, c) for c in reader.fieldnames or []]
        missing = [c for c in required if c not in header]
        if missing:
            raise TableError(
                f"{path} lacks the column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                f"(it has: {', '.join(header) or 'nothing'}); ivrl_sweep writes the tables it reads"
            )
        rows = [dict(zip(header, r.values())) for r in reader]
    for r in rows:
        r.setdefault("variant", "default")
    return rows


def tabled_rows(results: Path) -> tuple[dict[str, dict], dict[str, list[dict]]]:
    """The rows (by run) and curve rows (by run) of an existing results table and its curves
    table; empty when there is none. Values stay as the CSV's text."""
    rows: dict[str, dict] = {}
    curves: dict[str, list[dict]] = {}
    if results.exists():
        with open(results, newline="") as f:
            rows = {r["run"]: r for r in csv.DictReader(f)}
    if curves_path(results).exists():
        with open(curves_path(results), newline="") as f:
            for r in csv.DictReader(f):
                curves.setdefault(r["run"], []).append(r)
    return rows, curves


def write_tables(rows: Iterable[dict], curves: Iterable[dict], results: Path) -> None:
    """The results CSV (one row per run, sorted) and its curves CSV beside it, atomically."""
    order = lambda r: (r["scenario"], r["variant"], r["algorithm"], int(r["seed"]))
    for path, fields, data in (
        (results, RESULT_FIELDS, sorted(rows, key=order)),
        (
            curves_path(results),
            CURVE_FIELDS,
            sorted(curves, key=lambda r: (*order(r), int(r["env_steps"]))),
        ),
    ):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(fields))
            w.writeheader()
            w.writerows(data)
        os.replace(tmp, path)
