"""The one episode-seed scheme of the project: every trainer and the arena node reset episode
``e`` (0, 1, 2, ... in the order a run starts them) of a run with seed ``s`` with
``env.reset(seed=episode_seed(s, e))``: any episode starts from its seed alone (its physics also
remembers the contacts of the episodes before it, so an exact replay plays those first).

Episodes from :data:`HELD_OUT_EPISODE` on are held out for evaluation: a training run never
reaches them, so greedy evaluations never replay a training episode of the same run.
"""

from __future__ import annotations

EPISODE_SEED_STRIDE = (
    1_000_000_000  # episodes per run seed (runs of different seeds never share one)
)
HELD_OUT_EPISODE = EPISODE_SEED_STRIDE // 2


def episode_seed(run_seed: int, episode: int) -> int:
    """Reset seed of episode ``episode`` of the run with seed ``run_seed``."""
    run_seed, episode = int(run_seed), int(episode)
    if run_seed < 0:
        raise ValueError(f"run seed must be >= 0, got {run_seed}")
    if not 0 <= episode < EPISODE_SEED_STRIDE:
        raise ValueError(f"episode index must be in [0, {EPISODE_SEED_STRIDE}), got {episode}")
    return run_seed * EPISODE_SEED_STRIDE + episode


def eval_episode_seed(run_seed: int, k: int) -> int:
    """Reset seed of the k-th held-out (evaluation) episode of the run with seed ``run_seed``."""
    return episode_seed(run_seed, HELD_OUT_EPISODE + int(k))
