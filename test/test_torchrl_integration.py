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
from torchrl.envs.utils import check_env_specs

pytestmark = pytest.mark.timeout(300)
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "torchrl_mappo.py"


@pytest.fixture(scope="module")
def example():
    return runpy.run_path(str(EXAMPLE))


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
