#!/usr/bin/env bash
# Set everything up (scripts/setup.sh) and run the whole test suite against the install.
# Extra arguments go to pytest, e.g.  bash scripts/test.sh -m "not slow"  or  -k arena
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$repo/scripts/setup.sh"
# shellcheck disable=SC1091
. "$repo/install/setup.bash"
cd "$repo"
exec python -m pytest -p no:cacheprovider -ra "$@"
