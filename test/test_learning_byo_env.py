"""Your own SMAC-style env (learning.envs): the example env trains with a VDAC and an IVDAC
algorithm and its checkpoints re-evaluate; envs without utilities, with SMAC's info keys or
without episode_limit in their infos follow the documented contract; errors say what is missing."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ivrl_ros.learning import envs
from ivrl_ros.learning.config import CONFIG_DIR, build_train_config
from ivrl_ros.learning.evaluate import evaluate
from ivrl_ros.learning.train import Trainer, main
from sim.config import ConfigError

pytestmark = pytest.mark.timeout(300)
EXAMPLE = "examples.rendezvous_env:make_env"


class NoUtilitiesSmac:
    """A SMAC-like env: no needs, SMAC's info keys, and no episode_limit flag in its infos."""

    def __init__(self, seed=0, limit=5):
        self.limit, self.t = limit, 0

    def get_env_info(self):
        return {
            "n_agents": 2,
            "obs_shape": 3,
            "state_shape": 4,
            "n_actions": 3,
            "episode_limit": self.limit,
            "n_enemies": 4,
        }

    def reset(self, seed=None):
        self.t = 0  # returns nothing, like older SMAC

    def get_obs(self):
        return np.ones((2, 3), np.float32) * self.t

    def get_state(self):
        return np.zeros(4, np.float32)

    def get_avail_actions(self):
        return np.array([[0, 1, 1], [0, 1, 1]])

    def step(self, actions):
        self.t += 1
        return 1.0, self.t >= self.limit, {"dead_enemies": 1, "dead_allies": 2}


def no_utilities_env(seed=0, **kw):
    return NoUtilitiesSmac(seed, **kw)


def cfg_for(tmp_path, algo, steps, *extra):
    return build_train_config(
        CONFIG_DIR / "train.yaml",
        algo,
        EXAMPLE,
        0,
        [
            f"total_env_steps={steps}",
            "eval_every=1000000",
            "eval_episodes=16",
            "tensorboard=false",
            "progress=false",
            f"runs_dir={tmp_path}",
            *extra,
        ],
    )


def test_contract_env_translates_smac_keys_and_infers_time_limit_truncations():
    env = envs.ContractEnv(NoUtilitiesSmac(limit=2), "test")
    info = env.get_env_info()
    assert (
        info["n_needs"] == 1
        and info["need_names"] == [envs.NO_NEEDS]
        and not info["reports_utilities"]
    )
    obs, state = env.reset(seed=1)
    assert obs.shape == (2, 3) and state.shape == (4,)
    _, done, step_info = env.step([1, 1])
    assert not done and step_info["enemies_killed"] == 1 and step_info["allies_dead"] == 2
    assert step_info["utilities"].shape == (2, 1) and not step_info["utilities"].any()
    with pytest.warns(UserWarning, match="time-limit truncation"):
        _, done, step_info = env.step([1, 1])
    assert done and step_info["episode_limit"]


def test_example_env_trains_a_run_that_evaluates_from_its_checkpoint(tmp_path):
    summary = Trainer(cfg_for(tmp_path, "ivdac_mix", 1500)).train()
    assert summary["env_steps"] >= 1500 and summary["scenario"] == EXAMPLE
    ev = evaluate(
        tmp_path / f"ivdac_mix_{EXAMPLE.replace(':', '-')}_s0" / "checkpoint.pt", episodes=8
    )
    assert ev["episodes"] == 8 and 0.0 <= ev["win_rate"] <= 1.0


def test_vdac_trains_without_utilities_ivdac_refuses_with_the_reason(tmp_path, capsys):
    spec = f"{__name__}:no_utilities_env"
    common = [
        "--set",
        "total_env_steps=200",
        "--set",
        "eval_every=1000000",
        "--set",
        "eval_episodes=2",
        "--set",
        "tensorboard=false",
        "--set",
        "progress=false",
        "--set",
        f"runs_dir={tmp_path}",
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["--env", spec, "--algo", "vdac_mix", *common]) == 0
        assert main(["--env", spec, "--algo", "ivdac_mix", *common]) == 2
    err = capsys.readouterr().err
    assert "learns from need utilities" in err and "info needs 'utilities'" in err


def test_presets_by_name_only_for_project_scenarios_explicit_weights_anywhere(tmp_path, capsys):
    common = [
        "--set",
        "total_env_steps=100",
        "--set",
        "eval_every=1000000",
        "--set",
        "eval_episodes=2",
        "--set",
        "tensorboard=false",
        "--set",
        "progress=false",
        "--set",
        f"runs_dir={tmp_path}",
    ]
    assert main(["--env", EXAMPLE, "--algo", "ivrl_neutral", *common]) == 2
    assert "give the weights, one per need ['team', 'progress']" in capsys.readouterr().err
    assert (
        main(
            [
                "--env",
                EXAMPLE,
                "--algo",
                "ivrl_neutral",
                "--set",
                "algo.character=[0.3, 0.7]",
                *common,
            ]
        )
        == 0
    )


def test_unknown_factories_and_both_flags_are_errors(capsys):
    assert main(["--env", "examples.rendezvous_env:nope"]) == 2
    assert "has no attribute 'nope'" in capsys.readouterr().err
    assert main(["--env", EXAMPLE, "--scenario", "heterogeneous_melee"]) == 2
    with pytest.raises(ConfigError, match="nor an env factory"):
        envs.check_scenario("heterogeneous_mele")


def test_wall_clock_budget_stops_the_run(tmp_path):
    summary = Trainer(cfg_for(tmp_path, "vdac_mix", 10_000_000, "max_wall_minutes=0.05")).train()
    assert summary["stopped"] == "max_wall_minutes" and summary["env_steps"] < 10_000_000
    assert summary["wall_s"] < 60


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["vdac_mix", "ivdac_mix"])
def test_example_env_is_learned_by_vdac_and_ivdac(tmp_path, algo):
    # measured, seed 0, 20k env steps: vdac_mix 0.875, ivdac_mix 1.0 greedy (random play ~0.06)
    ev = Trainer(cfg_for(tmp_path, algo, 20_000)).train()["final_eval"]
    assert ev["win_rate"] >= 0.5, ev


def test_open_loop_override_wraps_a_users_env():
    """``env_overrides.open_loop`` is the open-loop check on any env: the factory never sees the
    key and every observation is [one-hot id, t / limit]."""
    env = envs.make_env(EXAMPLE, 0, {"open_loop": True})
    info = env.get_env_info()
    n, limit = info["n_agents"], info["episode_limit"]
    assert info["obs_shape"] == n + 1
    env.reset()
    env.step([0] * n)
    obs = np.asarray(env.get_obs())
    assert obs.shape == (n, n + 1)
    np.testing.assert_allclose(obs[:, :n], np.eye(n))
    np.testing.assert_allclose(obs[:, n], 1.0 / limit, rtol=1e-6)


@pytest.mark.slow
def test_open_loop_run_on_a_users_env(tmp_path):
    summary = Trainer(cfg_for(tmp_path, "vdac_mix", 300, "env_overrides.open_loop=true")).train()
    assert summary["env_steps"] >= 300
