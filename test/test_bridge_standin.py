"""sim.standin: the referee scores an arena episode as the arena does (from poses alone), and the
stand-in bases keep their limits: turn rate, acceleration, velocity lag, latency, walls and
obstacles, command time-out, odometry noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sim
from sim.standin.motion import BaseParams, StandinBase
from sim.standin.referee import MissionReferee


@pytest.mark.parametrize("scenario", ["cooperative_mission", "procedural_mission"])
def test_referee_scores_an_arena_episode_like_the_arena(scenario):
    env = sim.make_env(scenario, seed=2)
    ref = MissionReferee(scenario, seed=2)
    policy = sim.heuristic_policy(scenario)
    for episode in range(2):
        env.reset(seed=sim.episode_seed(2, episode))
        np.testing.assert_array_equal(ref.reset(episode), env.pos)
        done = False
        while not done:
            before = env.pos.copy()
            _, done, info = env.step(policy(env))
            r = ref.tick(env.pos, np.hypot(*(env.pos - before).T) / env.dt)
            w = ref.world()
            np.testing.assert_array_equal(w.known, env.known)
            np.testing.assert_array_equal(w.rescued, env.rescued)
            # (a robot commanded to move but blocked pays the moving drain in the arena only)
            np.testing.assert_allclose(w.battery, env.battery, atol=0.05)
            assert r.done == done
        assert r.won == info["battle_won"] and ref.rescued_count == info["enemies_killed"]
        assert ref.t == env.t
    with pytest.raises(RuntimeError, match="episode is over"):
        ref.tick(env.pos, np.zeros(env.n_agents))


def _ugv(**kw) -> StandinBase:
    b = StandinBase(BaseParams("ugv", max_speed=2.0, radius=0.5, **kw), (32.0, 32.0))
    b.place(10.0, 10.0, heading=0.0)
    return b


def test_differential_drive_turns_before_it_drives_within_its_limits():
    b = _ugv(max_turn_rate=2.0, max_accel=4.0, cmd_timeout=10.0)
    b.command_velocity(0.0, 2.0)  # north, 90 degrees off its heading
    headings, speeds = [], []
    for _ in range(100):
        b.advance(0.02)
        headings.append(b.heading)
        speeds.append(math.hypot(b.vx, b.vy))
    turn = np.abs(np.diff(headings)) / 0.02
    assert turn.max() <= 2.0 + 1e-9 and np.max(np.abs(np.diff(speeds))) / 0.02 <= 4.0 + 1e-6
    assert abs(b.heading - math.pi / 2) < 0.01 and abs(speeds[-1] - 2.0) < 1e-6
    assert b.y > 12.0 and abs(b.x - 10.0) < 0.6  # mostly north: it turned first


def test_uav_velocity_lag_and_latency():
    b = StandinBase(
        BaseParams("uav", max_speed=4.0, radius=0.4, tau=0.5, max_accel=100.0, latency=0.3),
        (32.0, 32.0),
    )
    b.place(5.0, 5.0)
    b.command_velocity(4.0, 0.0)
    b.advance(0.3)
    assert b.vx == 0.0 and b.x == 5.0  # nothing yet: the command is in flight
    b.advance(0.5)  # one time constant after it took effect
    assert 4.0 * (1 - math.exp(-1)) - 0.1 < b.vx < 4.0 * (1 - math.exp(-1)) + 0.1


def test_walls_obstacles_and_command_timeout():
    box = np.array([[12.0, 8.0, 14.0, 12.0]])
    ugv = StandinBase(BaseParams("ugv", 2.0, 0.5, cmd_timeout=5.0), (32.0, 32.0), box)
    uav = StandinBase(BaseParams("uav", 2.0, 0.5, cmd_timeout=5.0), (32.0, 32.0), box)
    for b in (ugv, uav):
        b.place(10.0, 10.0)
        b.command_velocity(2.0, 0.0)  # east, into the box
        b.advance(3.0)
    assert ugv.x <= 12.0 - 0.5 + 1e-9  # stopped at the box inflated by its radius
    assert uav.x > 14.0  # flies over it
    uav.command_velocity(0.0, -2.0)
    uav.advance(30.0)
    assert uav.y == pytest.approx(0.5, abs=0.01)  # the wall
    b = _ugv(cmd_timeout=0.5)
    b.command_velocity(2.0, 0.0)
    b.advance(2.0)
    x = b.x
    b.advance(2.0)
    assert b.x - x < 0.6 and math.hypot(b.vx, b.vy) < 1e-6  # no fresh command: it stopped


def test_goto_steers_round_an_obstacle_and_noise_is_seeded():
    box = np.array([[12.0, 8.0, 14.0, 12.0]])
    b = StandinBase(BaseParams("ugv", 2.0, 0.5, cmd_timeout=30.0), (32.0, 32.0), box)
    b.place(10.0, 10.0)
    b.command_goto(17.0, 10.0)
    b.advance(20.0)
    assert math.hypot(b.x - 17.0, b.y - 10.0) < 0.2
    noisy = [
        StandinBase(BaseParams("ugv", 2.0, 0.5, pos_noise=0.1), (32.0, 32.0), seed=4)
        for _ in range(2)
    ]
    for n in noisy:
        n.place(10.0, 10.0)
    a, c = (np.array([n.odometry()[:2] for _ in range(500)]) for n in noisy)
    np.testing.assert_array_equal(a, c)
    assert 0.08 < a.std(axis=0).mean() < 0.12 and abs(a.mean() - 10.0) < 0.02
    with pytest.raises(ValueError, match="max_speed must be > 0"):
        BaseParams("ugv", 0.0, 0.5)


@pytest.mark.parametrize("cmd_vel_first", [True, False])
def test_a_goal_cancelled_with_a_move_drives_the_move_whichever_topic_comes_first(cmd_vel_first):
    """A step that switches from "go to target" to a move publishes <robot>/action and cmd_vel
    together; DDS orders nothing across topics. Before, a cmd_vel that came first was dropped
    (a goal was active) and the base drove its setpoint from before the goal for a step."""
    b = StandinBase(BaseParams("uav", 2.0, 0.4, cmd_timeout=5.0), (32.0, 32.0))
    b.place(10.0, 10.0)
    b.take_cmd_vel(0.0, -2.0)  # south, before the goal
    b.advance(1.0)
    b.take_goal((20.0, 10.0))  # the goto step: its zero cmd_vel is held, not applied
    b.take_cmd_vel(0.0, 0.0)
    b.advance(1.0)
    assert b.navigating and b.vx > 1.0
    if cmd_vel_first:
        b.take_cmd_vel(0.0, 2.0)  # north
        b.take_goal(None)
    else:
        b.take_goal(None)
        b.take_cmd_vel(0.0, 2.0)
    b.advance(0.5)
    assert not b.navigating and b.setpoint == (0.0, 2.0) and b.goal is None
    assert b.vy > 1.0  # heading north, not south as before the goal


def test_a_go_to_that_comes_before_its_target_waits_for_the_world_instead_of_stopping():
    """The action answers an observation built from a world snapshot the base may not have yet
    (a target discovered this step). Before, the base cancelled the goal and the robot stopped
    for a step; now it keeps its course, then follows the goal once the snapshot comes."""
    b = StandinBase(BaseParams("uav", 2.0, 0.4, cmd_timeout=5.0), (32.0, 32.0))
    b.place(10.0, 10.0)
    b.take_target(0, {0: (20.0, 10.0)})  # heading east for target 0
    b.advance(1.0)
    assert b.navigating and b.vx > 1.0
    b.take_target(1, {0: (20.0, 10.0)})  # target 1: not in the base's world yet
    b.take_cmd_vel(0.0, 0.0)  # the go-to's zero cmd_vel, held while navigating
    b.advance(0.1)
    assert b.navigating and b.goal == (20.0, 10.0) and b.vx > 1.0 and b.awaited == 1
    b.update_targets({0: (20.0, 10.0)})  # a snapshot still without it: keep waiting
    assert b.awaiting == 1
    b.update_targets({0: (20.0, 10.0), 1: (10.0, 20.0)})  # the snapshot with it
    b.advance(1.0)
    assert b.awaiting is None and b.goal == (10.0, 20.0) and b.vy > 1.0
    b.take_target(2, {})  # awaited, then superseded by a move before its target came
    b.take_target(None, {})
    b.take_cmd_vel(-2.0, 0.0)
    b.update_targets({2: (30.0, 30.0)})
    b.advance(0.5)
    assert not b.navigating and b.goal is None and b.vx < -0.5
