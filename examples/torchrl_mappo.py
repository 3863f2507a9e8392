#!/usr/bin/env python3
"""MAPPO on the arena with TorchRL, through PettingZoo: the arena inside someone else's trainer.

    pip install -r examples/requirements.txt        # torchrl, tensordict (optional extras)
    python examples/torchrl_mappo.py --scenario heterogeneous_melee --frames 300000

``sim.parallel_env(..., keep_dead_agents=True)`` keeps every robot in play until the episode
ends (a dead one: zero observation, only the no-op in its mask), which TorchRL's
``PettingZooWrapper`` needs for its fixed agent groups; ``done_on_any=False`` so that an episode
ends with the team's outcome, not at the first death. Decentralised actors (shared MLP, masked
categorical) and a centralised critic over all robots' observations, clipped PPO with GAE.
The project's own trainer (``ivrl_train --algo mappo``) is the faster way to train on the arena;
this script shows the integration, and prints env steps per second and the greedy win rate.
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict.nn import TensorDictModule
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import ExplorationType, MarlGroupMapType, set_exploration_type
from torchrl.modules import MaskedCategorical, MultiAgentMLP, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss, ValueEstimators

import sim

GROUP = "agents"


def make_env(scenario: str, seed: int) -> PettingZooWrapper:
    return PettingZooWrapper(
        env=sim.parallel_env(scenario, seed=seed, keep_dead_agents=True),
        group_map=MarlGroupMapType.ALL_IN_ONE_GROUP,
        return_state=True,
        use_mask=True,
        categorical_actions=True,
        done_on_any=False,
        seed=seed,
    )


def make_agents(env: PettingZooWrapper, hidden: int = 64):
    """(policy, critic): per-robot actor on its own observation, critic on all observations."""
    n = len(env.group_map[GROUP])
    obs_dim = env.observation_spec[GROUP, "observation"].shape[-1]
    n_actions = env.full_action_spec[GROUP, "action"].space.n
    net = MultiAgentMLP(
        obs_dim,
        n_actions,
        n,
        centralized=False,
        share_params=True,
        depth=2,
        num_cells=hidden,
        activation_class=torch.nn.ReLU,
    )
    logits = TensorDictModule(net, in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "logits")])
    policy = ProbabilisticActor(
        logits,
        spec=env.full_action_spec[GROUP, "action"],
        in_keys={"logits": (GROUP, "logits"), "mask": (GROUP, "action_mask")},
        out_keys=[(GROUP, "action")],
        distribution_class=MaskedCategorical,
        return_log_prob=True,
        log_prob_key=(GROUP, "sample_log_prob"),
    )
    value = MultiAgentMLP(
        obs_dim,
        1,
        n,
        centralized=True,
        share_params=True,
        depth=2,
        num_cells=hidden,
        activation_class=torch.nn.ReLU,
    )
    critic = TensorDictModule(
        value, in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "state_value")]
    )
    return policy, critic


def greedy_win_rate(env: PettingZooWrapper, policy, episodes: int) -> float:
    """Greedy episodes (mode of the masked policy) from fresh resets; fraction won."""
    wins = 0
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            td = env.rollout(10_000, policy, break_when_any_done=True)
            wins += bool(td["next", GROUP, "info", "battle_won"][-1].any())
    return wins / episodes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="heterogeneous_melee", choices=sim.SCENARIOS)
    p.add_argument("--frames", type=int, default=300_000, help="env steps of training")
    p.add_argument("--frames-per-batch", type=int, default=4000)
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--minibatch", type=int, default=800)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--eval-episodes", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    torch.manual_seed(a.seed)
    torch.set_num_threads(1)
    env = make_env(a.scenario, a.seed)
    policy, critic = make_agents(env)
    loss = ClipPPOLoss(
        policy, critic, clip_epsilon=0.2, entropy_coeff=0.01, normalize_advantage=True
    )
    loss.set_keys(
        reward=(GROUP, "reward"),
        action=(GROUP, "action"),
        value=(GROUP, "state_value"),
        sample_log_prob=(GROUP, "sample_log_prob"),
        done=(GROUP, "done"),
        terminated=(GROUP, "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optim = torch.optim.Adam(loss.parameters(), a.lr)
    frames, t0 = 0, time.time()
    while frames < a.frames:
        with torch.no_grad():
            batch = env.rollout(a.frames_per_batch, policy, break_when_any_done=False)
            # the team-level done flags, per robot (what GAE reads beside the per-robot reward)
            for key in ("done", "terminated"):
                batch["next", GROUP, key] = (
                    batch["next", key].unsqueeze(-2).expand(batch["next", GROUP, "reward"].shape)
                )
            loss.value_estimator(
                batch,
                params=loss.critic_network_params,
                target_params=loss.target_critic_network_params,
            )
        frames += batch.numel()
        flat = batch.reshape(-1)
        for _ in range(a.epochs):
            for idx in torch.randperm(flat.numel()).split(a.minibatch):
                out = loss(flat[idx])
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
                optim.step()
        wins = batch["next", GROUP, "info", "battle_won"][batch["next", "done"].squeeze(-1)]
        won = float(wins.any(-1).float().mean()) if wins.numel() else float("nan")
        print(
            f"{frames:8d} env steps  {frames / (time.time() - t0):6.0f} steps/s  "
            f"sampled win rate {won:.2f}",
            flush=True,
        )
    print(
        f"greedy win rate over {a.eval_episodes} episodes: "
        f"{greedy_win_rate(env, policy, a.eval_episodes):.3f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
