#!/usr/bin/env bash
# Set everything up (scripts/setup.sh) and run the whole test suite against the install.
# Extra arguments go to pytest, e.g.  bash scripts/test.sh -m "not slow"  or  -k arena
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$repo/scripts/setup.sh"
# the optional extras that tests of the examples exercise (TorchRL): installed here, not by setup
venv="$repo/.venv"
stamp="$venv/.examples-requirements.sha256"
want="$(sha256sum "$repo/examples/requirements.txt" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[test] installing the examples' extras (examples/requirements.txt)"
  "$venv/bin/python" -m pip install --disable-pip-version-check -q -r "$repo/examples/requirements.txt" \
      >"$venv/pip-examples.log" 2>&1 || { tail -20 "$venv/pip-examples.log" >&2; exit 1; }
  echo "$want" > "$stamp"
fi
# shellcheck disable=SC1091
. "$repo/install/setup.bash"
cd "$repo"
exec python -m pytest -p no:cacheprovider -ra --durations=15 "$@"
