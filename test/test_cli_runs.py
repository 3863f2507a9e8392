"""ivrl_train's run folders (never overwritten: --resume / --force), its --config lookup and
--help, evaluate's env, and the ints a third-party env's ``step`` receives, through the installed
commands."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_helpers import TINY, assert_one_line_error, run

from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning import run_folder
from ivrl_ros.learning.evaluate import evaluate, run_env_overrides
from ivrl_ros.learning.metrics import read_csv
from ivrl_ros.learning.train import main as train_main
from ivrl_ros.learning.training_state import TrainingState
from sim.config import ConfigError
from sim.paths import CONFIG_DIR

pytestmark = pytest.mark.timeout(300)


def snapshot(run_dir: Path) -> dict[str, bytes]:
    """Every file of a run folder (tb/ included) -> its bytes."""
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_a_second_run_into_a_run_folder_is_refused_and_nothing_is_lost(tmp_path):
    first = run("ivrl_train", "--seed", "3", *TINY, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    run_dir = tmp_path / "runs" / "ivdac_mix_homogeneous_long_range_s3"
    lines = [ln for ln in first.stdout.splitlines() if ln.startswith("ivrl_train: run folder")]
    assert len(lines) == 2 and all(str(run_dir.relative_to(tmp_path)) in ln for ln in lines)
    before = snapshot(run_dir)
    assert {"checkpoint.pt", "best.pt", "eval.csv"} <= set(before)
    assert len([k for k in before if k.startswith("tb/")]) == 1
    # the same command again, with a smaller budget: refused, the first run untouched
    again = run("ivrl_train", "--seed", "3", *TINY, "--set", "total_env_steps=50", cwd=tmp_path)
    err = assert_one_line_error(again, "already holds", "--resume", "--force")
    assert str(run_dir.relative_to(tmp_path)) in err
    assert snapshot(run_dir) == before


@pytest.mark.slow
def test_force_replaces_the_run_and_nothing_else(tmp_path):
    run_dir = tmp_path / "r"
    # the first run is made in-process (quicker); the command under test is the installed one
    assert train_main(["--run-dir", str(run_dir), *TINY, "--set", "total_env_steps=200"]) == 0
    old_steps = [int(float(r["env_steps"])) for r in read_csv(run_dir / "eval.csv")]
    (run_dir / "notes.txt").write_text("mine")  # not a run file: --force leaves it
    forced = run("ivrl_train", "--run-dir", "r", "--force", *TINY, cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    steps = [int(float(r["env_steps"])) for r in read_csv(run_dir / "eval.csv")]
    assert steps[0] == 0 and max(steps) < max(old_steps)  # a fresh curve, not appended
    assert len(list((run_dir / "tb").iterdir())) == 1  # one TensorBoard file, the new run's
    assert (run_dir / "notes.txt").read_text() == "mine"


@pytest.mark.slow
def test_resume_continues_the_run_and_a_spent_budget_is_refused(tmp_path):
    run_dir = tmp_path / "r"
    assert train_main(["--run-dir", str(run_dir), *TINY]) == 0
    resumed = run("ivrl_train", "--resume", "r", "--set", "total_env_steps=200", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert "resumed at" in resumed.stdout
    steps = [int(float(r["env_steps"])) for r in read_csv(run_dir / "eval.csv")]
    assert steps == sorted(set(steps)) and max(steps) >= 200
    # resuming a run that has spent its budget says how to raise it
    done = run("ivrl_train", "--resume", "r", cwd=tmp_path)
    assert_one_line_error(done, "its whole budget", "--set total_env_steps=")


@pytest.mark.slow
def test_resume_and_force_misuse_are_one_line_errors(tmp_path):
    assert_one_line_error(
        run("ivrl_train", "--resume", "nowhere", cwd=tmp_path), "no such run folder"
    )
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "config.yaml").write_text("seed: 0\n")
    assert_one_line_error(
        run("ivrl_train", "--resume", "half", "--seed", "2", cwd=tmp_path), "drop --seed"
    )
    assert_one_line_error(
        run("ivrl_train", "--resume", "half", cwd=tmp_path), "no checkpoint.pt", "--force"
    )


@pytest.mark.slow
def test_relative_config_is_found_in_the_installed_share(tmp_path):
    # from a folder without config/: config/train_fast.yaml is the installed share's file
    out = run(
        "ivrl_train",
        "--config",
        "config/train_fast.yaml",
        "--run-dir",
        "fast",
        *TINY,
        "--set",
        "vec_mode=inproc",
        "--set",
        "minibatch_episodes=0",
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    cfg = (tmp_path / "fast" / "config.yaml").read_text()
    assert "algorithm: ivdac_mix_fast" in cfg
    missing = run("ivrl_train", "--config", "config/train_fsat.yaml", cwd=tmp_path)
    assert_one_line_error(missing, "no such file", "did you mean 'train_fast.yaml'")


def test_find_config_prefers_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run_folder.find_config("config/train.yaml") == CONFIG_DIR / "train.yaml"
    assert run_folder.find_config("train_fast.yaml") == CONFIG_DIR / "train_fast.yaml"
    (tmp_path / "config").mkdir()
    (tmp_path / "config" / "train.yaml").write_text("seed: 5\n")
    assert run_folder.find_config("config/train.yaml") == Path("config/train.yaml")
    with pytest.raises(ConfigError, match="a folder"):
        run_folder.find_config("config")


def test_help_names_the_config_fields_and_the_run_folder_rules(tmp_path):
    out = run("ivrl_train", "--help", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    for word in (
        "total_env_steps",
        "eval_every",
        "eval_episodes",
        "batch_episodes",
        "algo.FIELD",
        "algo.lr",
        "--resume",
        "--force",
        "never overwritten",
        "500000",  # train.yaml's budget
    ):
        assert word in out.stdout, word


def test_evaluate_runs_the_env_the_run_trained_on(tmp_path):
    over = {"episode_limit": 7}
    state = TrainingState.fresh("homogeneous_long_range", "vdac_mix", 0, over)
    path = state.save(tmp_path / "a" / "checkpoint.pt", train_config={"env_overrides": over})
    assert run_env_overrides(path) == over
    assert evaluate(path, episodes=4, n_envs=2)["ep_len"] <= 7  # the default limit is 60
    # a checkpoint without its train config (e.g. copied): the run folder's config.yaml
    bare = state.save(tmp_path / "b" / "best.pt")
    (tmp_path / "b" / "config.yaml").write_text("env_overrides: {episode_limit: 5}\n")
    assert run_env_overrides(bare) == {"episode_limit": 5}
    assert evaluate(tmp_path / "b" / "best.pt", episodes=2, n_envs=2)["ep_len"] <= 5
    out = run("ivrl_eval", str(path), "--episodes", "2", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["ep_len"] <= 7 and res["env_overrides"] == over
    # another world on top of the run's own: --set env_overrides.*
    limit3 = ("--set", "env_overrides.episode_limit=3")
    out = run("ivrl_eval", str(path), "--episodes", "2", *limit3, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["ep_len"] <= 3 and res["env_overrides"] == {"episode_limit": 3}
    out = run("ivrl_eval", str(path), "--set", "total_env_steps=3", cwd=tmp_path)
    assert_one_line_error(out, "changes only the world", "env_overrides.robustness")
    out = run("ivrl_eval", str(path), "--set", "env_overrides.robustnes.x=1", cwd=tmp_path)
    assert_one_line_error(out, "robustnes")


STRICT_ENV = '''
import numpy as np


class Strict:
    """An env that, like many third-party ones, insists on plain Python ints."""

    def __init__(self, seed=0):
        self.t = 0

    def get_env_info(self):
        return {"n_agents": 2, "obs_shape": 3, "state_shape": 3, "n_actions": 3,
                "episode_limit": 5}

    def reset(self, seed=None):
        self.t = 0

    def get_obs(self):
        return np.ones((2, 3), np.float32)

    def get_state(self):
        return np.ones(3, np.float32)

    def get_avail_actions(self):
        return np.ones((2, 3), np.int8)

    def step(self, actions):
        assert all(type(a) is int for a in actions), [type(a) for a in actions]
        self.t += 1
        return 0.0, self.t >= 5, {"episode_limit": self.t >= 5}


def make_env(seed=0, **kw):
    return Strict(seed)
'''


@pytest.mark.slow
def test_an_env_of_your_own_gets_plain_python_ints(tmp_path):
    (tmp_path / "strict_env.py").write_text(STRICT_ENV)
    out = run(
        "ivrl_train",
        "--env",
        "strict_env:make_env",
        "--algo",
        "vdac_mix",
        "--run-dir",
        "s",
        *TINY,
        "--set",
        "total_env_steps=20",
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads((tmp_path / "s" / "summary.json").read_text())["env_steps"] >= 20
    assert ckpt.load_checkpoint(tmp_path / "s")["env_info"]["n_agents"] == 2


def test_sweep_starts_a_run_without_a_usable_checkpoint_afresh(tmp_path):
    from dataclasses import asdict

    import yaml

    from ivrl_ros.learning import sweep as sw

    grid = {
        "name": "t",
        "algorithms": ["vdac_mix"],
        "scenarios": {"homogeneous_long_range": 100},
        "seeds": [0],
        "reeval_episodes": 0,
        "overrides": [o for o in TINY if o != "--set"] + ["tensorboard=false"],
    }
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(grid))
    (spec,) = sw.plan(sw.load_sweep(tmp_path / "t.yaml"), tmp_path / "runs")
    # what a killed run leaves: rows logged past its last checkpoint, which is torn
    run_dir = Path(spec.run_dir)
    run_dir.mkdir(parents=True)
    (run_dir / "eval.csv").write_text("env_steps,win_rate\n0,0.0\n5000,0.5\n")
    (run_dir / "checkpoint.pt").write_bytes(b"PK\x03\x04torn")
    sw.execute(asdict(spec))
    steps = [int(float(r["env_steps"])) for r in read_csv(run_dir / "eval.csv")]
    assert steps == sorted(set(steps)) and max(steps) < 5000  # no rows of the old run
    assert ckpt.load_checkpoint(run_dir)["train_state"]["env_steps"] >= 100
