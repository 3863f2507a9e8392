"""ivrl_sweep: a grid of real (tiny) runs on the local pool and on a local Ray instance gives the
same results rows; finished runs are skipped, an unfinished one resumes; typos fail up front."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from ray_cluster import local_ray_head

from ivrl_ros.learning import results_tables as rt
from ivrl_ros.learning import sweep as sw
from sim.config import ConfigError

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.timeout(600)

GRID = {
    "name": "tiny",
    "algorithms": ["vdac_sum", "qmix"],
    "scenarios": {"homogeneous_long_range": 1200, "outnumbered_long_range": 1200},
    "seeds": [0, 1],
    "reeval_episodes": 6,
    "overrides": [
        "eval_every=600",
        "eval_episodes=4",
        "batch_episodes=4",
        "tensorboard=false",
    ],
}


def write_grid(tmp: Path, **over) -> Path:
    p = tmp / "tiny.yaml"
    p.write_text(yaml.safe_dump({**GRID, **over}))
    return p


def read_rows(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def write_rows(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rt.RESULT_FIELDS))
        w.writeheader()
        w.writerows(rows)


def deterministic(rows):
    return [{k: r[k] for k in rt.DETERMINISTIC_FIELDS} for r in rows]


@pytest.fixture(scope="module")
def local_grid(tmp_path_factory):
    """The 2 x 2 x 2 grid run once on the local pool: (sweep file, results CSV, runs dir, log)."""
    tmp = tmp_path_factory.mktemp("sweep")
    grid = write_grid(tmp)
    results, runs = tmp / "local.csv", tmp / "runs"
    logs: list[str] = []
    rows = sw.sweep(sw.load_sweep(grid), results, parallel=2, runs_dir=runs, log=logs.append)
    assert len(rows) == 8
    return grid, results, runs, logs


@pytest.mark.slow
def test_local_pool_runs_grid_then_skips_finished_and_resumes_unfinished(local_grid):
    grid, results, runs, first_logs = local_grid
    cfg = sw.load_sweep(grid)
    table = read_rows(results)
    assert {(r["algorithm"], r["scenario"], r["seed"]) for r in table} == {
        (a, s, str(k)) for a in GRID["algorithms"] for s in GRID["scenarios"] for k in (0, 1)
    }
    for r in table:
        assert int(r["env_steps"]) >= 1200 and int(r["eval_episodes"]) == 6
        assert 0.0 <= float(r["final_win_rate"]) <= 1.0
    curves = read_rows(rt.curves_path(results))
    assert {r["run"] for r in curves} == {r["run"] for r in table}
    assert sum(1 for line in first_logs if "] [" in line) == 8  # a progress line per run

    # rerun: nothing to do; then drop one run's result row: only that run is redone, resumed
    logs: list[str] = []
    sw.sweep(cfg, results, parallel=2, runs_dir=runs, log=logs.append)
    assert "8 finished, 0 to run" in logs[0]
    run_dir = runs / "tiny" / table[0]["run"]
    (run_dir / "row.json").unlink()
    logs.clear()
    sw.sweep(cfg, results, parallel=2, runs_dir=runs, log=logs.append)
    assert "8 finished, 0 to run" in logs[0]  # its row in the results table counts
    write_rows(results, table[1:])
    logs.clear()
    rows = sw.sweep(cfg, results, parallel=2, runs_dir=runs, log=logs.append)
    assert "7 finished, 1 to run" in logs[0] and len(rows) == 8
    assert (run_dir / "provenance_resume.json").exists()  # resumed from its checkpoint
    assert deterministic(read_rows(results)) == deterministic(table)


@pytest.mark.slow
def test_results_table_alone_carries_a_sweep_to_another_machine(local_grid, tmp_path):
    """No run folders (a fresh clone): the committed table's rows are finished runs, unless the
    sweep now asks for a bigger budget or another re-evaluation."""
    grid, results, _, _ = local_grid
    copy = tmp_path / "copy.csv"
    copy.write_bytes(results.read_bytes())
    rt.curves_path(copy).write_bytes(rt.curves_path(results).read_bytes())
    fresh = tmp_path / "fresh_runs"
    logs: list[str] = []
    rows = sw.sweep(sw.load_sweep(grid), copy, parallel=2, runs_dir=fresh, log=logs.append)
    assert "8 finished, 0 to run" in logs[0] and not fresh.exists()
    by_run = lambda rs: sorted(deterministic(rs), key=lambda r: r["run"])
    assert by_run(rows) == by_run(read_rows(results))
    assert read_rows(rt.curves_path(copy)) == read_rows(rt.curves_path(results))
    specs = sw.plan(sw.load_sweep(write_grid(tmp_path, reeval_episodes=7)), fresh)
    table, _ = rt.tabled_rows(copy)
    assert all(sw.tabled_row(s, table) is None for s in specs)
    bigger = sw.plan(
        sw.load_sweep(
            write_grid(
                tmp_path, scenarios={"homogeneous_long_range": 5000, "outnumbered_long_range": 1200}
            )
        ),
        fresh,
    )
    assert [s.scenario for s in bigger if sw.tabled_row(s, table) is None] == [
        "homogeneous_long_range"
    ] * 4


def test_typos_fail_before_any_run(tmp_path):
    with pytest.raises(ConfigError, match="unknown algorithm 'qmx'"):
        sw.plan(sw.load_sweep(write_grid(tmp_path, algorithms=["qmx"])), tmp_path)
    with pytest.raises(ConfigError, match="unknown key"):
        sw.load_sweep(write_grid(tmp_path, seed=[0]))
    with pytest.raises(ConfigError, match="eval_evry"):
        sw.plan(sw.load_sweep(write_grid(tmp_path, overrides=["eval_evry=5"])), tmp_path)
    assert not (tmp_path / "tiny").exists()


@pytest.mark.slow
def test_a_study_folder_runs_its_own_config_and_keeps_its_tables(tmp_path):
    """An algorithm entry that is a YAML path resolves against the sweep file; the run is named
    after the file and trains with it; the tables land beside the sweep file."""
    study = tmp_path / "studies" / "mini"
    (study / "configs").mkdir(parents=True)
    (study / "configs" / "vdac_sum_lr2.yaml").write_text("base: vdac_sum\nlr: 0.002\n")
    grid = dict(GRID, name="mini", algorithms=["configs/vdac_sum_lr2.yaml"], seeds=[0])
    grid["scenarios"] = {"homogeneous_long_range": 600}
    (study / "sweep.yaml").write_text(yaml.safe_dump(grid))
    runs = tmp_path / "runs"
    (spec,) = sw.plan(sw.load_sweep(study), runs)  # a study folder names its sweep.yaml
    assert spec.run == "vdac_sum_lr2_homogeneous_long_range_s0" and spec.algorithm == "vdac_sum_lr2"
    assert sw.main([str(study / "sweep.yaml"), "--runs-dir", str(runs)]) == 0
    (row,) = read_rows(study / "results.csv")
    assert row["algorithm"] == "vdac_sum_lr2" and int(row["env_steps"]) >= 600
    assert {r["run"] for r in read_rows(study / "curves.csv")} == {row["run"]}
    cfg = yaml.safe_load(open(runs / "mini" / spec.run / "config.yaml"))
    assert cfg["algo"]["lr"] == 0.002 and cfg["algo"]["name"] == "vdac_sum_lr2"
    (study / "sweep.yaml").write_text(yaml.safe_dump(dict(grid, algorithms=["configs/nope.yaml"])))
    with pytest.raises(ConfigError, match="algorithm file 'configs/nope.yaml' not found"):
        sw.load_sweep(study / "sweep.yaml")
    assert sw.main([str(tmp_path / "no_such_study")]) == 2


@pytest.mark.slow
def test_every_study_sweep_plans_at_head(tmp_path):
    """Each study's sweep file builds every run's config with the code of this commit (what
    `ivrl_sweep studies/<name>/sweep.yaml` needs), a study's own configs included. A study with
    no training runs of its own (sim_to_real plays other studies' checkpoints) has its script."""
    studies = sorted(p for p in (REPO / "studies").iterdir() if p.is_dir())
    assert len(studies) >= 8
    for p in studies:
        assert (p / "sweep.yaml").exists() or any(p.glob("*.py")), f"{p}: nothing reproduces it"
    sweeps = [p for d in studies for p in d.glob("*.yaml")]
    for p in sweeps:
        specs = sw.plan(sw.load_sweep(p), tmp_path)
        assert specs and all(s.run_dir.startswith(str(tmp_path)) for s in specs), p
    assert not any(tmp_path.iterdir())  # planning runs nothing


@pytest.mark.slow
def test_ray_cluster_gives_the_local_pools_rows(local_grid, tmp_path):
    pytest.importorskip("ray")
    grid, local_results, _, _ = local_grid
    with local_ray_head() as (address, env):
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "ivrl_ros.learning.sweep",
                str(grid),
                "--ray",
                address,
                "--results",
                str(tmp_path / "ray.csv"),
                "--runs-dir",
                str(tmp_path / "runs"),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=400,
        )
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"on Ray ({address})" in out.stdout
    assert deterministic(read_rows(tmp_path / "ray.csv")) == deterministic(read_rows(local_results))
