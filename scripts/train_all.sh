#!/usr/bin/env bash
# The training campaign behind docs/results/ (2 runs at a time on the shared 2-core machine).
# Usage: scripts/train_all.sh [STEPS_MAIN] [STEPS_OTHER] [STEPS_FINAL]
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH=.
PY=${PY:-/tmp/venv/bin/python}
MAIN=${1:-300000}
FINAL=${3:-500000}
OTHER=${2:-200000}
COMMON=(--parallel 2 --set eval_every=10000 --set tensorboard=false)
# 1. the comparison on homogeneous_long_range: IVDAC-mix, IVDAC-sum, VDAC-mix x 3 seeds
$PY scripts/train_compare.py --scenario homogeneous_long_range --algos ivdac_mix ivdac_sum vdac_mix \
    --seeds 0 1 2 --steps "$MAIN" "${COMMON[@]}"
# 2. the other scenarios, one seed each (as far as time allows)
$PY scripts/train_compare.py --scenario heterogeneous_melee --algos ivdac_mix vdac_mix ivdac_sum \
    --seeds 0 --steps "$OTHER" "${COMMON[@]}"
$PY scripts/train_compare.py --scenario close_quarters_swarm --algos ivdac_mix vdac_mix \
    --seeds 0 --steps "$OTHER" "${COMMON[@]}"
$PY scripts/train_compare.py --scenario cooperative_mission --algos ivdac_mix vdac_mix \
    --seeds 0 --steps "$OTHER" "${COMMON[@]}"
# 3. fixed-character IVRL baselines on homogeneous_long_range
$PY scripts/train_compare.py --scenario homogeneous_long_range --algos ivrl_coward ivrl_neutral ivrl_reckless \
    --seeds 0 --steps "$OTHER" --tag characters --results-name homogeneous_long_range_characters "${COMMON[@]}"
# 4. extend the homogeneous_long_range comparison to the full 500k budget (resumes the runs)
$PY scripts/train_compare.py --scenario homogeneous_long_range --algos ivdac_mix ivdac_sum vdac_mix \
    --seeds 0 1 2 --steps "$FINAL" "${COMMON[@]}"
