"""Fine-tune trained checkpoints in another world: each run folder is copied to
``<run>_<variant>`` and continued there with ``ivrl_train --resume`` for ``--steps`` more env
steps (the learner's clocks go on where they were), the variant's overrides in place.

    . install/setup.bash
    PYTHONPATH=. python studies/sim_to_real/finetune.py RUN_DIR [RUN_DIR ...] --variant standin_ft

Variants: ``standin_ft`` trains on ``standin_base``'s own bases (``robustness.standin_bases``);
``more`` is its control, the same extra steps in the run's own world; ``long`` trains on there
(``--steps 1400000``: 2M env steps in all, where the curves flatten). A copy that exists is
resumed (an interrupted fine-tune goes on); one that has its budget is skipped.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import torch
import yaml

from ivrl_ros.learning.train import main as ivrl_train

VARIANTS = {
    "standin_ft": ["env_overrides.robustness.standin_bases=true"],
    "more": [],
    "long": [],  # the arena again, with --steps 1400000: 2M env steps in all
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="trained run folders")
    ap.add_argument("--variant", choices=sorted(VARIANTS), required=True)
    ap.add_argument("--steps", type=int, default=300_000, help="env steps to add")
    a = ap.parse_args()
    torch.set_num_threads(1)
    for run in a.runs:
        out = run.with_name(f"{run.name}_{a.variant}")
        if not out.exists():
            shutil.copytree(run, out)
            done = int(yaml.safe_load((run / "config.yaml").read_text())["total_env_steps"])
            (out / "finetune_budget").write_text(f"{done + a.steps}\n")
        total = int((out / "finetune_budget").read_text())
        sets = [f"total_env_steps={total}", *VARIANTS[a.variant]]
        argv = ["--resume", str(out)] + [x for s in sets for x in ("--set", s)]
        print("[finetune] ivrl_train", " ".join(argv), flush=True)
        rc = ivrl_train(argv)
        if rc not in (0, 2):  # 2: a one-line refusal, e.g. the budget already trained
            sys.exit(rc)


if __name__ == "__main__":
    main()
