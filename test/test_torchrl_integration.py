"""The arena inside TorchRL (optional extras, examples/requirements.txt, installed by
scripts/test.sh): PettingZooWrapper passes check_env_specs and a 2,000-step rollout sees robots
die without ending episodes; the TorchRL MAPPO example trains for a couple of batches."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest
import torch

pytest.importorskip(
    "torchrl", reason="TorchRL is an optional extra: pip install -r examples/requirements.txt"
)
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import MarlGroupMapType, check_env_specs

import sim

pytestmark = pytest.mark.timeout(300)
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "torchrl_mappo.py"


@pytest.fixture(scope="module")
def example():
    return runpy.run_path(str(EXAMPLE))


@pytest.mark.slow
def test_pettingzoo_wrapper_specs_and_rollout_with_deaths(example):
    env = example["make_env"]("homogeneous_long_range", 0)
    check_env_specs(env)
    policy, _ = example["make_agents"](env)
    with torch.no_grad():
        td = env.rollout(2000, policy, break_when_any_done=False)
    assert td.batch_size == torch.Size([2000])
    mask = td["agents", "action_mask"]  # [T, n, A]
    dead = mask[..., 0] & ~mask[..., 1:].any(-1)  # only the no-op left
    done = td["next", "done"].squeeze(-1)
    assert dead.any(), "no robot died in 2,000 steps"
    # a death does not end the episode (done_on_any=False): in most episodes the team plays on
    # with a robot down (a step with a dead robot that is not the episode's last)
    ends = torch.nonzero(done).squeeze(-1).tolist()
    starts = [0] + [e + 1 for e in ends[:-1]]
    played_on = [bool((dead[s:e].any(-1)).any()) for s, e in zip(starts, ends)]
    assert len(ends) > 20 and sum(played_on) > 0.5 * len(ends), (len(ends), sum(played_on))


@pytest.mark.parametrize("open_loop", [False, True])
@pytest.mark.parametrize("name", [n for n in sim.SCENARIOS if n.startswith("procedural_")])
def test_procedural_scenarios_pass_check_env_specs(name, open_loop):
    """Each procedural scenario (and its open-loop check) behind the example's wrapper settings:
    specs hold and a rollout over several drawn episodes keeps every robot's shape."""
    kw = {"open_loop": True} if open_loop else {}
    pz = sim.parallel_env(name, seed=0, keep_dead_agents=True, **kw)
    n = len(pz.possible_agents)
    env = PettingZooWrapper(
        env=pz,
        group_map=MarlGroupMapType.ALL_IN_ONE_GROUP,
        return_state=True,
        use_mask=True,
        categorical_actions=True,
        done_on_any=False,
        seed=0,
    )
    check_env_specs(env)
    obs_dim = n + 1 if open_loop else sim.make_env(name).get_env_info()["obs_shape"]
    with torch.no_grad():
        td = env.rollout(300, break_when_any_done=False)
    assert td["agents", "observation"].shape == (300, n, obs_dim)
    assert td["next", "done"].sum() >= 3, "several episodes (layouts) drawn"


@pytest.mark.slow
def test_torchrl_mappo_example_runs(example, capsys):
    assert (
        example["main"](
            [
                "--scenario",
                "homogeneous_long_range",
                "--frames",
                "2000",
                "--frames-per-batch",
                "1000",
                "--eval-episodes",
                "2",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "2000 env steps" in out and "greedy win rate over 2 episodes" in out
