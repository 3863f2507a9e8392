#!/usr/bin/env bash
# Set everything up (scripts/setup.sh) and run the main job on its built-in default
# (ivrl_ros.nodes.team_demo), in two phases with fixed budgets, so a slower machine takes longer
# but learns the same:
#   1. the fast trainer in-process (ivrl_train, config/train_fast.yaml: ivdac_mix_fast, lr 1e-3)
#      on procedural_melee for 600k env steps; prints its greedy win rate on fresh episodes;
#   2. `team` (arena_node + one agent_node per robot + central_trainer on loopback) warm-started
#      from that checkpoint, learning on over the ROS graph for 150 episodes (an update every 8,
#      V-trace for episodes acted by older policies); the result is its win rate over the last
#      100 episodes.
# It prints what each phase did and writes runs/team_demo/{fast,ros,summary.json}. Extra arguments
# go to team_demo, and those it does not know to `team` (e.g. --ros-episodes 300, --backend onnx,
# --record). Measured: studies/demo/README.md, "The two phases".
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$repo/scripts/setup.sh"
# shellcheck disable=SC1091
. "$repo/install/setup.bash"
cd "$repo"
exec python -m ivrl_ros.nodes.team_demo "$@"
