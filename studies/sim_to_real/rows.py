"""What the study's scripts share: their CSV rows (resumable: a row is written once, when its
measurement is done) and the names of ``gap.py``'s settings that ``table.py`` lays out. Plain
Python, so the table needs neither ROS nor torch."""

from __future__ import annotations

import csv
from pathlib import Path

DEFAULT_SETTINGS = ("arena_lockstep", "arena_free", "bridge_agile", "bridge_clean", "bridge_noisy")
"""what ``gap.py`` plays unless told otherwise, in the table's column order"""
FACTOR_SETTINGS = ("bridge_fast_turns", "bridge_fast_accel", "bridge_no_uav_lag")
"""the diagnostics: one limit of ``bridge_agile``'s bases at a time"""
SYNCED_SETTINGS = ("bridge_noisy_synced",)
"""``bridge_noisy`` with the bridge stepping right after each referee snapshot
(``obs_bridge step_on:=world``, measured at tag ``step-on-world``, commit 3c8f346; removed from the node since, as
it changed nothing), the table's last columns"""


def done(out: Path, *keys: str) -> set[tuple[str, ...]]:
    """The ``keys`` columns of every row already in ``out`` (empty if there is no file yet)."""
    if not out.exists():
        return set()
    with open(out, newline="") as f:
        return {tuple(r[k] for k in keys) for r in csv.DictReader(f)}


def append(out: Path, fields: list[str], row: dict) -> None:
    """Append ``row`` to ``out``, writing the header first if the file is new."""
    new = not out.exists()
    with open(out, "a", newline="") as f:
        w = csv.DictWriter(f, fields)
        if new:
            w.writeheader()
        w.writerow(row)
