"""sim.VecEnv: per env, bit-identical to sim.make_env with the same seed, on every scenario,
across resets (auto-reset, explicit reseeding); the batch API's shapes, finished-env handling
and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import sim
from sim.errors import ActionError

pytestmark = pytest.mark.timeout(300)


def _same_views(venv, singles, where):
    for e, env in enumerate(singles):
        assert np.array_equal(venv.get_obs()[e], env.get_obs()), (where, e, "obs")
        assert np.array_equal(venv.get_state()[e], env.get_state()), (where, e, "state")
        assert np.array_equal(venv.get_avail_actions()[e], env.get_avail_actions()), (
            where,
            e,
            "avail",
        )
        assert np.array_equal(venv.alive[e], env.alive), (where, e, "alive")


def _lockstep(name, policy, steps, n_envs=4, seed=7):
    """Drive a VecEnv (auto-reset) and n single envs with the same actions; compare everything."""
    venv = sim.VecEnv(name, n_envs, seed=seed)
    singles = [sim.make_env(name, seed=seed + e) for e in range(n_envs)]
    _same_views(venv, singles, "start")
    episodes = outcomes = 0
    for t in range(steps):
        actions = policy(singles, venv)
        reward, done, info = venv.step(actions)
        for e, env in enumerate(singles):
            r1, d1, i1 = env.step(actions[e])
            assert reward[e] == r1 and done[e] == d1, (name, t, e)
            assert np.array_equal(info["utilities"][e], i1["utilities"]), (name, t, e)
            for k in ("battle_won", "enemies_killed", "n_enemies", "allies_dead", "episode_limit"):
                assert info[k][e] == i1[k], (name, t, e, k)
            if d1:
                assert np.array_equal(info["final_obs"][e], env.get_obs())
                assert np.array_equal(info["final_state"][e], env.get_state())
                episodes += 1
                outcomes += not i1["episode_limit"]
                env.reset()
        _same_views(venv, singles, (name, t))
    return episodes, outcomes


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_bit_identical_to_single_envs_random_actions(name):
    rng = np.random.default_rng(0)

    def random_policy(singles, venv):
        av = venv.get_avail_actions()
        return np.argmax(rng.random(av.shape) * av, axis=2)

    episodes, _ = _lockstep(name, random_policy, steps=260)
    assert episodes >= 4  # the comparison went across auto-resets


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_bit_identical_to_single_envs_heuristic_team(name):
    """The scripted team fights (kills, deaths, wins, detonations): every rule is exercised."""
    pols = [sim.heuristic_policy(name) for _ in range(3)]

    def heuristic(singles, venv):
        return np.stack([p(env) for p, env in zip(pols, singles)])

    episodes, outcomes = _lockstep(name, heuristic, steps=220, n_envs=3)
    assert episodes >= 2 and outcomes >= 1


def test_explicit_reseeding_and_no_autoreset():
    name = "close_quarters_swarm"
    venv = sim.VecEnv(name, 3, seed=0, autoreset=False, episode_limit=5)
    singles = [sim.make_env(name, seed=e, episode_limit=5) for e in range(3)]
    seeds = [11, 12, 13]
    venv.reset(seeds)
    for env, s in zip(singles, seeds):
        env.reset(seed=s)
    _same_views(venv, singles, "reseeded")
    rng = np.random.default_rng(1)
    for t in range(5):
        av = venv.get_avail_actions()
        a = np.argmax(rng.random(av.shape) * av, axis=2)
        reward, done, info = venv.step(a)
        for e, env in enumerate(singles):
            if not env.done:
                r1, d1, _ = env.step(a[e])
                assert reward[e] == r1 and done[e] == d1
            else:  # a finished env stays finished: reward 0
                assert reward[e] == 0.0 and not done[e]
        _same_views(venv, singles, t)
    assert venv.done.all() and "final_obs" not in info
    with pytest.raises(ActionError, match="every episode is over"):
        venv.step(np.zeros((3, venv.n_agents), dtype=np.int64))
    venv.reset()
    assert not venv.done.any()


def test_shapes_and_env_info():
    venv = sim.VecEnv("heterogeneous_melee", 5, seed=2)
    info = venv.get_env_info()
    E, n = 5, info["n_agents"]
    assert info["n_envs"] == E and venv.batched
    assert venv.get_obs().shape == (E, n, info["obs_shape"]) and venv.get_obs().dtype == np.float32
    assert venv.get_state().shape == (E, info["state_shape"])
    assert venv.get_avail_actions().shape == (E, n, info["n_actions"])
    assert venv.get_utilities().shape == (E, n, info["n_needs"])
    assert not sim.VecEnv("cooperative_mission", 2).batched  # stepped one by one


def test_bad_input_is_rejected_before_any_env_changes():
    venv = sim.VecEnv("heterogeneous_melee", 2, seed=0)
    before = venv.get_obs().copy()
    n = venv.n_agents
    with pytest.raises(ActionError, match=r"shape \(2, 5\)"):
        venv.step(np.ones((2, n + 1), dtype=np.int64))
    with pytest.raises(ActionError, match="integers"):
        venv.step(np.full((2, n), 1.5))
    bad = np.ones((2, n), dtype=np.int64)
    bad[1, 3] = 99
    with pytest.raises(ActionError, match=r"env 1, agent 3 .*unknown action id 99"):
        venv.step(bad)
    bad[1, 3] = 0  # no-op for a live robot
    with pytest.raises(ActionError, match=r"env 1, agent 3 .*no-op is only for dead robots"):
        venv.step(bad)
    assert np.array_equal(venv.get_obs(), before)
    with pytest.raises(ValueError, match="seeds"):
        sim.VecEnv("heterogeneous_melee", 2, seeds=[1])
    with pytest.raises(sim.ConfigError, match="unknown scenario"):
        sim.VecEnv("no_such_scenario", 2)
