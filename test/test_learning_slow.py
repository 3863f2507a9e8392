"""Slow learning check (``-m slow``): a tiny IVDAC-mix budget clearly beats the random policy."""
import numpy as np
import pytest

import sim
from ivrl_ros.learning.config import CONFIG_DIR, build_train_config
from ivrl_ros.learning.train import Trainer

SCENARIO = "homogeneous_long_range"


def random_policy_metrics(episodes=32, seed=123):
    env = sim.make_env(SCENARIO, seed=seed)
    rng = np.random.default_rng(seed)
    wins, kills = 0, 0
    for _ in range(episodes):
        env.reset()
        while True:
            av = env.get_avail_actions()
            a = [int(rng.choice(np.flatnonzero(av[i]))) for i in range(env.n_agents)]
            _, term, info = env.step(a)
            if term:
                wins += bool(info["battle_won"])
                kills += info["enemies_killed"]
                break
    env.close()
    return wins / episodes, kills / episodes / env.n_agents


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_ivdac_mix_beats_random_on_homogeneous_long_range(tmp_path):
    cfg = build_train_config(CONFIG_DIR / "train.yaml", "ivdac_mix", SCENARIO, 0,
                             ["total_env_steps=30000", "eval_every=1000000", "eval_episodes=32",
                              "tensorboard=false", "progress=false", f"runs_dir={tmp_path}"])
    summary = Trainer(cfg).train()
    ev = summary["final_eval"]
    rand_win, rand_kills = random_policy_metrics()
    assert ev["win_rate"] >= rand_win + 0.3, (ev, rand_win)
    assert ev["kills_per_unit"] > rand_kills + 0.2, (ev, rand_kills)


BASELINE_BUDGETS = {"ia2c": 50_000, "coma": 100_000, "qmix": 30_000, "vdn": 30_000, "mappo": 20_000}
"""env steps at which seed 0 had passed 0.75 greedy win rate in a 100k-step (IA2C, COMA) or
30k-step run (runs/bl_check, eval every 10k): COMA's greedy policy fell to 0 between 30k and 70k
before recovering, so it gets the whole 100k"""


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("algo", sorted(BASELINE_BUDGETS))
def test_baseline_beats_random_on_homogeneous_long_range(algo, tmp_path):
    cfg = build_train_config(CONFIG_DIR / "train.yaml", algo, SCENARIO, 0,
                             [f"total_env_steps={BASELINE_BUDGETS[algo]}", "eval_every=1000000",
                              "eval_episodes=32", "tensorboard=false", "progress=false",
                              f"runs_dir={tmp_path}"])
    ev = Trainer(cfg).train()["final_eval"]
    rand_win, rand_kills = random_policy_metrics()
    assert ev["win_rate"] >= rand_win + 0.3, (ev, rand_win)
    assert ev["kills_per_unit"] > rand_kills + 0.2, (ev, rand_kills)
