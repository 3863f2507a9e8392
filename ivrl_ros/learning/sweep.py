"""Experiment grids: algorithm x scenario x seed (x variant) as independent, resumable runs.

    ivrl_sweep config/sweeps/baselines_study.yaml [--parallel 2] [--ray auto|ADDRESS] [--dry-run]

Every run is one fast-trainer run (``train.Trainer``) followed by a greedy re-evaluation of its
final policy (``evaluate``, ``reeval_episodes`` fresh episodes). A finished run leaves
``row.json`` in its folder and is skipped next time, and so is a run whose row is already in the
results table (with the same budget and re-evaluation: the committed table carries a campaign
across machines and sessions); an unfinished one resumes from its checkpoint. After every
finished run the driver rewrites the results table (one row per run) and
the curves table (the run's greedy evaluations against env steps), which is all ``ivrl_report``
needs. Runs go to a local pool of worker processes (fresh interpreter per run, niced, one torch
thread) or, with ``--ray``, to a Ray cluster as tasks with ``cpus_per_run`` CPUs each.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from sim.config import ConfigError, from_dict, load_yaml

from .config import CONFIG_DIR, build_train_config

SWEEP_DIR = CONFIG_DIR / "sweeps"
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


@dataclass
class SweepConfig:
    """A grid of runs (``config/sweeps/<name>.yaml``)."""

    name: str
    """the sweep's name: its runs go to <runs_dir>/<name>/, its tables to docs/results/<name>*.csv"""
    algorithms: list[str]
    """algorithm files (config/algorithms/<name>.yaml)"""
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
    variant: str
    scenario: str
    seed: int
    env_steps: int
    run_dir: str
    overrides: list[str]
    reeval_episodes: int
    reeval_seed: int


def load_sweep(path_or_name: str | Path) -> SweepConfig:
    """A sweep file: a path, or a name in config/sweeps/."""
    p = Path(path_or_name)
    if not p.suffix:
        p = SWEEP_DIR / f"{path_or_name}.yaml"
    if not p.exists():
        known = sorted(q.stem for q in SWEEP_DIR.glob("*.yaml"))
        raise ConfigError(f"unknown sweep {str(path_or_name)!r}; known: {known}")
    return from_dict(SweepConfig, load_yaml(p), f"sweep {p.name}")


def plan(cfg: SweepConfig, runs_dir: str | Path | None = None) -> list[RunSpec]:
    """Every run of the grid, seed by seed (an interrupted sweep has every cell of its first
    seeds), then scenario, variant, algorithm. Each run's training config is built here, so a
    typo anywhere fails before the first run starts."""
    root = Path(runs_dir or cfg.runs_dir) / cfg.name
    specs = []
    for seed in cfg.seeds:
        for scenario, steps in cfg.scenarios.items():
            for variant, var_over in cfg.variants.items():
                for algo in cfg.algorithms:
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
                        build_train_config(CONFIG_DIR / "train.yaml", algo, scenario, seed, over)
                    except ConfigError as e:
                        raise ConfigError(f"sweep {cfg.name!r}, run {name}: {e}") from None
                    specs.append(
                        RunSpec(
                            name,
                            algo,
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
        CONFIG_DIR / "train.yaml", spec.algorithm, spec.scenario, spec.seed, spec.overrides
    )
    resume = (run_dir / "checkpoint.pt").exists()
    if resume:
        try:
            ckpt.load_checkpoint(run_dir / "checkpoint.pt")
        except ckpt.CheckpointError:
            resume = False  # a torn or foreign checkpoint: start the run again
    summary = Trainer(cfg, run_dir=run_dir, resume=resume).train()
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


def curves_path(results: Path) -> Path:
    """Where the curves table of a results table lives: <results stem>_curves.csv."""
    return results.with_name(f"{results.stem}_curves.csv")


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
    p.add_argument("sweep", help="sweep file (config/sweeps/<name>.yaml) or its name")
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
        help="results CSV (default docs/results/<name>.csv; curves beside it)",
    )
    p.add_argument(
        "--runs-dir", default=None, help="parent of the run folders (default: the sweep's)"
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the runs and their state, run nothing"
    )
    a = p.parse_args(argv)
    try:
        cfg = load_sweep(a.sweep)
        specs = plan(cfg, a.runs_dir)
    except ConfigError as e:
        print(f"ivrl_sweep: error: {e}", file=sys.stderr)
        return 2
    # relative to the working directory, like runs_dir (the repo root in the README's commands)
    results = Path(a.results) if a.results else Path("docs") / "results" / f"{cfg.name}.csv"
    if a.dry_run:
        table_rows, _ = tabled_rows(results)
        for s in specs:
            state = (
                "finished"
                if finished_row(s)
                else "finished (results table)"
                if tabled_row(s, table_rows)
                else "resume"
                if (Path(s.run_dir) / "checkpoint.pt").exists()
                else "new"
            )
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
