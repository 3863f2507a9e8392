"""needs_trace: per robot-step needs weights beside health / battery / enemies, and their statistics."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from ivrl_ros.learning.algo_config import algo_with_overrides
from ivrl_ros.learning.needs_trace import enemies_in_sight, main, statistics, trace
from ivrl_ros.learning.training_state import TrainingState

SCENARIO = "heterogeneous_melee"


def test_enemies_in_sight_counts_live_opponents_within_each_robots_range():
    snap = SimpleNamespace(
        n_agents=2,
        pos=np.array([[0.0, 0.0], [10.0, 0.0], [3.0, 0.0], [4.0, 0.0]]),
        alive=np.array([True, True, True, False]),
    )
    # robot 0 sees the live opponent at 3 m (the one at 4 m is dead); robot 1 (sight 5 m) sees none
    assert enemies_in_sight(snap, np.array([5.0, 5.0, 9.0, 9.0])).tolist() == [1, 0]
    assert enemies_in_sight(snap, np.array([2.0, 7.0, 9.0, 9.0])).tolist() == [0, 1]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("trace") / "checkpoint.pt"
    algo = algo_with_overrides("ivdac_mix", ["needs_init=coward"])  # a character's initial needs
    TrainingState.fresh(SCENARIO, algo, seed=0).save(path)
    return path


def test_trace_rows_are_live_robot_steps_of_the_checkpoints_policy(checkpoint):
    rows, names = trace(checkpoint, episodes=2, seed=5)
    assert names == ["team", "safety", "damage", "kills"]
    assert {r["episode"] for r in rows} == {0, 1}
    w = np.array([[r[f"w_{k}"] for k in names] for r in rows])
    assert np.allclose(w.sum(1), 1, atol=1e-5)
    assert w[:, 1].mean() > 0.5  # a fresh needs head starts at the Coward prior (safety 0.6)
    health = np.array([r["health"] for r in rows])
    assert ((health > 0) & (health <= 1)).all()  # dead robots are not traced
    assert all(0 <= r["enemies"] <= 10 for r in rows)
    stats = statistics(rows, names)
    assert stats["robot_steps"] == len(rows) and stats["episodes"] == 2
    assert stats["corr"]["safety"]["battery"] is None  # battery is constant in combat
    bands = stats["by_health"]["safety"].values()
    assert sum(b["n"] for b in bands if b) == len(rows)
    again, _ = trace(checkpoint, episodes=2, seed=5)
    assert again == rows  # greedy and seeded: reproducible


def test_cli_writes_plot_csv_and_json(checkpoint, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    assert (
        main(
            [
                str(checkpoint),
                "--episodes",
                "1",
                "--plot",
                str(out / "t.png"),
                "--csv",
                str(out / "t.csv"),
                "--json",
                str(out / "t.json"),
            ]
        )
        == 0
    )
    assert (out / "t.png").stat().st_size > 10_000
    stats = json.loads((out / "t.json").read_text())
    assert stats["episodes"] == 1 and set(stats["mean"]) == {"team", "safety", "damage", "kills"}
    assert (out / "t.csv").read_text().splitlines()[0].startswith("episode,t,agent,kind,health")
    with pytest.raises(SystemExit):
        main([str(checkpoint), "--episodes", "0"])
