"""Experiment grids: algorithm x scenario x seed (x variant) as independent, resumable runs.

    ivrl_sweep studies/baselines/sweep.yaml [--parallel 2] [--ray auto|ADDRESS] [--dry-run]

Every run is one fast-trainer run (``train.Trainer``) followed by a greedy re-evaluation of its
final policy (``evaluate``, ``reeval_episodes`` fresh episodes). A finished run leaves
``row.json`` in its folder and is skipped next time, and so is a run whose row is already in the
results table (with the same budget and re-evaluation: the committed table carries a campaign
across machines and sessions); an unfinished one resumes from its checkpoint. After every
finished run the driver rewrites the results table (one row per run) and the curves table (the
run's greedy evaluations against env steps), all ``ivrl_report`` needs: beside the sweep file
(``results.csv`` / ``curves.csv`` for a study's ``sweep.yaml``, ``X.csv`` / ``X_curves.csv``
for a sweep file ``X.yaml``) unless ``--results`` says otherwise. An algorithm is a name in
config/algorithms/ or a YAML file relative to the sweep file (a study's ``configs/<name>.yaml``).
Runs go to a local pool of worker processes (fresh interpreter per run, niced, one torch thread)
or, with ``--ray``, to a Ray cluster as tasks with ``cpus_per_run`` CPUs each.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from sim.config import ConfigError, from_dict, load_yaml

from .config import CONFIG_DIR, build_train_config
from .results_tables import tabled_rows, write_tables

STUDIES_DIR = Path("studies")
"""where a sweep named without a path lives: studies/<name>/sweep.yaml (relative to the working
directory, like runs_dir: the repository root in the documented commands)"""


@dataclass
class SweepConfig:
    """A grid of runs (a study's ``studies/<name>/sweep.yaml``)."""

    name: str
    """the sweep's name: its runs go to <runs_dir>/<name>/"""
    algorithms: list[str]
    """algorithms: names in config/algorithms/, or YAML files relative to the sweep file (a run is
    named after the file's stem)"""
    scenarios: dict[str, int]
    """scenario -> env-step budget of each run on it"""
    seeds: list[int]
    """training seeds"""
    variants: dict[str, list[str]] = field(default_factory=lambda: {"default": []})
    """variant name -> train-config overrides (``--set`` form, e.g. 'algo.lr=0.001')"""
    overrides: list[str] = field(default_factory=list)
    """train-config overrides of every run (e.g. 'eval_every=10000')"""
    reeval_episodes: int = 200
    """greedy episodes of the final re-evaluation (0: report the run's last evaluation)"""
    reeval_seed: int = 777
    """seed of the re-evaluation episodes (held out from training's)"""
    cpus_per_run: float = 1.0
    """CPUs a run asks Ray for"""
    runs_dir: str = "runs/sweeps"
    """parent of the sweep's run folders (relative to the working directory)"""

    def __post_init__(self) -> None:
        if not (self.algorithms and self.scenarios and self.seeds and self.variants):
            raise ConfigError(
                f"sweep {self.name!r}: algorithms, scenarios, seeds and variants must not be empty"
            )
        bad = {s: n for s, n in self.scenarios.items() if n <= 0}
        if bad:
            raise ConfigError(f"sweep {self.name!r}: env-step budgets must be > 0: {bad}")
        if self.reeval_episodes < 0 or self.cpus_per_run <= 0:
            raise ConfigError(f"sweep {self.name!r}: reeval_episodes >= 0 and cpus_per_run > 0")


@dataclass
class RunSpec:
    """One run of the grid (plain data: it travels to worker processes and Ray tasks)."""

    run: str
    algorithm: str
    algorithm_file: str
    """what build_train_config resolves: the name in config/algorithms/ or the file's path"""
    variant: str
    scenario: str
    seed: int
    env_steps: int
    run_dir: str
    overrides: list[str]
    reeval_episodes: int
    reeval_seed: int


def sweep_path(path_or_name: str | Path) -> Path:
    """The sweep file of a path, a study folder (its sweep.yaml) or a study's name."""
    p = Path(path_or_name)
    if p.is_dir():
        p = p / "sweep.yaml"
    elif not p.suffix and not p.exists():
        p = STUDIES_DIR / str(path_or_name) / "sweep.yaml"
    if not p.exists():
        known = sorted(q.parent.name for q in STUDIES_DIR.glob("*/sweep.yaml"))
        raise ConfigError(f"unknown sweep {str(path_or_name)!r}; the studies' sweeps: {known}")
    return p


def load_sweep(path_or_name: str | Path) -> SweepConfig:
    """A sweep file (a path, a study folder or a study's name); algorithm entries that are YAML
    paths are resolved against the sweep file's folder."""
    p = sweep_path(path_or_name)
    cfg = from_dict(SweepConfig, load_yaml(p), f"sweep {p.name}")
    resolved = []
    for a in cfg.algorithms:
        if Path(a).suffix in (".yaml", ".yml"):
            f = Path(a) if Path(a).is_absolute() else p.parent / a
            if not f.exists():
                raise ConfigError(
                    f"sweep {cfg.name!r}: algorithm file {a!r} not found (relative to {p.parent}/)"
                )
            a = str(f.resolve())
        resolved.append(a)
    cfg.algorithms = resolved
    return cfg


def algorithm_name(entry: str) -> str:
    """An algorithm entry's name in run names and tables: the name, or the file's stem."""
    return Path(entry).stem if Path(entry).suffix else entry


def plan(cfg: SweepConfig, runs_dir: str | Path | None = None) -> list[RunSpec]:
    """Every run of the grid, seed by seed (an interrupted sweep has every cell of its first
    seeds), then scenario, variant, algorithm. Each run's training config is built here, so a
    typo anywhere fails before the first run starts."""
    root = Path(runs_dir or cfg.runs_dir) / cfg.name
    specs = []
    for seed in cfg.seeds:
        for scenario, steps in cfg.scenarios.items():
            for variant, var_over in cfg.variants.items():
                for entry in cfg.algorithms:
                    algo = algorithm_name(entry)
                    name = f"{algo}_{scenario}_s{seed}" + (
                        "" if variant == "default" else f"_{variant}"
                    )
                    over = [
                        *cfg.overrides,
                        *var_over,
                        f"total_env_steps={steps}",
                        f"runs_dir={root}",
                        f"run_name={name}",
                        "progress=false",
                    ]
                    try:
                        build_train_config(CONFIG_DIR / "train.yaml", entry, scenario, seed, over)
                    except ConfigError as e:
                        raise ConfigError(f"sweep {cfg.name!r}, run {name}: {e}") from None
                    specs.append(
                        RunSpec(
                            name,
                            algo,
                            entry,
                            variant,
                            scenario,
                            int(seed),
                            int(steps),
                            str(root / name),
                            over,
                            cfg.reeval_episodes,
                            cfg.reeval_seed,
                        )
                    )
    return specs


def finished_row(spec: RunSpec) -> dict[str, Any] | None:
    """The stored result of a finished run with this budget and re-evaluation, else None."""
    p = Path(spec.run_dir) / "row.json"
    if not p.exists():
        return None
    data = json.loads(p.read_text())
    row = data.get("row", {})
    if (
        row.get("env_steps", 0) < spec.env_steps
        or data.get("reeval_episodes") != spec.reeval_episodes
    ):
        return None
    return data


def tabled_row(spec: RunSpec, rows: dict[str, dict]) -> dict[str, Any] | None:
    """The results-table row of a run finished with this budget and re-evaluation, else None."""
    r = rows.get(spec.run)
    if r is None or int(r["env_steps"]) < spec.env_steps:
        return None
    want = spec.reeval_episodes or None  # 0: the run's own last evaluation (any episode count)
    return r if want is None or int(r["eval_episodes"]) == want else None


def execute(spec_dict: dict[str, Any]) -> dict[str, Any]:
    """Run (or resume, or skip) one run; returns {"row": results row, "curve": curve rows}.
    Runs in a worker process or a Ray task: one torch thread, nothing shared but files."""
    import torch

    from . import checkpoint as ckpt
    from .evaluate import evaluate
    from .metrics import read_csv
    from .train import Trainer

    spec = RunSpec(**spec_dict)
    done = finished_row(spec)
    if done is not None:
        return {"row": done["row"], "curve": done["curve"], "skipped": True}
    torch.set_num_threads(1)
    run_dir = Path(spec.run_dir)
    cfg = build_train_config(
        CONFIG_DIR / "train.yaml", spec.algorithm_file, spec.scenario, spec.seed, spec.overrides
    )
    resume = (run_dir / "checkpoint.pt").exists()
    if resume:
        try:
            ckpt.load_checkpoint(run_dir / "checkpoint.pt")
        except ckpt.CheckpointError:
            resume = False  # a torn or foreign checkpoint: start the run again
    # a run started again replaces the files of the old one (no rows of it in its logs)
    summary = Trainer(cfg, run_dir=run_dir, resume=resume, replace=not resume).train()
    evals = read_csv(run_dir / "eval.csv")
    if spec.reeval_episodes:
        final = evaluate(run_dir / "checkpoint.pt", spec.reeval_episodes, spec.reeval_seed)
    else:
        final = dict(summary["final_eval"], episodes=cfg.eval_episodes)
    key = {
        "run": spec.run,
        "algorithm": spec.algorithm,
        "variant": spec.variant,
        "scenario": spec.scenario,
        "seed": spec.seed,
    }
    first80 = next((int(float(r["env_steps"])) for r in evals if float(r["win_rate"]) >= 0.8), "")
    row = {
        **key,
        "env_steps": int(summary["env_steps"]),
        "final_win_rate": round(float(final["win_rate"]), 5),
        "final_kills_per_unit": round(float(final["kills_per_unit"]), 5),
        "final_allies_lost": round(float(final["allies_lost"]), 5),
        "final_ep_len": round(float(final["ep_len"]), 3),
        "eval_episodes": int(final["episodes"]),
        "last_eval_win_rate": round(float(evals[-1]["win_rate"]), 5),
        "best_win_rate": round(max(float(r["win_rate"]) for r in evals), 5),
        "steps_to_80": first80,
        "policy_version": int(summary["updates"]),
        "wall_s": round(float(summary["wall_s"]), 1),
    }
    curve = [
        {
            **key,
            "env_steps": int(float(r["env_steps"])),
            "win_rate": float(r["win_rate"]),
            "kills_per_unit": float(r["kills_per_unit"]),
        }
        for r in evals
    ]
    out = {"row": row, "curve": curve, "reeval_episodes": spec.reeval_episodes}
    tmp = run_dir / "row.json.tmp"
    tmp.write_text(json.dumps(out, indent=1))
    os.replace(tmp, run_dir / "row.json")
    return {"row": row, "curve": curve, "skipped": False}


def _local_worker_init() -> None:
    os.nice(15)  # the sweep yields to interactive work (and benchmarks) on a shared machine


OnResult = Callable[[RunSpec, "dict | BaseException"], None]
"""called in the driver with each run's result, or the exception that ended it"""


def run_local(specs: list[RunSpec], parallel: int, on_result: OnResult) -> None:
    """Each run in a fresh spawned interpreter, ``parallel`` at a time."""
    pool = ProcessPoolExecutor(
        max_workers=max(1, parallel),
        mp_context=get_context("spawn"),
        initializer=_local_worker_init,
        max_tasks_per_child=1,
    )
    with pool:
        pending = {pool.submit(execute, asdict(s)): s for s in specs}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                spec = pending.pop(f)
                try:
                    on_result(spec, f.result())
                except Exception as e:
                    on_result(spec, e)


def run_ray(specs: list[RunSpec], address: str, cpus_per_run: float, on_result: OnResult) -> None:
    """Each run a Ray task asking for ``cpus_per_run`` CPUs, on the cluster at ``address``
    ('auto': the one this machine belongs to, as ``ray start`` left it)."""
    import ray

    ray.init(
        address=address,
        log_to_driver=False,
        runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}},
    )
    try:
        task = ray.remote(num_cpus=cpus_per_run, max_retries=1)(execute)
        pending = {task.remote(asdict(s)): s for s in specs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                spec = pending.pop(ref)
                try:
                    on_result(spec, ray.get(ref))
                except Exception as e:
                    on_result(spec, e)
    finally:
        ray.shutdown()


def sweep(
    cfg: SweepConfig,
    results: Path,
    parallel: int = 2,
    ray_address: str | None = None,
    runs_dir: str | Path | None = None,
    log: Callable[[str], None] = print,
) -> list[dict]:
    """Run the grid (skipping finished runs) and keep ``results`` up to date; returns the rows."""
    specs = plan(cfg, runs_dir)
    rows: dict[str, dict] = {}
    curves: dict[str, list[dict]] = {}
    table_rows, table_curves = tabled_rows(results)
    todo = []
    for s in specs:
        done, tabled = finished_row(s), tabled_row(s, table_rows)
        if done is not None:
            rows[s.run], curves[s.run] = done["row"], done["curve"]
        elif tabled is not None:
            rows[s.run], curves[s.run] = tabled, table_curves.get(s.run, [])
        else:
            todo.append(s)
    log(
        f"[sweep {cfg.name}] {len(specs)} runs: {len(rows)} finished, {len(todo)} to run"
        + (f" on Ray ({ray_address})" if ray_address else f", {parallel} at a time")
    )
    t0 = time.time()
    failed: list[str] = []

    def on_result(spec: RunSpec, res: dict | BaseException) -> None:
        if isinstance(res, BaseException):
            failed.append(spec.run)
            log(
                f"[sweep {cfg.name}] FAILED {spec.run}: {type(res).__name__}: {res} "
                f"(its log: {spec.run_dir}; rerun the sweep to retry it)"
            )
            return
        r = res["row"]
        rows[r["run"]], curves[r["run"]] = r, res["curve"]
        write_tables(rows.values(), [c for cs in curves.values() for c in cs], results)
        log(
            f"[sweep {cfg.name}] [{len(rows)}/{len(specs)}] {r['run']}: {r['env_steps']} env steps, "
            f"final win {r['final_win_rate']:.3f} ({r['eval_episodes']} ep), best {r['best_win_rate']:.3f}, "
            f"kills/unit {r['final_kills_per_unit']:.2f}, {r['wall_s']:.0f} s run "
            f"({time.time() - t0:.0f} s into the sweep)"
        )

    if rows:
        write_tables(rows.values(), [c for cs in curves.values() for c in cs], results)
    if todo:
        if ray_address:
            run_ray(todo, ray_address, cfg.cpus_per_run, on_result)
        else:
            run_local(todo, parallel, on_result)
    if failed:
        raise SweepError(f"{len(failed)} of {len(specs)} runs failed: {failed}")
    return [rows[s.run] for s in specs]


class SweepError(RuntimeError):
    """Some runs of a sweep failed (the others' rows are in the results table)."""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="ivrl_sweep",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "sweep", help="sweep file (studies/<name>/sweep.yaml), a study folder or a study's name"
    )
    p.add_argument("--parallel", type=int, default=2, help="local runs at a time (default 2)")
    p.add_argument(
        "--ray",
        default=None,
        metavar="auto|ADDRESS",
        help="run on a Ray cluster instead: 'auto' (this machine's, after `ray start`) "
        "or the head's address host:port",
    )
    p.add_argument(
        "--results",
        default=None,
        help="results CSV (default beside the sweep file: results.csv for sweep.yaml, else "
        "<sweep file stem>.csv; the curves beside it)",
    )
    p.add_argument(
        "--runs-dir", default=None, help="parent of the run folders (default: the sweep's)"
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the runs and their state, run nothing"
    )
    a = p.parse_args(argv)
    try:
        path = sweep_path(a.sweep)
        cfg = load_sweep(path)
        specs = plan(cfg, a.runs_dir)
    except ConfigError as e:
        print(f"ivrl_sweep: error: {e}", file=sys.stderr)
        return 2
    # a study's sweep.yaml: results.csv (and curves.csv); any other sweep file X.yaml: X.csv
    default = "results.csv" if path.stem == "sweep" else f"{path.stem}.csv"
    results = Path(a.results) if a.results else path.parent / default
    if a.dry_run:
        table_rows, _ = tabled_rows(results)
        for s in specs:
            state = ["new", "resume"][(Path(s.run_dir) / "checkpoint.pt").exists()]
            if finished_row(s) or tabled_row(s, table_rows):
                state = "finished" if finished_row(s) else "finished (results table)"
            print(f"{s.run:60s} {s.env_steps:8d} steps  {state}")
        return 0
    try:
        sweep(cfg, results, a.parallel, a.ray, a.runs_dir)
    except SweepError as e:
        print(f"ivrl_sweep: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
