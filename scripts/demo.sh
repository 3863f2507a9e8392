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
exec team --duration 180 --run-dir runs/team_demo "$@"
