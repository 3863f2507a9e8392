#!/usr/bin/env bash
# Set up ivrl_ros from nothing: a virtual environment with the pinned dependencies, then a
# colcon-style ament_python install into ./install, then ./install/setup.bash to source.
# Idempotent and quick when already done. Usage: bash scripts/setup.sh
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv"
prefix="$repo/install"
python_bin="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating virtual environment $venv"
  "$python_bin" -m venv "$venv"
fi
stamp="$venv/.requirements.sha256"
want="$(sha256sum "$repo/requirements.txt" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[setup] installing pinned dependencies (requirements.txt)"
  log="$venv/pip-install.log"
  if ! "$venv/bin/python" -m pip install --disable-pip-version-check -r "$repo/requirements.txt" >"$log" 2>&1; then
    grep -v "is ignored: it is neither" "$log" | tail -40 >&2
    echo "[setup] dependency install failed (full log: $log)" >&2
    exit 1
  fi
  echo "$want" > "$stamp"
fi

# The colcon way for ament_python: setup.py install with --prefix, so setup.cfg's
# install_scripts puts the executables in <prefix>/lib/ivrl_ros/ (where `ros2 run` looks) and
# data_files lay down the ament index marker and share/ivrl_ros/package.xml.
echo "[setup] installing ivrl_ros into $prefix"
rm -rf "$repo/build" "$prefix"
mkdir -p "$prefix"
(cd "$repo" && "$venv/bin/python" setup.py --quiet install --prefix "$prefix" \
    --single-version-externally-managed --record "$prefix/.install_record.txt" >/dev/null 2>&1) || {
  echo "[setup] package install failed; rerunning verbosely" >&2
  (cd "$repo" && "$venv/bin/python" setup.py install --prefix "$prefix" \
      --single-version-externally-managed --record "$prefix/.install_record.txt")
  exit 1
}
rm -rf "$repo/build" "$repo"/*.egg-info

site="$("$venv/bin/python" -c 'import sys; print(f"lib/python{sys.version_info[0]}.{sys.version_info[1]}/site-packages")')"
cat > "$prefix/setup.bash" <<ENV
# Source me (like colcon's install/setup.bash): . install/setup.bash
export VIRTUAL_ENV="$venv"
export AMENT_PREFIX_PATH="$prefix:$venv\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}"
export PYTHONPATH="$prefix/$site\${PYTHONPATH:+:\$PYTHONPATH}"
export PATH="$prefix/lib/ivrl_ros:$venv/bin\${PATH:+:\$PATH}"
export IVRL_ROS_SHARE="$prefix/share/ivrl_ros"
ENV
echo "[setup] done. Use it with:  . $prefix/setup.bash"
