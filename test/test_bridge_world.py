"""sim.bridge_world: the observation built from a plain world state equals the arena's, bit for
bit, along whole episodes of both mission scenarios (discoveries, rescues, deaths by an empty
battery, procedural maps), with undiscovered targets' positions unknown to the observer."""

from __future__ import annotations

import numpy as np
import pytest

import sim
from sim.bridge_world import MissionObserver, WorldState, load_world, world_of


def _blind(w: WorldState) -> WorldState:
    """``w`` as robots report it: undiscovered targets have no position (zeros)."""
    t = np.where(w.known[:, None], w.targets, 0.0)
    return WorldState(w.pos, w.battery, w.alive, t, w.known, w.rescued, w.station, w.boxes)


@pytest.mark.parametrize("scenario", ["cooperative_mission", "procedural_mission"])
def test_observation_from_world_state_equals_the_arenas(scenario):
    low = {"mission": {"start_battery": [0.2, 0.6]}}  # some robots run flat
    env = sim.make_env(scenario, seed=5, **low)
    policy = sim.heuristic_policy(scenario)
    obs_env = MissionObserver(scenario, seed=99, **low)  # another env: only the code is shared
    rng = np.random.default_rng(0)
    seen = {"known": 0, "rescued": 0, "dead": 0, "steps": 0}
    for episode in range(3):
        env.reset(seed=sim.episode_seed(5, episode))
        done = False
        while True:  # every step's observation, the final one included
            w = _blind(world_of(env))
            obs, avail = obs_env.observe(w)
            np.testing.assert_array_equal(obs, env.get_obs())
            np.testing.assert_array_equal(avail, env.get_avail_actions())
            seen["known"] += int(w.known.sum())
            seen["rescued"] += int(w.rescued.sum())
            seen["dead"] += int((~w.alive).sum())
            seen["steps"] += 1
            if done:
                break
            a = policy(env)
            if episode == 2:  # a team heading east: deaths by an empty battery, other places
                av = env.get_avail_actions()
                a = np.array([4 if row[4] else rng.choice(np.flatnonzero(row)) for row in av])
            _, done, _ = env.step(a)
    assert seen["known"] and seen["rescued"] and seen["dead"] and seen["steps"] > 100, seen


def test_dead_robots_and_a_drained_battery_load_exactly():
    env = sim.make_env("cooperative_mission", seed=1)
    obs_env = MissionObserver("cooperative_mission")
    w = world_of(env)
    battery = w.battery.copy()
    battery[[0, 3]] = 0.0
    alive = battery > 0
    dead = WorldState(w.pos, battery, alive, w.targets, w.known, w.rescued, w.station, w.boxes)
    load_world(env, dead)  # the arena's own env, loaded the same way
    obs, avail = obs_env.observe(dead)
    np.testing.assert_array_equal(obs, env.get_obs())
    assert not obs[0].any() and avail[0, 0] == 1 and not avail[0, 1:].any()


def test_wrong_shapes_are_one_clear_error():
    obs_env = MissionObserver("cooperative_mission")
    w = world_of(obs_env.env)
    bad = WorldState(w.pos[:3], w.battery, w.alive, w.targets, w.known, w.rescued, w.station)
    with pytest.raises(ValueError, match=r"pos has shape \(3, 2\), expected \(4, 2\)"):
        obs_env.observe(bad)
    with pytest.raises(ValueError, match="supports cooperative_mission"):
        MissionObserver("heterogeneous_melee")
