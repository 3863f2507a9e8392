#!/usr/bin/env bash
# Set everything up (scripts/setup.sh) and run the main job on its built-in default:
# `team` brings up arena_node + one agent_node per robot + central_trainer on loopback and trains
# IVDAC-mix over the ROS graph on heterogeneous_melee for 3 minutes, printing progress and writing
# a learning curve and a rendered episode under runs/team_demo/. Extra arguments go to `team`
# (e.g. --duration 600, --init-checkpoint runs/<fast run>/checkpoint.pt).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$repo/scripts/setup.sh"
# shellcheck disable=SC1091
. "$repo/install/setup.bash"
cd "$repo"
# The 3-minute budget is ~40k env steps, so the demo trains the fast setting's network
# (ivdac_mix_fast: feed-forward trunks over the last 3 observations; the needs objective and
# everything else as in config/algorithms/ivdac_mix.yaml), with a larger step size (lr 1e-3) and an
# update every 4 episodes; episodes acted by policies up to 4 versions old are used with V-trace
# (the trainer's default max_policy_lag; with lag 0, 38% were dropped). Measured:
# studies/demo/README.md, "The main job (3 minutes over ROS)".
exec team --duration 180 --run-dir runs/team_demo --algorithm ivdac_mix_fast \
    --algo-overrides "lr=0.001" --batch-episodes 4 "$@"
