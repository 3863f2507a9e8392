"""Physics and sensing: collision layers, line of sight, combat mechanics."""

from __future__ import annotations

import numpy as np
import pytest

import sim
from sim import robots
from sim.arena import Arena

pytestmark = pytest.mark.timeout(60)

WALL = [[14.0, 0.0, 2.0, 32.0]]  # a full-height barrier at x in [14, 16]


def test_arena_uav_flies_over_obstacle_ugv_blocked():
    arena = Arena(
        32, 32, WALL, kinds=np.array([robots.UGV, robots.UAV]), radii=np.array([0.5, 0.4])
    )
    arena.set_positions(np.array([[10.0, 10.0], [10.0, 20.0]]))
    for _ in range(12):
        pos = arena.step(np.array([[2.0, 0.0], [2.0, 0.0]]), 0.5)
    assert pos[0, 0] <= 14.0 - 0.5 + 0.1, "UGV must stop at the obstacle"
    assert pos[1, 0] > 16.0 + 1.0, "UAV flies over it"
    assert abs(pos[0, 1] - 10.0) < 0.2


def test_arena_walls_and_ground_collisions():
    arena = Arena(
        10,
        10,
        [],
        kinds=np.array([robots.UGV, robots.UGV, robots.UAV]),
        radii=np.array([0.5, 0.5, 0.4]),
    )
    arena.set_positions(np.array([[2.0, 5.0], [5.0, 5.0], [2.0, 5.0]]))
    for _ in range(10):
        pos = arena.step(np.array([[2.0, 0.0], [0.0, 0.0], [-3.0, 0.0]]), 0.5)
    assert np.hypot(*(pos[0] - pos[1])) > 0.85, "UGVs collide (and push) each other"
    assert pos[1, 0] > 5.5, "the pushed UGV moved"
    assert pos[2, 0] >= 0.4 - 0.1, "walls hold UAVs in the world"
    arena.set_enabled(1, False)  # a dead UGV is no obstacle
    p1 = pos[1].copy()
    for _ in range(6):
        pos = arena.step(np.array([[2.0, 0.0], [0.0, 0.0], [0.0, 0.0]]), 0.5)
    assert np.allclose(pos[1], p1, atol=0.05) and pos[0, 0] > p1[0] + 0.4


def test_env_ugv_blocked_uav_passes():
    env = sim.make_env("heterogeneous_melee", seed=0, world={"obstacles": WALL})
    p = np.array(
        [
            [12.0, 16.0],
            [2.0, 2.0],
            [2.0, 4.0],
            [12.0, 20.0],
            [2.0, 28.0],
            [30.0, 2.0],
            [30.0, 4.0],
            [30.0, 6.0],
            [30.0, 30.0],
            [30.0, 28.0],
        ]
    )
    env.teleport(p)
    east = sim.ACTION_EAST
    for _ in range(6):
        av = env.get_avail_actions()
        a = np.ones(env.n_agents, dtype=np.int64)
        a[3] = east
        if av[0, east]:
            a[0] = east
        env.step(a)
    assert env.get_avail_actions()[0, east] == 0, "move into the obstacle is masked for a UGV"
    assert env.pos[0, 0] < 14.0 - 0.4
    assert env.pos[3, 0] > 16.5


def _los_env(obstacles, kind_scenario="homogeneous_long_range"):
    env = sim.make_env(kind_scenario, seed=0, world={"obstacles": obstacles})
    return env


@pytest.mark.parametrize("blocked", [True, False])
def test_line_of_sight_blocks_ground_sensing(blocked):
    env = _los_env([[15.0, 10.0, 1.5, 12.0]] if blocked else [])
    p = np.array([[13.0, 16.0], [2.0, 2.0], [2.0, 30.0], [18.5, 16.0], [30.0, 30.0], [30.0, 28.0]])
    env.teleport(p)
    obs = env.get_obs()[0]
    vis, att = obs[4 + 0], obs[4 + 1]  # enemy slot 0: [visible, attackable, ...]
    av = env.get_avail_actions()[0]
    if blocked:
        assert vis == 0 and att == 0 and av[sim.N_BASIC_ACTIONS] == 0
        assert not env._vis[3, 0], "and the enemy cannot see us either"
    else:
        assert vis == 1 and att == 1 and av[sim.N_BASIC_ACTIONS] == 1
        assert obs[4 + 3] > 0  # dx > 0: enemy is east


def test_uav_sees_over_obstacles():
    env = sim.make_env(
        "heterogeneous_melee", seed=0, world={"obstacles": [[15.0, 10.0, 1.5, 12.0]]}
    )
    p = np.array(
        [
            [13.0, 16.0],
            [2.0, 2.0],
            [2.0, 4.0],
            [13.0, 17.0],
            [2.0, 28.0],
            [18.5, 16.0],
            [30.0, 4.0],
            [30.0, 6.0],
            [30.0, 30.0],
            [30.0, 28.0],
        ]
    )
    env.teleport(p)
    assert not env._vis[0, 5], "UGV behind the box cannot see the ground enemy"
    assert env._vis[3, 5], "the UAV above can"
    slot = 4 + 8 * 0
    assert env.get_obs()[3][slot] == 1.0 and env.get_obs()[0][slot] == 0.0


def test_focus_fire_damage_and_credit():
    env = sim.make_env("homogeneous_long_range", seed=0, world={"obstacles": []})
    p = np.array(
        [[10.0, 15.0], [10.0, 16.0], [10.0, 17.0], [15.5, 16.0], [30.0, 30.0], [30.0, 2.0]]
    )
    env.teleport(p)
    av = env.get_avail_actions()
    assert av[:, 6].all()
    hp0 = env.hp[3]
    r, _, info = env.step([6, 6, 6])
    dmg = env.units.damage[0]
    assert env.hp[3] == pytest.approx(hp0 - 3 * dmg)
    u = info["utilities"]
    needs = env.needs
    k = needs.categories.index("damage")
    assert np.allclose(u[:, k], dmg / env.units.health[3] / needs.units[k])
    assert r > 0


def test_kamikaze_splash_hits_clumped_not_spread():
    def damage_taken(spacing):
        env = sim.make_env("close_quarters_swarm", seed=0, world={"obstacles": []})
        p = np.full((env.n_bodies, 2), 0.0)
        p[:7] = np.c_[np.full(7, 10.0), 8.0 + spacing * np.arange(7)]
        p[7:] = np.c_[np.full(32, 30.0), np.linspace(2.0, 30.0, 32)]
        p[7] = p[0] + (1.2, 0.0)  # drone 0 (it rushes agent 0) about to hit agent 0
        env.teleport(p)
        hp0 = env.hp[:7].copy()
        env.step(np.ones(7, dtype=np.int64))
        return hp0 - env.hp[:7], env

    hurt, env = damage_taken(1.0)
    assert (hurt > 0).sum() >= 2, "clumped: the splash hits neighbours"
    assert not env._alive[7], "the drone died detonating"
    hurt, _ = damage_taken(3.5)
    assert (hurt > 0).sum() == 1


@pytest.mark.parametrize("name", ["homogeneous_long_range", "heterogeneous_melee"])
def test_small_opponent_ai_matches_vectorised(name):
    env = sim.make_env(name, seed=4)
    ai = env.opponents
    assert ai.small
    rng = np.random.default_rng(4)
    for _ in range(300):
        saved = ai.target.copy()
        fast = ai.act_small(env._alive_list, env._live_agents, env._att, env._dist, env._pos_list)
        ai.target, t_fast = saved.copy(), ai.target.copy()
        ref = ai.act(env._alive, env._att, env._dist, env.pos)
        assert np.array_equal(ai.target, t_fast)
        for x, y in zip(fast, ref):
            assert np.array_equal(x, y)
        ai.target = saved
        av = env.get_avail_actions()
        _, term, _ = env.step(np.argmax(rng.random(av.shape) * av, axis=1))
        if term:
            env.reset()
