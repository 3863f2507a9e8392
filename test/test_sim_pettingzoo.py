"""PettingZoo ParallelEnv wrapper and rendering."""
from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import sim
from sim.render import save_gif, save_png

pytestmark = pytest.mark.timeout(120)


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_parallel_api(name):
    parallel_api_test(sim.parallel_env(name, seed=0), num_cycles=150)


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
