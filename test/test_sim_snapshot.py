"""``env.snapshot()``: the public read-only view of the world, and scripted policies that keep
their memory to themselves."""

from __future__ import annotations

import numpy as np
import pytest

import sim
from sim.snapshot import Snapshot

pytestmark = pytest.mark.timeout(60)

ARRAYS = (
    "pos",
    "kind",
    "radius",
    "health",
    "max_health",
    "alive",
    "battery",
    "targets",
    "target_known",
    "target_rescued",
    "boxes",
)


def _run(env, steps, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        av = env.get_avail_actions()
        _, term, _ = env.step(np.argmax(rng.random(av.shape) * av, axis=1))
        if term:
            env.reset()


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_snapshot_matches_env_and_is_read_only(name):
    env = sim.make_env(name, seed=1)
    _run(env, 25)
    s = env.snapshot()
    assert isinstance(s, Snapshot)
    N, A = env.n_bodies, env.n_agents
    assert (s.t, s.episode, s.n_agents, s.n_bodies) == (env.t, env.episode, A, N)
    assert s.pos.shape == (N, 2) and np.array_equal(s.pos, env.pos)
    assert np.array_equal(s.health, env.hp) and np.array_equal(s.max_health, env.units.health)
    assert np.array_equal(s.kind, env.units.kind) and np.array_equal(s.radius, env.units.radius)
    assert s.alive.dtype == bool and s.alive.shape == (N,)
    assert np.array_equal(s.alive[:A], env.alive)
    assert s.battery.shape == (A,) and np.array_equal(s.battery, env.battery)
    assert s.size == (env.arena.width, env.arena.height) and np.array_equal(
        s.boxes, env.arena.boxes
    )
    if name in ("cooperative_mission", "procedural_mission"):
        assert np.array_equal(s.targets, env.targets)
        assert np.array_equal(s.target_known, env.known)
        assert np.array_equal(s.target_rescued, env.rescued)
    else:
        assert s.targets.shape == (0, 2) and s.target_known.shape == (0,)
        assert np.array_equal(s.alive[A:], env.hp[A:] > 0.0)
    for f in ARRAYS:
        a = getattr(s, f)
        assert not a.flags.writeable, f
        with pytest.raises(ValueError):
            a[...] = 0
    with pytest.raises(AttributeError):
        s.t = 3  # the dataclass is frozen too


@pytest.mark.parametrize("name", ["heterogeneous_melee", "cooperative_mission"])
def test_snapshot_is_a_copy(name):
    env = sim.make_env(name, seed=2)
    s = env.snapshot()
    before = {f: getattr(s, f).copy() for f in ARRAYS}
    _run(env, 10)
    assert not np.array_equal(env.pos, before["pos"]), "the world moved on"
    for f in ARRAYS:
        assert np.array_equal(getattr(s, f), before[f]), f"an old snapshot's {f} changed"


def test_mission_policy_keeps_its_memory_out_of_the_env():
    name = "cooperative_mission"
    a, b = sim.make_env(name, seed=3), sim.make_env(name, seed=4)
    keys = set(vars(a))
    shared = sim.heuristic_policy(name)  # one policy driving two envs, interleaved
    own_a, own_b = sim.heuristic_policy(name), sim.heuristic_policy(name)
    a2, b2 = sim.make_env(name, seed=3), sim.make_env(name, seed=4)
    for _ in range(120):
        for env, ref, pol in ((a, a2, own_a), (b, b2, own_b)):
            act = shared(env)
            assert np.array_equal(act, pol(ref)), "memory leaked between envs"
            _, term, _ = env.step(act)
            ref.step(act)
            if term:
                env.reset()
                ref.reset()
    assert set(vars(a)) == keys, "the policy wrote into the env"
