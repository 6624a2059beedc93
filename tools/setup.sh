#!/usr/bin/env bash
# Build the project's environment in .venv/ at the repository root, from nothing:
#   1. a Python 3.11 virtual environment,
#   2. ROS 2 Jazzy and the Python dependencies from the package index, every version pinned,
#   3. the rosidl interface package trms_interfaces, built with CMake and installed into .venv,
#   4. the ament_python packages in editable mode.
# Idempotent: each step records a hash of its inputs and is skipped when they did not change.
# On failure it names the step and the log file that holds the details.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
LOGS="$VENV/setup-logs"
PY_PACKAGES=(trms_sim trms_control trms_identification trms_bringup)

fail() {
  echo "setup: FAILED at step '$1'. Details: $2" >&2
  [ -f "$2" ] && tail -n 25 "$2" >&2
  exit 1
}

hash_of() {  # hash_of FILE... -> one hash of the files' contents and names
  (cd "$ROOT" && find "$@" -type f ! -name '*.pyc' ! -path '*/__pycache__/*' ! -path '*.egg-info*' -print0 \
    | sort -z | xargs -0 sha256sum) | sha256sum | cut -d' ' -f1
}

done_already() { [ -f "$VENV/.stamp-$1" ] && [ "$(cat "$VENV/.stamp-$1")" = "$2" ]; }
mark_done() { echo "$2" > "$VENV/.stamp-$1"; }

run_step() {  # run_step NAME HASH COMMAND...
  local name="$1" h="$2"; shift 2
  if done_already "$name" "$h"; then return 0; fi
  echo "setup: $name ..."
  local log="$LOGS/$name.log"
  if ! "$@" >"$log" 2>&1; then fail "$name" "$log"; fi
  mark_done "$name" "$h"
}

# --- 1. virtual environment ---------------------------------------------------------------------
PYTHON="${PYTHON:-}"
if [ -z "$PYTHON" ]; then
  for cand in python3.11 python3; do
    if command -v "$cand" >/dev/null 2>&1 && "$cand" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      PYTHON="$(command -v "$cand")"; break
    fi
  done
fi
if [ ! -x "$VENV/bin/python" ]; then
  [ -n "$PYTHON" ] || { echo "setup: FAILED at step 'venv': no Python 3.11 found (set PYTHON=/path/to/python3.11)" >&2; exit 1; }
  echo "setup: venv (creating $VENV with $PYTHON) ..."
  "$PYTHON" -m venv "$VENV" || { echo "setup: FAILED at step 'venv': $PYTHON -m venv $VENV" >&2; exit 1; }
fi
mkdir -p "$LOGS"
VPY="$VENV/bin/python"
"$VPY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
  || { echo "setup: FAILED at step 'venv': $VENV is not Python 3.11; remove it and run again" >&2; exit 1; }

# --- 2. pinned dependencies -----------------------------------------------------------------------
# uv (pinned, into .venv) installs the same pinned set as pip from its cache in seconds (pip took about a minute of
# a fresh clone's set-up here); pip installs it where uv cannot be had or fails.
REQS=(-r "$ROOT/requirements/ros-jazzy.txt" -r "$ROOT/requirements/python.txt" -c "$ROOT/requirements/constraints.txt")
pip_install() {
  if "$VPY" -m pip install --disable-pip-version-check --no-input -r "$ROOT/requirements/installer.txt" \
      && "$VENV/bin/uv" pip install --python "$VPY" --index-strategy unsafe-best-match "${REQS[@]}"; then
    return 0
  fi
  echo "uv could not install the set: pip installs it"
  "$VPY" -m pip install --disable-pip-version-check --no-input "${REQS[@]}"
}
run_step dependencies "$(hash_of requirements)" pip_install

# --- 3. trms_interfaces (rosidl, CMake) -----------------------------------------------------------
# The index's ROS wheels export CMake targets that name the include folders of the machine that
# built them; point them at this environment's Python and NumPy headers (idempotent rewrite).
patch_exports() {
  local py_inc np_inc
  py_inc="$("$VPY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  np_inc="$("$VPY" -c 'import numpy; print(numpy.get_include())')"
  grep -l '/opt/python/cp311-cp311' "$VENV"/share/*/cmake/*.cmake 2>/dev/null | while read -r f; do
    sed -i -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" \
           -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" "$f"
  done
  ! grep -q '/opt/python/cp311-cp311' "$VENV"/share/*/cmake/*.cmake
}
run_step patch-cmake-exports "$(cat "$VENV/.stamp-dependencies")" patch_exports

build_interfaces() {
  local build="$VENV/build/trms_interfaces"
  rm -rf "$build" && mkdir -p "$build"
  export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
  export PATH="$VENV/bin:$PATH"
  cmake -S "$ROOT/trms_interfaces" -B "$build" \
    -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
    -DPython3_EXECUTABLE="$VPY" -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release
  cmake --build "$build" -j "$(nproc)"
  cmake --install "$build"
  cd / && "$VPY" -c 'from trms_interfaces.msg import RotorVoltage, PlantState, AxisSetpoint, ControllerStatus, LinkStatus; from trms_interfaces.srv import ResetSim'
}
run_step trms_interfaces "$(hash_of trms_interfaces requirements)" build_interfaces

# --- 3b. bytecode of the environment --------------------------------------------------------------------
# uv installs no .pyc files, and where PYTHONDONTWRITEBYTECODE is set (it is on these machines) Python writes none
# either: every process then compiled about a thousand modules from source, 1.6 s of CPU before a node or a test's
# subprocess did anything (3.0 s against 1.4 s to import rclpy, the messages, numpy, scipy and the packages here).
# Compiled once here; a file's .pyc is read whatever that variable says.
compile_environment() {
  "$VPY" -m compileall -q -j 0 "$("$VPY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
}
run_step bytecode "$(cat "$VENV/.stamp-dependencies" "$VENV/.stamp-trms_interfaces" | sha256sum | cut -d' ' -f1)" compile_environment

# --- 4. ament_python packages, editable -------------------------------------------------------------
# The node executables go where `ros2 run PACKAGE EXECUTABLE` and launch files look for them (<prefix>/lib/PACKAGE/,
# as colcon installs them), not onto the user's PATH; the user's commands (`trms` and its old aliases) stay in bin/.
NODE_EXECUTABLES=(trms_sim:simulator trms_sim:bridge trms_control:controller trms_control:setpoint_generator
                  trms_identification:recorder trms_identification:player trms_bringup:live_view trms_bringup:open_loop_experiment)
install_python_packages() {
  local args=()
  for p in "${PY_PACKAGES[@]}"; do args+=(-e "$ROOT/$p"); done
  "$VPY" -m pip install --disable-pip-version-check --no-input --no-deps --no-build-isolation \
    --config-settings editable_mode=compat "${args[@]}"
  local entry pkg exe
  for entry in "${NODE_EXECUTABLES[@]}"; do
    pkg="${entry%%:*}"; exe="${entry#*:}"
    mkdir -p "$VENV/lib/$pkg"
    if [ -f "$VENV/bin/$exe" ]; then mv -f "$VENV/bin/$exe" "$VENV/lib/$pkg/$exe"; fi
    [ -x "$VENV/lib/$pkg/$exe" ] || { echo "node executable $pkg/$exe missing after the install" >&2; return 1; }
  done
}
pkg_files=()
for p in "${PY_PACKAGES[@]}"; do pkg_files+=("$p/setup.py" "$p/setup.cfg" "$p/package.xml"); done
run_step python-packages "$(hash_of "${pkg_files[@]}" tools/setup.sh)" install_python_packages

# --- 5. Foxglove's own client library, for the live view's test (npm; skipped where node is not installed) ----------
install_foxglove_client() {
  npm ci --no-audit --no-fund --prefix "$ROOT/tests/foxglove_client"
}
if command -v npm >/dev/null 2>&1 && command -v node >/dev/null 2>&1; then
  run_step foxglove-client "$(hash_of tests/foxglove_client/package.json tests/foxglove_client/package-lock.json)" install_foxglove_client
fi

# --- 6. smoke check (fast, always) ------------------------------------------------------------------
if ! (cd / && "$VPY" -c 'import rclpy, trms_interfaces.msg, trms_sim, trms_control, trms_identification, trms_bringup') \
    >"$LOGS/smoke.log" 2>&1; then
  fail smoke-check "$LOGS/smoke.log"
fi
