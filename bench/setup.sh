#!/usr/bin/env bash
# Bench-only extras (bench/requirements.txt: VMAS) into the project's venv, after scripts/setup.sh.
# Usage: bash bench/setup.sh
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[ -x "$repo/.venv/bin/python" ] || bash "$repo/scripts/setup.sh"
"$repo/.venv/bin/python" -m pip install --disable-pip-version-check -q -r "$repo/bench/requirements.txt"
echo "[bench setup] vmas $("$repo/.venv/bin/python" -c 'import vmas; print(vmas.__version__)')"
