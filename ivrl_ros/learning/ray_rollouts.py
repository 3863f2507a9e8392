"""Rollout workers on a Ray cluster for the fast trainer (``ivrl_train --ray auto|ADDRESS``).

Each worker is a Ray actor holding ``batch_episodes`` arenas and a copy of the team's Actor. It
plays a batch of whole episodes with the weights it was last sent and returns them with the
behaviour log-probabilities of the actions it took (recomputed from its own weights after the
episodes: the same numbers the sampling used), its policy version and its statistics. The
learner never makes a worker wait for an update: as soon as a batch arrives, that worker is sent
its next episodes together with the newest weights the learner has, then the learner updates on
the batch it got, with V-trace correcting for the versions it lags by (``learner.targets``).
Batches more than ``max_policy_lag`` versions old are dropped and counted.

``sync=True`` (``ray_sync``) is the synchronous alternative (A2C-style data parallelism): each
batch is split across the workers, all of them act with the newest weights, and the learner
updates on the joined batch. Every batch is on-policy (lag 0) and the same size as in one
process, so learning per env step is the single-process algorithm's; only collection runs in
parallel, and the workers wait while the learner updates.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

import sim

from .acting import behaviour_log_probs
from .episodes import Batch, EpisodeStats


class RolloutWorker:
    """A Ray actor: arenas + Actor copy -> batches of whole episodes (see the module docstring)."""

    def __init__(
        self,
        spec: dict[str, Any],
        scenario: str,
        env_overrides: dict[str, Any],
        n_envs: int,
        seed: int,
        index: int,
    ):
        torch.set_num_threads(1)
        from .runner import EnvFactory, EpisodeRunner, InprocArenas
        from .training_state import actor_from_spec

        self.actor = actor_from_spec(spec)
        # worker 0 samples like the single-process trainer (which does not sample with Ray): one
        # sync worker reproduces the single-process run exactly
        self.actor.seed(seed + 7919 * index)
        self.arenas = InprocArenas(EnvFactory(scenario, env_overrides), n_envs, seed)
        self.runner = EpisodeRunner(self.arenas, self.actor, self.actor.env_info)

    def collect(
        self, seeds: Sequence[int], blob: bytes | None, behaviour: bool = True
    ) -> dict[str, Any]:
        """Load ``blob`` (if given), play one episode per seed; the batch as numpy arrays, with
        the behaviour log-probabilities unless ``behaviour`` is False (sync: on-policy)."""
        if blob is not None:
            self.actor.load_weights_blob(blob)
        t0 = time.time()
        batch, stats = self.runner.run(greedy=False, seeds=list(seeds))
        if behaviour:
            batch.behaviour_logp = behaviour_log_probs(self.actor, batch)
        arrays = {k: v.numpy().copy() for k, v in vars(batch).items() if v is not None}
        return {
            "batch": arrays,
            "stats": stats,
            "version": self.actor.version,
            "collect_s": time.time() - t0,
        }


def _batch_of(out: dict[str, Any]) -> Batch:
    """A worker's reply as a Batch (writable copies of the arrays Ray hands back read-only)."""
    return Batch(**{k: torch.from_numpy(np.array(v)) for k, v in out["batch"].items()})


class RayRollouts:
    """The learner's side: ``workers`` RolloutWorkers kept busy, batches handed out in arrival
    order (``next``), new weights passed along with each worker's next job (``publish``)."""

    def __init__(
        self,
        address: str,
        workers: int,
        spec: dict[str, Any],
        scenario: str,
        env_overrides: dict[str, Any],
        batch_episodes: int,
        seed: int,
        max_policy_lag: int,
        first_episode: int,
        weights: bytes,
        sync: bool = False,
    ):
        import ray

        self.owns_ray = not ray.is_initialized()
        if self.owns_ray:
            ray.init(
                address=address,
                log_to_driver=False,
                runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}},
            )
        self.ray, self.seed, self.n, self.sync = ray, seed, batch_episodes, sync
        self.max_lag = max_policy_lag
        # sync: worker i plays share[i] of each batch's episodes (the batch split as evenly as
        # possible); async: every worker plays whole batches
        self.share = (
            [batch_episodes // workers + (i < batch_episodes % workers) for i in range(workers)]
            if sync
            else [batch_episodes] * workers
        )
        remote = ray.remote(num_cpus=1)(RolloutWorker)
        self.workers = [
            remote.remote(spec, scenario, dict(env_overrides), self.share[i], seed, i)
            for i in range(workers)
        ]
        self.next_episode = first_episode
        self.blob: Any = ray.put(weights)  # ray object ref of the newest weights
        self.pending: dict[Any, int] = {}  # job ref -> worker index
        self.dropped = 0
        if not sync:
            for i in range(workers):
                self.pending[self._dispatch(i)] = i

    def _dispatch(self, i: int) -> Any:
        """Worker ``i``'s next episodes with the newest weights; the job's ref."""
        k = self.share[i]
        seeds = [sim.episode_seed(self.seed, self.next_episode + e) for e in range(k)]
        self.next_episode += k
        return self.workers[i].collect.remote(seeds, self.blob, not self.sync)

    def publish(self, blob: bytes) -> None:
        """The learner's new weights: every job dispatched from now on carries them."""
        self.blob = self.ray.put(blob)

    def next(self, learner_version: int) -> tuple[Batch, EpisodeStats, int]:
        """The next batch that is at most ``max_policy_lag`` versions old, its statistics and its
        lag; the worker that sent it is given its next episodes first. Sync: the next batch,
        collected by all the workers with the newest weights (lag 0)."""
        if self.sync:
            outs = self.ray.get([self._dispatch(i) for i in range(len(self.workers))])
            batch = Batch.concat([_batch_of(o) for o in outs])  # the current policy's: on-policy
            return batch, EpisodeStats.concat([o["stats"] for o in outs]), 0
        while True:
            (ref,), _ = self.ray.wait(list(self.pending), num_returns=1)
            i = self.pending.pop(ref)
            out = self.ray.get(ref)
            self.pending[self._dispatch(i)] = i
            lag = learner_version - int(out["version"])
            if lag > self.max_lag:
                self.dropped += 1
                continue
            return _batch_of(out), out["stats"], lag

    def close(self) -> None:
        for w in self.workers:
            self.ray.kill(w)
        if self.owns_ray:
            self.ray.shutdown()
