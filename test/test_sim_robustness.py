"""sim.robustness: domain randomisation of the mission scenarios' perception (position noise in
the observations) and actuation (a robot's previous action applied again): off changes nothing,
each option does what it says and nothing else, an episode is a function of its seed, and a
VecEnv's env is bit-identical to sim.make_env's."""

from __future__ import annotations

import numpy as np
import pytest

import sim
from sim.config import ConfigError

MISSIONS = ("cooperative_mission", "procedural_mission")


def _dr(**kw) -> dict:
    return {"robustness": kw}


def _play(name: str, steps: int, seed: int = 3, **over):
    """(obs, state, avail, applied actions) along the heuristic team's play, episode 0-..."""
    env = sim.make_env(name, seed=seed, **over)
    policy = sim.heuristic_policy(name)
    env.reset(seed=sim.episode_seed(seed, 0))
    out = []
    for _ in range(steps):
        a = np.asarray(policy(env))
        out.append((env.get_obs().copy(), env.get_state().copy(), env.get_avail_actions().copy()))
        _, done, _ = env.step(a)
        out[-1] += (a, env.last_actions.copy())
        if done:
            env.reset()
    return out


@pytest.mark.parametrize("name", MISSIONS)
def test_options_at_zero_change_nothing(name):
    plain = _play(name, 60)
    zero = _play(name, 60, **_dr(obs_pos_noise=0.0, action_repeat=0.0))
    for (o, s, v, a, _), (o2, s2, v2, a2, _) in zip(plain, zero):
        assert np.array_equal(o, o2) and np.array_equal(s, s2) and np.array_equal(v, v2)
        assert np.array_equal(a, a2)


@pytest.mark.parametrize("name", MISSIONS)
def test_position_noise_moves_only_the_observation(name):
    """The same actions in a noisy and a clean twin: state and mask stay equal, only the
    observation differs, by about the noise (positions are normalised by the world size)."""
    sigma = 0.05
    clean = sim.make_env(name, seed=4)
    noisy = sim.make_env(name, seed=4, **_dr(obs_pos_noise=sigma))
    policy = sim.heuristic_policy(name)
    for env in (clean, noisy):
        env.reset(seed=sim.episode_seed(4, 0))
    size = min(clean.arena.width, clean.arena.height)
    diffs = []
    for _ in range(40):
        assert np.array_equal(clean.get_state(), noisy.get_state())
        assert np.array_equal(clean.get_avail_actions(), noisy.get_avail_actions())
        diffs.append(np.abs(clean.get_obs() - noisy.get_obs()).max())
        a = policy(clean)
        _, done, _ = clean.step(a)
        _, done2, _ = noisy.step(a)
        assert done == done2
        if done:
            break
    assert min(diffs) > 0 and max(diffs) < 12 * sigma / size, diffs


def test_action_repeat_applies_the_previous_action_at_its_rate():
    """Where the new action differs from the previous one and that is still available, the
    previous one is applied in about ``action_repeat`` of the steps; otherwise the new one."""
    p = 0.3
    rows = _play("procedural_mission", 600, **_dr(action_repeat=p))
    repeated = chances = 0
    prev = None
    for _, _, avail, asked, applied in rows:
        if prev is not None:
            for i in range(len(asked)):
                if asked[i] != prev[i] and avail[i, prev[i]]:
                    chances += 1
                    repeated += applied[i] == prev[i]
                else:
                    assert applied[i] == asked[i]
        prev = applied
    assert chances > 300
    assert abs(repeated / chances - p) < 0.07, (repeated, chances)


def test_base_motion_moves_the_robots_as_the_standin_bases_do():
    """From rest a base cannot reach its commanded velocity within one step (acceleration, and
    a UGV's turn toward it), so the first steps are shorter than the arena's own; a reversal
    costs a UGV more than a step; with base_motion off the same actions move the full way."""
    moved = {}
    for motion in (False, True):
        env = sim.make_env("procedural_mission", seed=2, **_dr(base_motion=motion))
        env.reset(seed=sim.episode_seed(2, 0))
        ugv = int(np.flatnonzero(env._is_ugv)[0])
        avail = env.get_avail_actions()
        east, west = 2 + 2, 2 + 3  # the compass moves (sim.actions): north, south, east, west
        assert avail[ugv, east] and avail[ugv, west]
        a = np.ones(env.n_agents, dtype=int)  # the others: stop
        path = [env.pos[ugv].copy()]
        for move in (east, east, west):
            a[ugv] = move
            env.step(a)
            path.append(env.pos[ugv].copy())
        moved[motion] = np.diff(np.array(path)[:, 0])  # east per step, m
    full = float(sim.make_env("procedural_mission").units.speed[ugv]) * 0.5
    assert np.allclose(moved[False], [full, full, -full], atol=1e-6), moved[False]
    first, second, back = moved[True]
    assert 0 <= first < 0.9 * full and first < second <= full + 1e-6, moved[True]
    assert back > -0.5 * full, moved[True]  # a UGV turns round before it drives back


def test_standin_bases_move_the_robots_as_standin_base_does():
    """With standin_bases every robot is a StandinBase: the positions after each step are those
    of bases built, placed and commanded independently here as standin_base and agent_node do
    (a move's cmd_vel at the robot's top speed, a go-to's goal, anything else zero); a robot's
    first move falls short of the arena's full step (a base accelerates from rest)."""
    from sim.actions import N_BASIC_ACTIONS
    from sim.standin.motion import BaseParams, StandinBase

    name = "procedural_mission"
    env = sim.make_env(name, seed=4, **_dr(standin_bases=True))
    policy = sim.heuristic_policy(name)
    env.reset(seed=sim.episode_seed(4, 0))
    kinds, size = env.agent_kinds, (env.arena.width, env.arena.height)
    bases = []
    for i, (x, y) in enumerate(env.pos.tolist()):
        p = BaseParams(kinds[i], float(env.units.speed[i]), float(env.units.radius[i]))
        bases.append(StandinBase(p, size, env.arena.boxes))
        bases[-1].place(x, y, 0.0)
    went_to, first_moves = 0, 0
    for t in range(40):
        a = np.asarray(policy(env))
        alive = env._alive.tolist()
        for i, b in enumerate(bases):
            j = int(a[i]) - N_BASIC_ACTIONS
            b.take_goal(tuple(env.targets[j]) if alive[i] and j >= 0 else None)
            d = sim.move_direction(int(a[i])) if alive[i] else None
            s = float(env.units.speed[i])
            b.take_cmd_vel(*((0.0, 0.0) if d is None else (d[0] * s, d[1] * s)))
            went_to += j >= 0
        rest = [b.v == 0 and b.vx == 0 and b.vy == 0 for b in bases]
        pos0 = env.pos.copy()
        _, done, _ = env.step(a)
        for i in range(env.n_agents):
            if rest[i] and sim.move_direction(int(a[i])) is not None:
                full = float(env.units.speed[i]) * env.dt
                assert 0 < np.hypot(*(env.pos[i] - pos0[i])) < 0.9 * full, (t, i)
                first_moves += 1
        for b in bases:
            b.advance(env.dt)
        assert np.array_equal(env.pos, [(b.x, b.y) for b in bases]), t
        if done:
            break
    assert went_to > 0 and first_moves > 0, (went_to, first_moves)


def test_motion_jitter_varies_the_bases_per_episode_and_robot():
    env = sim.make_env("procedural_mission", seed=3, **_dr(base_motion=True, motion_jitter=0.3))
    rates = []
    for e in range(3):
        env.reset(seed=sim.episode_seed(3, e))
        rates.append([b.max_turn_rate for b in env._bases])
    rates = np.array(rates)
    assert np.all((rates >= 3.0 * 0.7) & (rates <= 3.0 * 1.3))
    assert len(np.unique(rates)) == rates.size  # a draw per episode and robot


@pytest.mark.parametrize(
    "over",
    [
        _dr(obs_pos_noise=0.05, action_repeat=0.2),
        _dr(obs_pos_noise=0.05, base_motion=True, motion_jitter=0.2),
        _dr(standin_bases=True, motion_jitter=0.2),
    ],
    ids=["noise_repeat", "base_motion", "standin_bases"],
)
def test_an_episode_is_a_function_of_its_seed_and_a_vecenv_matches_make_env(over):
    a, b = _play("procedural_mission", 100, **over), _play("procedural_mission", 100, **over)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[4], y[4]) for x, y in zip(a, b))
    venv = sim.VecEnv("procedural_mission", 2, seed=9, **over)
    singles = [sim.make_env("procedural_mission", seed=9 + e, **over) for e in range(2)]
    rng = np.random.default_rng(0)
    for t in range(150):
        av = venv.get_avail_actions()
        for e, env in enumerate(singles):
            assert np.array_equal(venv.get_obs()[e], env.get_obs()), (t, e)
            assert np.array_equal(av[e], env.get_avail_actions()), (t, e)
        actions = np.argmax(rng.random(av.shape) * av, axis=2)
        _, done, _ = venv.step(actions)
        for e, env in enumerate(singles):
            env.step(actions[e])
            if done[e]:
                env.reset()


@pytest.mark.parametrize(
    "name, over, words",
    [
        ("procedural_mission", _dr(obs_pos_noise=-0.1), "obs_pos_noise must be >= 0"),
        ("procedural_mission", _dr(action_repeat=1.5), "action_repeat in [0, 1]"),
        ("procedural_mission", _dr(pos_noise=0.1), "pos_noise"),
        ("procedural_mission", _dr(motion_jitter=0.2), "motion_jitter needs base_motion"),
        ("procedural_mission", _dr(base_motion=True, standin_bases=True), "choose one"),
        ("procedural_mission", _dr(base_motion=True, motion_jitter=1.0), "motion_jitter must"),
        ("procedural_melee", _dr(obs_pos_noise=0.1), "only the mission scenarios"),
    ],
)
def test_bad_options_are_config_errors(name, over, words):
    with pytest.raises(ConfigError, match=None) as e:
        sim.make_env(name, **over)
    assert words in str(e.value), e.value
