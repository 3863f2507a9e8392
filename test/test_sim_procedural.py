"""Procedural scenarios: a layout is a function of the episode seed; over many seeds the draws
cover their ranges with the declared probabilities; every drawn layout is legal; absent robots
are dead from step 0; the batched VecEnv matches make_env; the open-loop option and wrapper."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sim
from sim.open_loop import OpenLoopEnv
from sim.scenarios.procedural import composition_probabilities

pytestmark = pytest.mark.timeout(300)

COMBAT = ("procedural_melee", "procedural_long_range")
PROCEDURAL = (*COMBAT, "procedural_mission")
SEEDS = 200


def _layout(env) -> tuple:
    s = env.snapshot()
    return s.pos.copy(), s.alive.copy(), s.boxes.copy(), s.targets.copy()


def _same(a: tuple, b: tuple) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("name", PROCEDURAL)
def test_same_seed_same_layout_and_seeds_differ(name):
    env = sim.make_env(name, seed=0)
    env.reset(seed=123)
    first = _layout(env)
    env.reset(seed=5)
    env.reset(seed=123)
    assert _same(first, _layout(env))
    assert _same(first, _layout(sim.make_env(name, seed=123)))
    layouts = []
    for s in range(20):
        env.reset(seed=s)
        layouts.append(_layout(env))
    assert not any(_same(layouts[i], layouts[j]) for i in range(20) for j in range(i))


def _within(count: int, n: int, p: float, k: float = 4.0) -> bool:
    """``count`` of ``n`` Bernoulli(p) draws is within k standard errors of n * p."""
    return abs(count - n * p) <= k * math.sqrt(n * p * (1 - p)) + 1e-9


def _draws(name: str, **overrides):
    env = sim.make_env(name, seed=0, **overrides)
    A = env.n_agents
    out = []
    for s in range(SEEDS):
        env.reset(seed=sim.episode_seed(3, s))
        alive = env.snapshot().alive
        types = [t for t, a in zip(env.units.type_names[A:], alive[A:]) if a]
        out.append((env.layout, env.pos.copy(), alive.copy(), types, env.opponents.hold))
    return env, out


@pytest.mark.parametrize("name", COMBAT)
def test_draws_follow_the_declared_distributions(name):
    env, draws = _draws(name)
    pr = env.procedural
    A = env.n_agents
    n = len(draws)
    # layouts: reflect / surrounded with the declared probabilities
    p_reflect = pr.layouts["reflect"] / sum(pr.layouts.values())
    assert _within(sum(d[0] == "reflect" for d in draws), n, p_reflect)
    # the opponents' stance: hold position with the declared probability
    assert _within(sum(d[4] for d in draws), n, pr.opponents.hold)
    # composition: every (count, per-type counts) outcome at its exact probability
    probs = composition_probabilities(pr.opponents, env._caps)
    names = list(pr.opponents.types)
    seen = {}
    for _, _, _, types, _ in draws:
        key = (len(types), tuple(types.count(t) for t in names))
        assert key in probs, key
        seen[key] = seen.get(key, 0) + 1
    for key, p in probs.items():
        assert _within(seen.get(key, 0), n, p), (key, seen.get(key, 0), n * p)
    counts = {len(d[3]) for d in draws}
    assert counts == set(range(pr.opponents.count[0], pr.opponents.count[1] + 1))
    # orientation: the team -> opponents direction covers the circle (four quadrants equally)
    quad = np.zeros(4)
    for layout, pos, alive, _, _ in draws:
        if layout == "reflect":
            d = pos[A:][alive[A:]].mean(axis=0) - pos[:A].mean(axis=0)
            quad[int((math.atan2(d[1], d[0]) % (2 * math.pi)) // (math.pi / 2))] += 1
    assert all(_within(q, quad.sum(), 0.25) for q in quad), quad
    # positions spread over the world, not a formation
    team = np.concatenate([d[1][:A] for d in draws])
    assert np.ptp(team[:, 0]) > 18 and np.ptp(team[:, 1]) > 18


@pytest.mark.parametrize("name", PROCEDURAL)
def test_every_drawn_layout_is_legal(name):
    env = sim.make_env(name, seed=0)
    for s in range(SEEDS):
        env.reset(seed=s)
        snap = env.snapshot()
        live = np.flatnonzero(snap.alive)
        p, r = snap.pos[live], snap.radius[live]
        W, H = snap.size
        assert np.all(p >= r[:, None] - 1e-9) and np.all(p <= np.array([W, H]) - r[:, None] + 1e-9)
        assert env.arena.points_free(p, r).all(), (s, "a unit starts inside an obstacle")
        d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        overlap = d < (r[:, None] + r[None, :])
        np.fill_diagonal(overlap, False)
        assert not overlap.any(), (s, "two units overlap")
        if name == "procedural_mission":
            assert env.arena.points_free(snap.targets, 1.2).all()
            assert env.arena.points_free(env.station[None], 0.5).all()


def test_mission_draws_station_obstacles_and_orientation():
    env = sim.make_env("procedural_mission", seed=0)
    pr = env.procedural
    counts, turns, stations = [], [], []
    for s in range(SEEDS):
        env.reset(seed=s)
        counts.append(len(env.arena.boxes))
        turns.append(env.orientation)
        stations.append(env.station)
        # the team starts on the station
        assert np.hypot(*(env.pos.mean(axis=0) - env.station)) < 1.0
    lo, hi = pr.obstacles.count
    assert set(counts) == set(range(lo, hi + 1))
    for k in (0, 90, 180, 270):
        assert _within(turns.count(k), SEEDS, 0.25)
    st = np.array(stations)
    assert np.ptp(st[:, 0]) > 20 and np.ptp(st[:, 1]) > 20  # every side of the world


def test_absent_team_slots_are_dead_from_step_zero():
    name = "procedural_melee"
    env, draws = _draws(name, procedural={"team_absent": [0, 2]})
    A = env.n_agents
    absent = [int((~d[2][:A]).sum()) for d in draws]
    for k in (0, 1, 2):
        assert _within(absent.count(k), SEEDS, 1 / 3)
    for s in range(50):
        env.reset(seed=s)
        gone = ~env.alive
        if gone.any():
            av = env.get_avail_actions()
            assert np.all(av[gone, 0] == 1) and np.all(av[gone].sum(axis=1) == 1)
            assert np.all(env.get_obs()[gone] == 0.0)
            a = sim.heuristic_policy(name)(env)
            _, _, info = env.step(a)
            assert info["allies_dead"] == int(gone.sum())
            assert np.all(info["utilities"][gone] == 0.0)
            break
    else:
        pytest.fail("no episode with an absent robot")
    with pytest.raises(sim.ConfigError, match="team_absent"):
        sim.make_env(name, procedural={"team_absent": [0, A]})


def test_procedural_config_errors_are_specific():
    with pytest.raises(sim.ConfigError, match="layouts"):
        sim.make_env("procedural_melee", procedural={"layouts": {"reflekt": 1.0}})
    with pytest.raises(sim.ConfigError, match="no squad in 'opponents'"):
        sim.make_env("procedural_melee", procedural={"opponents": {"types": {"tank": 1.0}}})
    with pytest.raises(sim.ConfigError, match="unknown key"):
        sim.make_env("procedural_melee", procedural={"layout": {}})
    with pytest.raises(sim.ConfigError, match=r"surrounded\.ring: need 0 <= lo <= hi"):
        sim.make_env("procedural_melee", procedural={"surrounded": {"ring": [9.0, 5.0]}})
    with pytest.raises(sim.ConfigError, match="fixed scenario"):
        sim.make_env("heterogeneous_melee", procedural={"rotate": False})
    with pytest.raises(sim.ConfigError, match=r"procedural\.obstacles does not apply"):
        sim.make_env("procedural_melee", procedural={"obstacles": {"count": [1, 2]}})
    with pytest.raises(sim.ConfigError, match=r"procedural\.team_absent does not apply"):
        sim.make_env("procedural_mission", procedural={"team_absent": [0, 1]})


@pytest.mark.parametrize("name", COMBAT)
def test_a_holding_squad_never_moves(name):
    for hold, moved in ((1.0, False), (0.0, True)):
        env = sim.make_env(name, seed=3, procedural={"opponents": {"hold": hold}})
        assert env.opponents.hold is (hold == 1.0)
        start = env.pos[env.n_agents :].copy()
        for _ in range(10):  # the team stands still: nobody pushes the opponents
            env.step(np.where(env.alive, sim.ACTION_STOP, sim.ACTION_NOOP))
        assert np.array_equal(env.pos[env.n_agents :], start) is not moved


@pytest.mark.parametrize("name", COMBAT)
def test_enemy_counters_and_reward_scale_follow_the_draw(name):
    """n_enemies is the episode's own count, and a won episode's reward sums to max_reward."""
    env = sim.make_env(name, seed=4)
    pol = sim.heuristic_policy(name)
    won = 0
    for _ in range(12):
        env.reset()
        n = int(env.snapshot().alive[env.n_agents :].sum())
        total, term = 0.0, False
        while not term:
            r, term, info = env.step(pol(env))
            total += r
        assert info["n_enemies"] == n
        if info["battle_won"]:
            won += 1
            assert info["enemies_killed"] == n
            assert total == pytest.approx(20.0, abs=1e-5)
    assert won >= 2
    assert sim.VecEnv(name, 2).batched  # the batched combat kernels run it


@pytest.mark.parametrize("name", ["procedural_melee", "procedural_mission", "heterogeneous_melee"])
def test_open_loop_obs_and_everything_else_unchanged(name):
    closed = sim.make_env(name, seed=9)
    opened = sim.make_env(name, seed=9, open_loop=True)
    A, T = closed.n_agents, closed.episode_limit
    assert opened.get_env_info()["obs_shape"] == A + 1
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs = opened.get_obs()
        assert obs.shape == (A, A + 1) and obs.dtype == np.float32
        assert np.array_equal(obs[:, :A], np.eye(A)) and np.all(
            obs[:, A] == np.float32(opened.t / T)
        )
        assert np.array_equal(opened.get_state(), closed.get_state())
        assert np.array_equal(opened.get_avail_actions(), closed.get_avail_actions())
        av = closed.get_avail_actions()
        a = np.argmax(rng.random(av.shape) * av, axis=1)
        r0, d0, i0 = closed.step(a)
        r1, d1, i1 = opened.step(a)
        assert (r0, d0) == (r1, d1) and np.array_equal(i0["utilities"], i1["utilities"])
        if d0:
            closed.reset()
            opened.reset()
    # the wrapper for any SMAC-style env gives the same observations
    wrapped = OpenLoopEnv(sim.make_env(name, seed=9))
    ref = sim.make_env(name, seed=9, open_loop=True)
    assert wrapped.get_env_info()["obs_shape"] == A + 1
    for _ in range(5):
        assert np.array_equal(wrapped.get_obs(), ref.get_obs())
        a = sim.heuristic_policy(name)(ref)
        wrapped.step(a)
        ref.step(a)
    obs, _ = wrapped.reset()
    assert np.array_equal(obs[:, A], np.zeros(A))


def _lockstep(name: str, steps: int, n_envs: int = 3, **overrides) -> int:
    """A VecEnv (auto-reset) and single envs driven by the same random actions: equal in every
    reward, done, count, view and final view. Returns the episodes that ended."""
    venv = sim.VecEnv(name, n_envs, seed=1, **overrides)
    singles = [sim.make_env(name, seed=1 + e, **overrides) for e in range(n_envs)]
    rng = np.random.default_rng(2)
    ended = 0
    for _ in range(steps):
        av = venv.get_avail_actions()
        a = np.argmax(rng.random(av.shape) * av, axis=2)
        reward, done, info = venv.step(a)
        for e, env in enumerate(singles):
            r, d, i1 = env.step(a[e])
            assert reward[e] == r and done[e] == d
            for k in ("enemies_killed", "n_enemies", "allies_dead", "battle_won"):
                assert info[k][e] == i1[k], k
            assert np.array_equal(info["utilities"][e], i1["utilities"])
            if d:
                assert np.array_equal(info["final_obs"][e], env.get_obs())
                env.reset()
                ended += 1
            assert np.array_equal(venv.get_obs()[e], env.get_obs())
            assert np.array_equal(venv.get_state()[e], env.get_state())
            assert np.array_equal(venv.get_avail_actions()[e], env.get_avail_actions())
    return ended


def test_open_loop_vec_env_matches_single_envs():
    assert _lockstep("procedural_melee", 45, open_loop=True, episode_limit=20) >= 3


def test_absent_team_slots_vec_env_matches_single_envs():
    over = {"procedural": {"team_absent": [1, 2]}, "episode_limit": 25}
    assert _lockstep("procedural_melee", 60, **over) >= 3
    assert _lockstep("procedural_long_range", 60, **over) >= 3
