#!/usr/bin/env bash
# The training campaign behind the current docs/results/ tables (the stable-needs study of issue 8),
# 2 runs at a time on a 2-core machine. Resumable: finished runs are skipped, unfinished ones resume,
# and every table is rewritten after each finished run. The campaign behind the older tables (before
# the needs study: paper needs objective, dead robots not masked) is this file's git history.
# Usage: scripts/train_all.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH=.
PY=${PY:-.venv/bin/python}
COMMON=(--parallel 2 --reeval 200 --set eval_every=10000 --set tensorboard=false)
# 1. the needs objective on heterogeneous_melee, tuning seeds 0-4 (the ablation table)
$PY scripts/train_compare.py --scenario heterogeneous_melee --algos ivdac_mix_mirror_ext ivdac_mix_meta_ext \
    vdac_mix ivdac_mix_paper ivrl_neutral_ext --seeds 0 1 2 3 4 --steps 500000 --tag needs \
    --results-name heterogeneous_melee_needs "${COMMON[@]}"
# 2. confirmation seeds 5-9
$PY scripts/train_compare.py --scenario heterogeneous_melee --algos ivdac_mix_mirror_ext vdac_mix \
    --seeds 5 6 7 8 9 --steps 500000 --tag needs_confirm --results-name heterogeneous_melee_needs_confirm "${COMMON[@]}"
# 3. the scenarios it was not tuned on
$PY scripts/train_compare.py --scenario close_quarters_swarm --algos ivdac_mix_mirror_ext vdac_mix \
    --seeds 0 1 2 --steps 300000 --tag needs_xscen --results-name close_quarters_swarm_needs "${COMMON[@]}"
$PY scripts/train_compare.py --scenario cooperative_mission --algos ivdac_mix_mirror_ext vdac_mix \
    ivdac_mix_meta_ext ivrl_neutral_ext --seeds 0 1 2 --steps 300000 --tag needs_xscen \
    --results-name cooperative_mission_needs "${COMMON[@]}"
$PY scripts/train_compare.py --scenario homogeneous_long_range --algos ivdac_mix_mirror_ext \
    --seeds 0 1 2 --steps 500000 --tag needs_xscen --results-name homogeneous_long_range_needs "${COMMON[@]}"
# 4. the character priors on the default
$PY scripts/train_compare.py --scenario heterogeneous_melee --algos ivdac_mix_coward ivdac_mix_reckless \
    --seeds 0 1 --steps 500000 --tag needs_characters --results-name heterogeneous_melee_characters "${COMMON[@]}"
