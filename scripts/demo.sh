#!/usr/bin/env bash
# Set everything up (scripts/setup.sh) and run the main job on its built-in default.
# Extra arguments go to the main job.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$repo/scripts/setup.sh"
# shellcheck disable=SC1091
. "$repo/install/setup.bash"
cd "$repo"
exec ivrl_arena_demo --out runs/arena_demo "$@"
