"""SMAC-style API contract of every scenario (docs/interfaces.md, "sim")."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sim
from sim.config import ConfigError
from sim.needs import load_needs

pytestmark = pytest.mark.timeout(120)

MISSIONS = ("cooperative_mission", "procedural_mission")


@pytest.fixture(scope="module", params=sim.SCENARIOS)
def env(request):
    e = sim.make_env(request.param, seed=3)
    yield e
    e.close()


def _random_actions(env, rng):
    av = env.get_avail_actions()
    return np.array([rng.choice(np.flatnonzero(row)) for row in av])


def _snapshot(env):
    return (
        env.get_obs().copy(),
        env.get_state().copy(),
        env.get_avail_actions().copy(),
        env.pos.copy(),
        env.hp.copy(),
        env.alive.copy(),
        env.t,
    )


def test_registry():
    assert sim.DEFAULT_SCENARIO == "heterogeneous_melee"
    assert sim.SCENARIOS == (
        "homogeneous_long_range",
        "heterogeneous_melee",
        "close_quarters_swarm",
        "cooperative_mission",
        "outnumbered_long_range",
        "procedural_melee",
        "procedural_long_range",
        "procedural_mission",
    )


def test_shapes_match_env_info(env):
    env.reset(seed=5)
    info = env.get_env_info()
    A = info["n_agents"]
    assert info["n_agents"] == env.n_agents and info["n_actions"] == env.n_actions
    assert info["episode_limit"] == env.episode_limit and info["n_needs"] == env.n_needs
    assert len(info["need_names"]) == env.n_needs
    assert len(info["agent_names"]) == A and len(info["agent_kinds"]) == A
    assert info["kind_names"] == ["ugv", "uav"]
    for name, kind in zip(info["agent_names"], info["agent_kinds"]):
        assert name.startswith(kind + "_") and kind in ("ugv", "uav")
    obs, state = env.reset()
    assert obs.shape == (A, info["obs_shape"]) and obs.dtype == np.float32
    assert state.shape == (info["state_shape"],) and state.dtype == np.float32
    av = env.get_avail_actions()
    assert av.shape == (A, info["n_actions"]) and av.dtype == np.int8
    rng = np.random.default_rng(0)
    for _ in range(15):
        reward, term, inf = env.step(_random_actions(env, rng))
        assert env.get_obs().shape == (A, info["obs_shape"])
        assert env.get_obs_agent(A - 1).shape == (info["obs_shape"],)
        assert np.array_equal(env.get_obs_agent(0), env.get_obs()[0])
        assert np.array_equal(env.get_avail_agent_actions(1), env.get_avail_actions()[1])
        assert env.get_state().shape == (info["state_shape"],)
        assert np.all(np.isfinite(env.get_obs())) and np.all(np.isfinite(env.get_state()))
        assert np.all(np.abs(env.get_obs()) <= 1.0 + 1e-5)
        u = env.get_utilities()
        assert u.shape == (A, info["n_needs"]) and u.dtype == np.float32 and np.all(np.isfinite(u))
        assert np.array_equal(inf["utilities"], u)
        assert set(inf) >= {
            "battle_won",
            "utilities",
            "extrinsic_reward",
            "enemies_killed",
            "n_enemies",
            "allies_dead",
            "episode_limit",
        }
        assert inf["extrinsic_reward"] == pytest.approx(reward)
        assert 0 <= inf["enemies_killed"] <= inf["n_enemies"]
        assert 0 <= inf["allies_dead"] <= A
        if term:
            env.reset()


def test_avail_mask_semantics(env):
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    seen_dead = False
    for _ in range(3 * env.episode_limit):
        av = env.get_avail_actions()
        alive = env.alive
        for i in range(env.n_agents):
            if alive[i]:
                assert av[i, 0] == 0 and av[i, 1] == 1, "alive: stop always, never no-op"
            else:
                seen_dead = True
                assert av[i, 0] == 1 and av[i].sum() == 1, "dead: only no-op"
                assert np.all(env.get_obs()[i] == 0.0)
        _, term, _ = env.step(_random_actions(env, rng))
        if term:
            env.reset()
    assert seen_dead or env.name in MISSIONS


def test_bad_actions_raise_and_change_nothing(env):
    env.reset(seed=2)
    before = _snapshot(env)
    A, n = env.n_agents, env.n_actions
    good = np.ones(A, dtype=np.int64)
    for bad, msg in [
        (good[:-1], "expected"),
        (np.ones(A + 1, dtype=np.int64), "expected"),
        (np.r_[good[:-1], n], "unknown action"),
        (np.r_[good[:-1], -1], "unknown action"),
        (np.r_[0, good[1:]], "not available"),
        (np.full(A, 1.5), "integers"),
    ]:
        with pytest.raises(sim.ActionError, match=msg):
            env.step(bad)
    # an engage action that is masked out
    av = env.get_avail_actions()
    masked = np.flatnonzero(av[0, sim.N_BASIC_ACTIONS :] == 0)
    if len(masked):
        a = good.copy()
        a[0] = sim.N_BASIC_ACTIONS + masked[0]
        with pytest.raises(sim.ActionError, match="not available"):
            env.step(a)
    after = _snapshot(env)
    for x, y in zip(before, after):
        assert np.array_equal(x, y)
    env.step(good)  # still usable
    assert env.t == 1


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(-3, 60), min_size=0, max_size=9))
def test_bad_actions_property(actions):
    env = _PROP_ENV
    env.reset(seed=0)
    before = _snapshot(env)
    av = env.get_avail_actions()
    a = np.array(actions, dtype=np.int64)
    valid = (
        len(a) == env.n_agents
        and np.all((a >= 0) & (a < env.n_actions))
        and bool(av[np.arange(env.n_agents), np.clip(a, 0, env.n_actions - 1)].all())
    )
    if valid:
        env.step(a)
        return
    with pytest.raises(sim.ActionError):
        env.step(a)
    for x, y in zip(before, _snapshot(env)):
        assert np.array_equal(x, y)


_PROP_ENV = sim.make_env("heterogeneous_melee", seed=0)


def test_dead_robot_only_noop():
    env = sim.make_env("homogeneous_long_range", seed=0, world={"obstacles": []})
    # agent 0 one hit from death, right next to an enemy; the others far away and healthy
    p = np.array([[10.0, 16.0], [2.0, 2.0], [2.0, 30.0], [14.0, 16.0], [30.0, 30.0], [30.0, 2.0]])
    env.teleport(p)
    env.hp[0] = 1.0
    env.opponents.target[0] = 0  # enemy 0 has acquired agent 0
    _, term, info = env.step([1, 1, 1])
    assert not env.alive[0] and not term and info["allies_dead"] == 1
    n = env.needs
    k = n.categories.index("safety")
    expect = (-1.0 / env.units.health[0] - n.death_penalty) / n.units[k]
    assert info["utilities"][0, k] == pytest.approx(expect, rel=1e-5), "death penalty"
    assert env.get_avail_agent_actions(0).tolist() == [1] + [0] * (env.n_actions - 1)
    assert np.all(env.get_obs_agent(0) == 0.0)
    with pytest.raises(sim.ActionError, match="dead"):
        env.step([1, 1, 1])
    env.step([0, 1, 1])
    u = env.get_utilities()
    assert np.all(u[0] == 0.0)


def test_unknown_scenario_and_config_keys():
    with pytest.raises(ConfigError, match="unknown scenario"):
        sim.make_env("no_such_scenario")
    with pytest.raises(ConfigError, match="unknown key"):
        sim.make_env("homogeneous_long_range", episode_limt=10)
    with pytest.raises(ConfigError, match="unknown key"):
        sim.make_env("heterogeneous_melee", world={"widht": 10.0})
    with pytest.raises(ConfigError, match="unknown key"):
        sim.make_env("close_quarters_swarm", unit_types={"melee_ugv": {"hp": 3.0}})
    with pytest.raises(ConfigError):
        sim.make_env("homogeneous_long_range", episode_limit="long")
    with pytest.raises(ConfigError):
        sim.heuristic_policy("nope")


def test_overrides_apply():
    env = sim.make_env(
        "homogeneous_long_range",
        seed=0,
        episode_limit=7,
        world={"obstacles": []},
        unit_types={"ranged_ugv": {"health": 90.0}},
    )
    assert env.episode_limit == 7 and len(env.arena.boxes) == 0
    assert np.all(env.units.health == 90.0)
    term, n = False, 0
    while not term:
        _, term, info = env.step(np.ones(env.n_agents, dtype=np.int64))
        n += 1
    assert n == 7 and info["episode_limit"] and not info["battle_won"]


def test_step_after_end_raises():
    env = sim.make_env("homogeneous_long_range", seed=0, episode_limit=2)
    env.step([1, 1, 1])
    env.step([1, 1, 1])
    with pytest.raises(sim.ActionError, match="reset"):
        env.step([1, 1, 1])


def _trajectory(env, seed_actions, episodes=2):
    rng = np.random.default_rng(seed_actions)
    out = []
    for _ in range(episodes):
        obs, state = env.reset()
        out += [obs.copy(), state.copy()]
        term = False
        while not term:
            r, term, info = env.step(_random_actions(env, rng))
            out += [env.get_obs().copy(), np.array([r]), env.get_utilities().copy()]
    return out


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_determinism(name):
    a = _trajectory(sim.make_env(name, seed=11), 5)
    b = _trajectory(sim.make_env(name, seed=11), 5)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    c = _trajectory(sim.make_env(name, seed=12), 5)
    assert len(a) != len(c) or not all(np.array_equal(x, y) for x, y in zip(a, c))
    env = sim.make_env(name, seed=99)
    o1, s1 = env.reset(seed=4)
    env.step(_random_actions(env, np.random.default_rng(0)))
    o2, s2 = env.reset(seed=4)
    assert np.array_equal(o1, o2) and np.array_equal(s1, s2)


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_extrinsic_reward_bounded_and_utilities(name):
    env = sim.make_env(name, seed=0)
    pol = sim.heuristic_policy(name)
    needs = load_needs(name)
    assert env.get_env_info()["need_names"] == list(needs.categories)
    rng = np.random.default_rng(0)
    for ep in range(4):
        env.reset()
        total, term, hurt = 0.0, False, False
        while not term:
            a = pol(env) if ep % 2 == 0 else _random_actions(env, rng)
            alive = env.alive
            r, term, info = env.step(a)
            assert r >= 0.0
            total += r
            u = info["utilities"]
            team = list(needs.categories).index("team")
            assert np.allclose(u[alive, team], r / env.n_agents / needs.units[team], atol=1e-5)
            assert np.all(u[~alive] == 0.0)
            safety = u[:, list(needs.categories).index("safety")]
            assert np.all(safety <= 1e-6)
            hurt |= bool((safety < 0).any())
        assert total <= 20.0 + 1e-6
        if info["battle_won"] and name != "close_quarters_swarm":
            assert total == pytest.approx(20.0, abs=1e-5)  # every enemy / target credited
        if name not in MISSIONS and ep % 2 == 1:
            assert hurt


def test_needs_profiles():
    for name in sim.SCENARIOS:
        n = load_needs(name)
        assert set(n.characters) == {"coward", "neutral", "reckless"}
        for w in n.characters.values():
            assert w.shape == (len(n.categories),) and abs(w.sum() - 1) < 1e-5 and np.all(w >= 0)
        assert n.units.shape == (len(n.categories),) and np.all(n.units > 0)
    assert load_needs("homogeneous_long_range").categories == ("team", "safety", "damage", "kills")
    mission = load_needs("cooperative_mission")
    assert "energy" in mission.categories and "progress" in mission.categories
    c = load_needs("homogeneous_long_range")
    s = c.categories.index("safety")
    assert c.characters["coward"][s] > c.characters["neutral"][s] > c.characters["reckless"][s]
    with pytest.raises(ConfigError):
        load_needs("nope")


def test_move_direction():
    assert sim.move_direction(sim.ACTION_NORTH) == (0.0, 1.0)
    assert sim.move_direction(sim.ACTION_SOUTH) == (0.0, -1.0)
    assert sim.move_direction(sim.ACTION_EAST) == (1.0, 0.0)
    assert sim.move_direction(sim.ACTION_WEST) == (-1.0, 0.0)
    for a in (0, 1, 6, 9):
        assert sim.move_direction(a) is None


def test_move_actions_move_that_way():
    env = sim.make_env("homogeneous_long_range", seed=0, world={"obstacles": []})
    p0 = env.pos.copy()
    env.step([sim.ACTION_SOUTH, sim.ACTION_EAST, sim.ACTION_NORTH])
    step = env.units.speed[0] * env.dt
    d = env.pos - p0
    assert d[0] == pytest.approx([0.0, -step], abs=0.02)
    assert d[1] == pytest.approx([step, 0.0], abs=0.02)
    assert d[2] == pytest.approx([0.0, step], abs=0.02)
    env.step([1, 1, 1])
    A = env.n_agents
    assert np.allclose(env.pos[:A], (p0 + d)[:A], atol=1e-6), "stop holds position"


def test_sim_imports_no_ros_no_torch():
    import subprocess
    import sys

    code = (
        "import sys, sim, sim.pettingzoo_env, sim.render, sim.heuristics; "
        "bad = [m for m in ('rclpy', 'torch') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
