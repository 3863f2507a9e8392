"""Episode collection: padded batch layout, terminal vs time-limit flags, in-process == workers."""

import numpy as np
import torch
from toy_env import ToyNeedsEnv

from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.algo_config import IVDACConfig
from ivrl_ros.learning.runner import EpisodeRunner, InprocArenas, SubprocArenas


class VarEnv(ToyNeedsEnv):
    """episode i of env with seed s: terminal after 3 + s steps if s is odd, else time limit 6."""

    def __init__(self, seed):
        super().__init__(
            n_agents=2, episode_limit=6, seed=seed, terminal_at=(3 + seed) if seed % 2 else None
        )


def _runner(arenas_cls, n_envs=4, **kw):
    info = VarEnv(0).get_env_info()
    torch.manual_seed(0)
    actor = Actor(IVDACConfig(), info)
    actor.seed(0)
    return EpisodeRunner(arenas_cls(VarEnv, n_envs, 0, **kw), actor, info)


def test_batch_layout_terminal_and_truncated():
    batch, stats = _runner(InprocArenas).run()
    # seeds 0..3: lengths 6 (limit), 4 (terminal), 6 (limit), 6 (terminal at 6 == limit)
    np.testing.assert_array_equal(stats.length, [6, 4, 6, 6])
    assert batch.obs.shape[:3] == (4, 7, 2) and batch.actions.shape == (4, 6, 2)
    np.testing.assert_array_equal(batch.mask.sum(1).numpy(), [6, 4, 6, 6])
    # terminal flag only on a terminal outcome; a time-limit end bootstraps (flag 0)
    assert batch.terminated[0].sum() == 0 and batch.terminated[2].sum() == 0
    assert batch.terminated[1, 3] == 1 and batch.terminated[1].sum() == 1
    assert batch.terminated[3, 5] == 1
    assert batch.mask[1, 4:].sum() == 0 and batch.env_steps == 22
    # the final observation is stored after the last step (for the truncation bootstrap)
    assert batch.obs[0, 6].abs().sum() > 0
    np.testing.assert_allclose(batch.needs_w.sum(-1)[batch.mask > 0].numpy(), 1.0, atol=1e-6)


def test_worker_processes_give_the_same_episodes():
    b1, s1 = _runner(InprocArenas).run()
    r2 = _runner(SubprocArenas, n_workers=2)
    b2, s2 = r2.run()
    r2.arenas.close()
    for f in ("obs", "state", "actions", "utilities", "terminated", "mask"):
        torch.testing.assert_close(getattr(b1, f), getattr(b2, f))
    np.testing.assert_array_equal(s1.length, s2.length)
