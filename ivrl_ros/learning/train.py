"""Fast-path trainer: vectorised arenas in-process (or worker processes) -> IVDAC learner.

    ivrl_train [--config config/train.yaml] [--algo ivdac_mix] [--scenario homogeneous_long_range]
        [--seed N] [--set FIELD=VALUE ...] [--run-dir DIR] [--force] | --resume RUN_DIR

A run folder (``runs/<algo>_<scenario>_s<seed>`` by default) receives ``config.yaml`` (the fully
resolved config), ``train.csv``, ``eval.csv`` (greedy evaluations: win rate, enemies killed per
unit, extrinsic return, mean needs weight per category), ``checkpoint.pt`` (atomic; what
``Actor.from_checkpoint`` and ``--resume`` read), ``best.pt`` (the policy of the best greedy
evaluation so far, same format), ``learning_curve.png``, ``needs_weights.png``,
``summary.json`` and TensorBoard events under ``tb/`` when tensorboard is installed. A folder
holds one run: ``ivrl_train`` refuses to start another in it unless ``--force`` replaces it
(``--resume`` continues it); the command line is :mod:`.train_cli`.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

import sim
from sim.config import ConfigError

from . import checkpoint as ckpt
from . import envs, run_folder
from .acting import behaviour_log_probs
from .config import TrainConfig, to_dict
from .episodes import EpisodeStats
from .metrics import CSVLog, TBLog, plot_run
from .run_folder import peak_rss_mib, provenance
from .runner import EnvFactory, EpisodeRunner, InprocArenas, SubprocArenas, VecArenas
from .training_state import TrainingState


def default_run_dir(cfg: TrainConfig) -> Path:
    """``<runs_dir>/<run_name>``, the name by default ``<algo>_<scenario>_s<seed>`` (runs_dir
    is relative to the working directory)."""
    label = cfg.scenario.replace(":", "-")  # an env factory spec: a folder-name friendly form
    return Path(cfg.runs_dir) / (cfg.run_name or f"{cfg.algo.name}_{label}_s{cfg.seed}")


class Trainer:
    """The fast trainer: a TrainingState fed by batched episodes from in-process arenas.

    ``resume`` continues the run in ``run_dir`` from its checkpoint; ``replace`` deletes the run
    files a folder holds before a new run starts (``--force``). With neither, the caller makes
    sure the folder holds no run (``ivrl_train`` refuses one: run_folder.check_new_run)."""

    def __init__(
        self,
        cfg: TrainConfig,
        run_dir: str | Path | None = None,
        resume: bool = False,
        replace: bool = False,
    ):
        self.cfg = cfg
        torch.set_num_threads(max(1, cfg.torch_threads))
        envs.check_scenario(cfg.scenario)
        self.run_dir = Path(run_dir) if run_dir else default_run_dir(cfg)
        random.seed(cfg.seed)
        np.random.seed(cfg.seed)
        self.state = TrainingState.fresh(cfg.scenario, cfg.algo, cfg.seed, cfg.env_overrides)
        self.actor, self.learner = self.state.actor, self.state.learner
        self.env_info, self.need_names = self.state.env_info, self.state.need_names
        self.actor.seed(cfg.seed)
        if resume:
            self.state.restore(ckpt.load_checkpoint(self.run_dir / "checkpoint.pt"), resume=True)
            self.actor.seed(cfg.seed + 1_000_003 * self.actor.version)
        elif replace:
            run_folder.clear_run(self.run_dir)  # the old run's files, nothing else
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.counters = self.state.counters
        self.wall_offset = self.counters.wall_s
        # every episode is reset with sim.episode_seed(seed, its index): resumed runs go on with
        # fresh episodes; evaluations replay the same held-out episodes each time
        self.arenas = self._arenas(0 if cfg.ray_address else cfg.batch_episodes)
        # greedy evaluations run in arenas of their own by default: an arena's physics carries
        # contact state across episodes, so shared arenas would make the training depend on how
        # often it is evaluated; eval_envs=0 shares them (the fewest env copies) unless Ray
        # collects the training episodes (then this process has no arenas to share)
        if cfg.eval_envs is None or (cfg.eval_envs == 0 and cfg.ray_address):
            own = min(cfg.eval_episodes, 32 if cfg.ray_address else cfg.batch_episodes)
        else:
            own = cfg.eval_envs
        self.eval_n = own or cfg.batch_episodes
        self.eval_arenas = self._arenas(own) if own else self.arenas
        self.runner = EpisodeRunner(self.arenas, self.actor, self.env_info)
        self.eval_runner = EpisodeRunner(self.eval_arenas, self.actor, self.env_info)
        self.train_log = CSVLog(self.run_dir / "train.csv")
        self.eval_log = CSVLog(self.run_dir / "eval.csv")
        if resume:
            self.train_log.truncate_after(self.counters.env_steps)
            self.eval_log.truncate_after(self.counters.env_steps)
        self.tb = TBLog(self.run_dir / "tb", cfg.tensorboard)
        self.rollouts = None
        if cfg.ray_address:
            from .ray_rollouts import RayRollouts
            from .training_state import actor_spec

            self.rollouts = RayRollouts(
                cfg.ray_address,
                cfg.ray_workers,
                actor_spec(self.actor),
                cfg.scenario,
                cfg.env_overrides,
                cfg.batch_episodes,
                cfg.seed,
                cfg.max_policy_lag,
                self.counters.episodes,
                self.actor.weights_blob(),
                sync=cfg.ray_sync,
            )
        with open(self.run_dir / "config.yaml", "w") as f:
            yaml.safe_dump(to_dict(cfg), f, sort_keys=False)
        with open(
            self.run_dir / ("provenance_resume.json" if resume else "provenance.json"), "w"
        ) as f:
            json.dump(provenance(), f, indent=2)

    def _arenas(self, n: int):
        factory = EnvFactory(self.cfg.scenario, self.cfg.env_overrides)
        if self.cfg.vec_mode == "subproc":
            return SubprocArenas(factory, n, self.cfg.seed, self.cfg.n_workers)
        if self.cfg.vec_mode == "batched":
            if envs.is_factory_spec(self.cfg.scenario):
                raise ConfigError(
                    "vec_mode batched is the project's scenarios' VecEnv; an env "
                    f"of your own ({self.cfg.scenario}) runs inproc or subproc"
                )
            return VecArenas(self.cfg.scenario, n, self.cfg.seed, self.cfg.env_overrides)
        return InprocArenas(factory, n, self.cfg.seed)

    @property
    def env_steps(self) -> int:
        return self.counters.env_steps

    @property
    def last_eval(self) -> dict[str, float]:
        return self.counters.last_eval

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: Path | None = None, **meta: Any) -> Path:
        """Atomic checkpoint (TrainingState schema) with the train config as metadata."""
        self.counters.wall_s = self.wall_s()
        return self.state.save(
            path or self.run_dir / "checkpoint.pt", train_config=to_dict(self.cfg), **meta
        )

    # ------------------------------------------------------------------ loop
    def wall_s(self) -> float:
        return self.wall_offset + (time.time() - self.t0 if hasattr(self, "t0") else 0.0)

    def evaluate(self) -> dict[str, float]:
        rounds = math.ceil(self.cfg.eval_episodes / self.eval_n)
        n, seed = self.eval_n, self.cfg.seed
        stats = EpisodeStats.concat(
            [
                self.eval_runner.run(
                    greedy=True,
                    seeds=[sim.eval_episode_seed(seed, r * n + e) for e in range(n)],
                )[1]
                for r in range(rounds)
            ],
            limit=self.cfg.eval_episodes,
        )
        return stats.summary(self.actor.n_agents, self.need_names)

    def _eval_and_log(self) -> dict[str, float]:
        t = time.time()
        ev = self.evaluate()
        row = {
            "env_steps": self.env_steps,
            "episodes": self.counters.episodes,
            "updates": self.actor.version,
            "wall_s": round(self.wall_s(), 1),
            **{k: round(v, 5) for k, v in ev.items()},
            "eval_s": round(time.time() - t, 2),
        }
        self.eval_log.write(row)
        self.tb.scalars(row, self.env_steps, "eval")
        self.counters.last_eval = ev
        self.last_eval_step = self.env_steps
        if ev["win_rate"] > self.counters.best_win or not (self.run_dir / "best.pt").exists():
            # the best greedy policy so far (deploy it: innate-value runs can drift later)
            self.counters.best_win = max(self.counters.best_win, ev["win_rate"])
            self.save(self.run_dir / "best.pt", best_eval=dict(ev))
        return ev

    def train(self) -> dict[str, Any]:
        cfg = self.cfg
        self.t0 = time.time()
        next_eval = (self.env_steps // cfg.eval_every + 1) * cfg.eval_every if self.env_steps else 0
        next_ckpt = (self.env_steps // cfg.checkpoint_every + 1) * cfg.checkpoint_every
        next_log = self.env_steps + cfg.log_every
        t_print, steps_window, t_window = 0.0, 0, time.time()
        acc: dict[str, list[float]] = {}
        stopped = "budget"
        while True:
            if self.env_steps >= next_eval:
                ev = self._eval_and_log()
                next_eval += cfg.eval_every
                if cfg.stop_win_rate is not None and ev["win_rate"] >= cfg.stop_win_rate:
                    stopped = "stop_win_rate"
                    break
            if self.env_steps >= cfg.total_env_steps:
                break
            t_c = time.time()
            first = self.counters.episodes
            if self.rollouts is None:
                batch, stats = self.runner.run(
                    greedy=False,
                    seeds=[
                        sim.episode_seed(cfg.seed, first + e) for e in range(cfg.batch_episodes)
                    ],
                )
                lag = 0
            else:
                batch, stats, lag = self.rollouts.next(self.actor.version)
            t_u = time.time()
            m = self.update(batch)
            if self.rollouts is not None:
                self.rollouts.publish(self.actor.weights_blob())
                m["policy_lag"], m["dropped_batches"] = lag, self.rollouts.dropped
            t_done = time.time()
            n_steps = batch.env_steps
            self.counters.add_update(n_steps, len(stats.won))
            steps_window += n_steps
            m.update(stats.summary(self.actor.n_agents, self.need_names, prefix="train_"))
            m["collect_s"], m["update_s"] = t_u - t_c, t_done - t_u
            for k, v in m.items():
                acc.setdefault(k, []).append(v)
            if self.env_steps >= next_log:
                sps = steps_window / max(time.time() - t_window, 1e-9)
                row = {
                    "env_steps": self.env_steps,
                    "episodes": self.counters.episodes,
                    "updates": self.actor.version,
                    "wall_s": round(self.wall_s(), 1),
                    "sps": round(sps, 1),
                    **{k: round(float(np.mean(v)), 5) for k, v in acc.items()},
                }
                self.train_log.write(row)
                self.tb.scalars(row, self.env_steps, "train")
                acc.clear()
                steps_window, t_window = 0, time.time()
                next_log += cfg.log_every
                if cfg.progress and time.time() - t_print > 10:
                    t_print = time.time()
                    self._progress(row)
            if self.env_steps >= next_ckpt:
                self.save()
                next_ckpt += cfg.checkpoint_every
            if cfg.max_wall_minutes is not None and self.wall_s() >= 60.0 * cfg.max_wall_minutes:
                stopped = "max_wall_minutes"
                break
        if getattr(self, "last_eval_step", None) != self.env_steps:
            self._eval_and_log()  # the final policy is always evaluated
        self.save()
        plots = plot_run(self.run_dir, f"{cfg.algo.name} on {cfg.scenario}, seed {cfg.seed}")
        summary = {
            "algo": cfg.algo.name,
            "scenario": cfg.scenario,
            "seed": cfg.seed,
            "env_steps": self.env_steps,
            "episodes": self.counters.episodes,
            "updates": self.actor.version,
            "wall_s": round(self.wall_s(), 1),
            "stopped": stopped,
            "final_eval": self.last_eval,
            "best_win_rate": self.counters.best_win,
            "peak_rss_mib": round(peak_rss_mib(), 1),
            "run_dir": str(self.run_dir),
            "plots": [str(p) for p in plots],
        }
        with open(self.run_dir / "summary.json", "w") as f:
            json.dump(summary, f, indent=2)
        self.close()
        if cfg.progress:
            print(
                f"[{cfg.algo.name} {cfg.scenario} s{cfg.seed}] done: {self.env_steps} env steps, "
                f"{summary['wall_s']} s, final greedy win rate {self.last_eval.get('win_rate', float('nan')):.3f}",
                flush=True,
            )
        return summary

    def update(self, batch) -> dict[str, float]:
        """One learner update on the batch, or one per minibatch of ``minibatch_episodes``
        episodes (metrics averaged over them; ``minibatch_vtrace``: V-trace-corrected)."""
        k = self.cfg.minibatch_episodes
        if not k or k >= len(batch.mask):
            return self.learner.update(batch)
        if self.cfg.minibatch_vtrace and batch.behaviour_logp is None:
            # the policy that acted; every update after the first learns from an older one's data
            batch.behaviour_logp = behaviour_log_probs(self.actor, batch)
        parts = [self.learner.update(mb) for mb in batch.minibatches(k)]
        return {key: float(np.mean([p[key] for p in parts])) for key in parts[0]}

    def _progress(self, row: dict[str, Any]) -> None:
        c = self.cfg
        frac = self.env_steps / max(c.total_env_steps, 1)
        bar = "#" * int(20 * frac) + "." * (20 - int(20 * frac))
        ev = self.last_eval
        print(
            f"[{c.algo.name} s{c.seed}] [{bar}] {self.env_steps / 1e3:.0f}k/{c.total_env_steps / 1e3:.0f}k "
            f"{row['sps']:.0f} sps | train win {row.get('train_win_rate', 0):.2f} "
            f"ret {row.get('train_ext_return', 0):.1f} | eval win {ev.get('win_rate', float('nan')):.2f} "
            f"| ent {row.get('entropy', 0):.2f} critic {row.get('critic', 0):.3f}",
            flush=True,
        )

    def close(self) -> None:
        self.tb.close()
        if self.rollouts is not None:
            self.rollouts.close()
        self.arenas.close()
        if self.eval_arenas is not self.arenas:
            self.eval_arenas.close()


def parse_args(argv=None) -> argparse.Namespace:
    """``ivrl_train``'s command line (the CLI lives in :mod:`.train_cli`)."""
    from .train_cli import parse_args as parse

    return parse(argv)


def main(argv=None) -> int:
    """``ivrl_train`` (see :func:`.train_cli.main`)."""
    from .train_cli import main as run

    return run(argv)


if __name__ == "__main__":
    sys.exit(main())
