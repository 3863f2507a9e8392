"""Trajectory fingerprints: every float the env hands out, bit for bit, against digests recorded
on main before the geometry clean-up (commit e238439).

A refactor of sim/ must leave them unchanged: reordering a single float operation changes a
digest. Change a digest only with a change that means to alter the dynamics, and say so in the
commit. (Digests are for the pinned numpy / pymunk of requirements.txt.) The cooperative_mission
digests changed once since, with its energy utility (energy_reserve 0.3, 2026-12-17): the
dynamics are unchanged (test_sim_mission_needs).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import sim

pytestmark = pytest.mark.timeout(120)

WALL = {"world": {"obstacles": [[15.0, 4.0, 2.0, 24.0]]}}  # ground robots must steer round it
BIG = {"opponents": [{"type": "ranged_ugv", "count": 9}], "spawn": {"opponent_columns": 3}, **WALL}
OVERRIDES = {"default": {}, "wall": WALL, "big_squad_wall": BIG}  # big squad: the numpy AI path

GOLDEN = [
    ("homogeneous_long_range", "heuristic", "default", "7196cd6b3789a655"),
    ("homogeneous_long_range", "random", "default", "5c6935484ba2df9d"),
    ("heterogeneous_melee", "heuristic", "default", "08c9f6c0ed739e52"),
    ("heterogeneous_melee", "random", "default", "fcb18f3091a37471"),
    ("close_quarters_swarm", "heuristic", "default", "80c62cb5e6574af6"),
    ("close_quarters_swarm", "random", "default", "2b4d63c9672c9206"),
    ("cooperative_mission", "heuristic", "default", "96c813f4a008755d"),
    ("cooperative_mission", "random", "default", "80f53bfd1116f5d0"),
    ("homogeneous_long_range", "random", "wall", "f3c44f1d4ab5c8a0"),
    ("heterogeneous_melee", "random", "wall", "5d0d6b6ddd0d33c2"),
    ("homogeneous_long_range", "random", "big_squad_wall", "d7d841c1db074da9"),
    ("cooperative_mission", "random", "wall", "889a26377aede3eb"),
]


def digest(name: str, policy: str, overrides: dict, seed: int = 7, episodes: int = 2) -> str:
    """sha256 (first 16 hex digits) of obs, state, avail, utilities, reward, counters, positions,
    health and battery of every step of ``episodes`` episodes."""
    h = hashlib.sha256()
    env = sim.make_env(name, seed=seed, **overrides)
    pol = sim.heuristic_policy(name) if policy == "heuristic" else None
    rng = np.random.default_rng(seed)

    def feed(*xs):
        for x in xs:
            h.update(np.ascontiguousarray(x).tobytes())

    for _ in range(episodes):
        feed(*env.reset())
        term = False
        while not term:
            if pol is not None:
                a = pol(env)
            else:
                av = env.get_avail_actions()
                a = np.argmax(rng.random(av.shape) * av, axis=1)
            r, term, info = env.step(a)
            feed(
                env.get_obs(),
                env.get_state(),
                env.get_avail_actions(),
                env.get_utilities(),
                np.array([r, info["enemies_killed"], info["allies_dead"]]),
                env.pos,
                env.hp,
                env.battery,
            )
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name,policy,overrides,expect", GOLDEN)
def test_trajectory_fingerprint(name, policy, overrides, expect):
    assert digest(name, policy, OVERRIDES[overrides]) == expect, (
        "the trajectory changed: sim/ no longer reproduces main's dynamics bit for bit"
    )
