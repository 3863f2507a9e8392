"""PettingZoo ParallelEnv wrapper and rendering."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import sim
from sim.render import save_gif, save_png
from sim.robots import UAV, UGV

pytestmark = pytest.mark.timeout(120)


PROCEDURAL = [n for n in sim.SCENARIOS if n.startswith("procedural_")]


@pytest.mark.parametrize("keep_dead", [False, True])
@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_parallel_api(name, keep_dead):
    parallel_api_test(sim.parallel_env(name, seed=0, keep_dead_agents=keep_dead), num_cycles=150)


def test_the_procedural_scenarios_are_covered():
    assert {"procedural_melee", "procedural_long_range", "procedural_mission"} <= set(PROCEDURAL)


@pytest.mark.parametrize("keep_dead", [False, True])
@pytest.mark.parametrize("name", PROCEDURAL)
def test_parallel_api_open_loop(name, keep_dead):
    """The open-loop check's observations ([one-hot agent id, t / episode_limit]) behind the
    same wrapper: the API holds and the space is the small one."""
    pe = sim.parallel_env(name, seed=0, keep_dead_agents=keep_dead, open_loop=True)
    n = len(pe.possible_agents)
    assert pe.observation_space(pe.possible_agents[0]).shape == (n + 1,)
    parallel_api_test(pe, num_cycles=150)


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_observations_lie_in_the_space_before_the_clip(name):
    """The wrapper clips into Box(-1, 1); the arena's own features must already lie there, or
    the clip would hide a feature out of its range (over many drawn layouts and deaths)."""
    env = sim.make_env(name, seed=0)
    rng = np.random.default_rng(0)
    seen = 0
    for ep in range(5):
        env.reset(seed=ep)
        done = False
        while not done:
            obs, state = env.get_obs(), env.get_state()
            assert np.abs(obs).max() <= 1.0 and np.abs(state).max() <= 1.0, (ep, env.t)
            seen += 1
            av = env.get_avail_actions()
            acts = [int(rng.choice(np.flatnonzero(row))) for row in av]
            _, done, _ = env.step(np.array(acts))
    assert seen > 100


INFO_KEYS = {"action_mask", "utilities", "battle_won", "enemies_killed"}


def random_actions(rng, infos, agents):
    return {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in agents}


def test_reset_and_step_infos_have_the_same_keys_and_state_is_not_repeated():
    pe = sim.parallel_env("homogeneous_long_range", seed=0)
    _, infos = pe.reset(seed=1)
    assert all(set(i) == INFO_KEYS for i in infos.values())
    assert not infos["ugv_0"]["battle_won"] and infos["ugv_0"]["enemies_killed"] == 0
    _, _, _, _, infos = pe.step(random_actions(np.random.default_rng(0), infos, pe.agents))
    assert all(set(i) == INFO_KEYS for i in infos.values())
    assert pe.state().shape == pe.state_space.shape


def test_keep_dead_agents_keeps_every_robot_until_the_end_with_zero_obs_and_noop_mask():
    pe = sim.parallel_env("homogeneous_long_range", seed=0, keep_dead_agents=True)
    saw_dead, lengths = False, []
    for ep in range(6):
        obs, infos = pe.reset(seed=ep)
        t = 0
        while pe.agents:
            assert pe.agents == pe.possible_agents  # nobody leaves before the end
            acts = {
                a: pe.action_space(a).sample() for a in pe.agents
            }  # dead robots get actions too
            obs, rew, term, trunc, infos = pe.step(acts)
            t += 1
            for a in pe.possible_agents:
                if not pe.env.alive[pe._index[a]]:
                    saw_dead = True
                    assert not obs[a].any() and infos[a]["action_mask"].tolist() == [1] + [0] * 8
            assert len(set(term.values())) == 1 and len(set(trunc.values())) == 1
        lengths.append(t)
    assert saw_dead and min(lengths) > 5


def test_actions_for_dead_robots_are_ignored_unless_strict():
    pe = sim.parallel_env("homogeneous_long_range", seed=0)
    rng = np.random.default_rng(0)
    obs, infos = pe.reset(seed=3)
    while len(pe.agents) == len(pe.possible_agents):
        obs, rew, term, trunc, infos = pe.step(random_actions(rng, infos, pe.agents))
    dead = sorted(set(pe.possible_agents) - set(pe.agents))[0]
    pe.step({**random_actions(rng, infos, pe.agents), dead: 1})  # no error
    with pytest.raises(sim.ActionError, match="agents this env does not have"):
        pe.step({"ugv_9": 1})
    strict = sim.parallel_env("homogeneous_long_range", seed=0, strict=True)
    obs, infos = strict.reset(seed=3)
    rng = np.random.default_rng(0)
    while len(strict.agents) == len(strict.possible_agents):
        obs, rew, term, trunc, infos = strict.step(random_actions(rng, infos, strict.agents))
    dead = sorted(set(strict.possible_agents) - set(strict.agents))[0]
    with pytest.raises(sim.ActionError, match="no longer in play"):
        strict.step({**random_actions(rng, infos, strict.agents), dead: 1})


def test_parallel_masks_and_death():
    pe = sim.parallel_env("homogeneous_long_range", seed=0)
    obs, infos = pe.reset(seed=3)
    assert set(obs) == set(pe.possible_agents) == {"ugv_0", "ugv_1", "ugv_2"}
    for a in pe.agents:
        assert infos[a]["action_mask"].shape == (pe.action_space(a).n,)
        assert pe.observation_space(a).contains(obs[a])
    rng = np.random.default_rng(0)
    gone = False
    while pe.agents:
        acts = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in pe.agents}
        n_before = len(pe.agents)
        obs, rew, term, trunc, infos = pe.step(acts)
        gone |= len(pe.agents) < n_before
        assert set(rew) == set(acts)
    assert gone
    strict = sim.parallel_env("homogeneous_long_range", seed=0)
    strict.strict = True
    strict.reset()
    with pytest.raises(sim.ActionError):
        strict.step({"ugv_0": 0, "ugv_1": 1, "ugv_2": 1})


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_render(name, tmp_path):
    env = sim.make_env(name, seed=0)
    frames = [env.render_frame()]
    pol = sim.heuristic_policy(name)
    for _ in range(3):
        env.step(pol(env))
        frames.append(env.render_frame())
    f = frames[-1]
    assert f.dtype == np.uint8 and f.ndim == 3 and f.shape[2] == 3 and f.shape[0] > 100
    assert len(np.unique(f.reshape(-1, 3), axis=0)) > 4, "robots and obstacles drawn"
    assert not np.array_equal(frames[0], frames[-1])
    save_png(f, tmp_path / "f.png")
    save_gif(frames, tmp_path / "a.gif")
    assert (tmp_path / "f.png").stat().st_size > 100 and (tmp_path / "a.gif").stat().st_size > 100


DOCS = Path(__file__).resolve().parents[1] / "docs" / "topics.md"


def documented_obs_sizes() -> dict[str, tuple[int, int, int]]:
    """docs/topics.md's obs size table: scenario -> (robots, sum of the sections, total)."""
    rows = re.findall(
        r"^\| `(\w+)` \| (\d+) \| [^|]+ \| ([\d +]+) = (\d+) \|$", DOCS.read_text(), re.M
    )
    return {n: (int(a), sum(int(x) for x in parts.split("+")), int(t)) for n, a, parts, t in rows}


def test_the_documented_obs_sizes_are_the_scenarios():
    sizes = documented_obs_sizes()
    assert set(sizes) == set(sim.SCENARIOS)
    for name, (robots, sections, total) in sizes.items():
        info = sim.make_env(name).get_env_info()
        assert sections == total == info["obs_shape"] and robots == info["n_agents"], name


def test_procedural_melee_obs_holds_what_docs_topics_says():
    """Own block, enemy slots (visible ones: type one-hot, health, offsets; absent bodies of the
    pool: zeros) at the documented offsets, over several drawn episodes."""
    env = sim.make_env("procedural_melee", seed=0)
    A = env.n_agents
    k = env.n_bodies - A
    own_at = 4 + 8 * k + 7 * (A - 1)
    kinds = env.units.kind
    seen_enemy = absent_slot = 0
    for ep in range(10):
        env.reset(seed=ep)
        obs = env.get_obs()
        for i in range(A):
            o = obs[i]
            own = o[own_at:]
            assert own[0] == pytest.approx(1.0) and own[3] == 1.0  # full health; battery 1
            assert own[1] == pytest.approx(env.pos[i, 0] / env.arena.width, abs=1e-5)
            assert own[2] == pytest.approx(env.pos[i, 1] / env.arena.height, abs=1e-5)
            assert own[4:].tolist() == [kinds[i] == UGV, kinds[i] == UAV]
            for j in range(k):
                slot, body = o[4 + 8 * j : 12 + 8 * j], A + j
                if not env._alive[body]:  # not drawn this episode
                    assert not slot.any()
                    absent_slot += 1
                elif slot[0] == 1.0:
                    seen_enemy += 1
                    assert slot[6:].tolist() == [kinds[body] == UGV, kinds[body] == UAV]
                    assert slot[5] == pytest.approx(1.0) and 0 < slot[2] <= 1.0
                    sight = env.units.sight[i]
                    dx, dy = (env.pos[body] - env.pos[i]) / sight
                    assert slot[3:5] == pytest.approx([dx, dy], abs=1e-5)
    assert seen_enemy > 0 and absent_slot > 0
