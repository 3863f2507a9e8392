"""The policy-averaging ablation (studies/policy_average/README.md): train one run as
``ivrl_train`` does (the learner's weights act and learn), keep a PolicyAverage of the actor's
weights at each of several rates, and at the end re-evaluate the learner's policy and each
average with 200 greedy episodes (``evaluate``, seed 777). One run gives the paired comparison of
every rate, since averaging does not change training. It ran as scripts/policy_average_study.py
and needs ``learning/averaging.py``, which left the code with the rejected candidate: run it at
tag ``notebook`` (``git checkout notebook``), from the repository root:

    PYTHONPATH=. python scripts/policy_average_study.py --algo ivdac_mix \
        --scenario cooperative_mission --seed 2 --run-dir runs/average/ivdac_mix_s2 \
        --set total_env_steps=300000 --set eval_every=10000 --set tensorboard=false \
        --set vec_mode=batched [--rates 0.01 0.02 0.05 0.1]

writes RUN_DIR/average_eval.json ({"learner": ..., "average_0.1": ...}) and prints the win rates.
"""

from __future__ import annotations

import argparse
import json
import sys

from ivrl_ros.learning.averaging import PolicyAverage
from ivrl_ros.learning.config import build_train_config
from ivrl_ros.learning.evaluate import evaluate
from ivrl_ros.learning.train import Trainer, parse_args


class AveragingTrainer(Trainer):
    """A Trainer that also keeps a PolicyAverage at each rate (after every learner update)."""

    def __init__(self, *args, rates: list[float], **kw):
        super().__init__(*args, **kw)
        self.averages = {r: PolicyAverage(r) for r in rates}

    def update(self, batch):
        m = super().update(batch)
        for average in self.averages.values():
            average.update(self.actor)
        return m


def main(argv=None) -> int:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--rates", type=float, nargs="+", default=[0.01, 0.02, 0.05, 0.1])
    own, rest = p.parse_known_args(argv)
    args = parse_args(rest)
    cfg = build_train_config(args.config, args.algo, args.scenario, args.seed, args.overrides)
    if cfg.minibatch_episodes:
        raise SystemExit(
            "policy_average_study: one update per collection only (no minibatch_episodes)"
        )
    trainer = AveragingTrainer(cfg, run_dir=args.run_dir, rates=own.rates)
    trainer.train()
    out = {"learner": evaluate(trainer.run_dir / "checkpoint.pt", 200, 777)}
    for rate, average in trainer.averages.items():
        with average.applied(trainer.actor):
            path = trainer.save(trainer.run_dir / f"average_{rate}.pt")
        out[f"average_{rate}"] = evaluate(path, 200, 777)
    with open(trainer.run_dir / "average_eval.json", "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps({k: round(v["win_rate"], 3) for k, v in out.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
