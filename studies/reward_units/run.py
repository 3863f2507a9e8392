"""Run the reward_units grid with one need category's utilities multiplied by a factor.

    python studies/reward_units/run.py [--sweep studies/reward_units/sweep.yaml]
        [--algorithms ivdac_mix_fast ...] [--seeds 0 1 2] [--scenarios ...] [--variants ...]
        [--dry-run | --tables-only]

A variant named ``<category>_x<factor>`` (``team_x10``, ``team_x0.1``) trains on the scenario
with that category's utilities multiplied by ``factor`` (its unit in config/needs.yaml divided
by it); ``x1`` is the project's units. The scaling is a test of the learner, not an env option,
so it lives here: this driver patches the needs profile the arenas load and runs the sweep's
runs one at a time in this process (``ivrl_sweep``'s planning, skipping and tables).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

import sim.scenarios.base as scenario_base
from ivrl_ros.learning import sweep as sw
from ivrl_ros.learning.results_tables import write_tables

HERE = Path(__file__).resolve().parent
_load_needs = scenario_base.load_needs


def scale_of(variant: str) -> tuple[str, float] | None:
    """(category, factor) of a variant named ``<category>_x<factor>``; None for ``x1``."""
    cat, sep, factor = variant.rpartition("_x")
    return (cat, float(factor)) if sep and cat else None


def set_scale(variant: str) -> None:
    """Make the arenas built from now on scale the utilities as ``variant`` says."""
    scale = scale_of(variant)
    if scale is None:
        scenario_base.load_needs = _load_needs
        return
    cat, factor = scale

    def load_needs(name: str):
        needs = _load_needs(name)
        if cat not in needs.categories:
            raise ValueError(f"variant {variant}: {name} has no need {cat!r}: {needs.categories}")
        units = needs.units.copy()
        units[needs.categories.index(cat)] /= factor
        return dataclasses.replace(needs, units=units.astype(np.float32))

    scenario_base.load_needs = load_needs


def run_in_process(specs: list[sw.RunSpec], parallel: int, on_result: sw.OnResult) -> None:
    """ivrl_sweep's local runner, one run at a time in this process, each with its scaling."""
    for spec in specs:
        set_scale(spec.variant)
        try:
            on_result(spec, sw.execute(asdict(spec)))
        except Exception as e:
            on_result(spec, e)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sweep", default=str(HERE / "sweep.yaml"))
    p.add_argument("--algorithms", nargs="*", help="only these algorithms (names)")
    p.add_argument("--seeds", nargs="*", type=int, help="only these seeds")
    p.add_argument("--scenarios", nargs="*", help="only these scenarios")
    p.add_argument("--variants", nargs="*", help="only these variants")
    p.add_argument("--results", default=str(HERE / "results.csv"))
    p.add_argument("--dry-run", action="store_true")
    p.add_argument(
        "--tables-only",
        action="store_true",
        help="write the results tables from the finished runs' folders, run nothing (a run "
        "with some filter above writes the tables of its own runs only)",
    )
    a = p.parse_args()
    cfg = sw.load_sweep(a.sweep)
    if a.algorithms:
        cfg.algorithms = [x for x in cfg.algorithms if sw.algorithm_name(x) in a.algorithms]
    if a.seeds:
        cfg.seeds = [s for s in cfg.seeds if s in a.seeds] or a.seeds
    if a.scenarios:
        cfg.scenarios = {k: v for k, v in cfg.scenarios.items() if k in a.scenarios}
    if a.variants:
        cfg.variants = {k: v for k, v in cfg.variants.items() if k in a.variants}
    if a.dry_run:
        for s in sw.plan(cfg):
            print(s.run, scale_of(s.variant), "done" if sw.finished_row(s) else "to run")
        return 0
    if a.tables_only:
        done = [d for d in map(sw.finished_row, sw.plan(cfg)) if d is not None]
        rows, curves = [d["row"] for d in done], [c for d in done for c in d["curve"]]
        write_tables(rows, curves, Path(a.results))
        print(f"{len(rows)} rows -> {a.results}")
        return 0
    os.nice(5)
    sw.run_local = run_in_process
    sw.sweep(cfg, Path(a.results), parallel=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
