"""Trainer CLI end to end on a tiny budget: run folder, logs, plots, checkpoint, --resume."""

import json

import numpy as np
import pytest

from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.evaluate import evaluate
from ivrl_ros.learning.metrics import read_csv
from ivrl_ros.learning.train import main

TINY = [
    "--set",
    "total_env_steps=400",
    "--set",
    "eval_every=200",
    "--set",
    "eval_episodes=4",
    "--set",
    "batch_episodes=4",
    "--set",
    "log_every=100",
    "--set",
    "checkpoint_every=200",
    "--set",
    "tensorboard=false",
    "--set",
    "progress=false",
]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ivdac_mix", "vdac_sum", "ivrl_coward"])
def test_train_resume_and_checkpoint_for_agents(tmp_path, algo):
    run = tmp_path / "run"
    assert main(["--algo", algo, "--run-dir", str(run), *TINY]) == 0
    for f in (
        "config.yaml",
        "train.csv",
        "eval.csv",
        "checkpoint.pt",
        "best.pt",
        "summary.json",
        "learning_curve.png",
    ):
        assert (run / f).exists(), f
    s1 = json.loads((run / "summary.json").read_text())
    assert s1["env_steps"] >= 400
    prov = json.loads((run / "provenance.json").read_text())  # which code and which machine
    assert len(prov["commit"]) in (0, 40) and prov["cpu"] and prov["cpu_capability"]
    ev = read_csv(run / "eval.csv")
    assert {"win_rate", "kills_per_unit", "ext_return", "w_team", "w_safety"} <= set(ev[0])
    best = ckpt.load_checkpoint(run / "best.pt")
    assert best["train_state"]["best_eval"]["win_rate"] == s1["best_win_rate"]
    data = ckpt.load_checkpoint(run / "checkpoint.pt")
    assert {
        "actor",
        "learner",
        "optimizer",
        "algo",
        "env_info",
        "policy_version",
        "train_state",
    } <= set(data)
    # what an agent node does: load the checkpoint, act for its own agent id
    actor = Actor.from_checkpoint(run / "checkpoint.pt")
    assert actor.version == data["policy_version"] > 0
    info = data["env_info"]
    avail = np.ones((1, info["n_actions"]), np.int8)
    a, w, h = actor.act(
        np.zeros((1, info["obs_shape"]), np.float32), avail, [0], actor.initial_hidden(1)
    )
    assert 0 <= a[0] < info["n_actions"] and abs(float(w.sum()) - 1) < 1e-5
    ev = evaluate(run, episodes=4, n_envs=2)
    assert ev["episodes"] == 4 and 0.0 <= ev["win_rate"] <= 1.0 and "w_team" in ev
    assert 0 <= ev["allies_lost"] <= info["n_agents"] and ev["ep_len"] > 0
    if algo == "ivrl_coward":
        assert w[0, 1] == pytest.approx(0.6, abs=1e-5)  # the coward preset weighs safety
    # resume to a larger budget: counters continue, optimiser restored, logs not duplicated
    assert main(["--resume", str(run), "--set", "total_env_steps=800"]) == 0
    s2 = json.loads((run / "summary.json").read_text())
    assert s2["env_steps"] >= 800 and s2["updates"] > s1["updates"]
    steps = [float(r["env_steps"]) for r in read_csv(run / "eval.csv")]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)


def test_bad_config_is_a_clear_error(tmp_path, capsys):
    assert main(["--run-dir", str(tmp_path / "r"), "--set", "algo.lrr=1"]) == 2
    assert "lrr" in capsys.readouterr().err
    assert main(["--resume", str(tmp_path / "nothing")]) == 2


@pytest.mark.slow
def test_training_does_not_depend_on_how_often_it_is_evaluated(tmp_path):
    # an arena's physics carries contact state from one episode to the next; the greedy
    # evaluations run in arenas of their own, so the training episodes never see them
    def final_weights(eval_every: int, name: str) -> dict:
        run = tmp_path / name
        args = [
            "--scenario",
            "cooperative_mission",
            "--seed",
            "2",
            "--run-dir",
            str(run),
            *TINY,
            "--set",
            "total_env_steps=1500",
            "--set",
            f"eval_every={eval_every}",
        ]
        assert main(args) == 0
        return ckpt.load_checkpoint(run / "checkpoint.pt")["actor"]

    often, once = final_weights(300, "often"), final_weights(10**6, "once")
    assert often.keys() == once.keys()
    for k in often:
        assert np.array_equal(often[k].numpy(), once[k].numpy()), k
