#!/usr/bin/env bash
# Set up the hierplan workspace: .venv (Python 3.11) with the pinned requirements, the wheels'
# CMake path repair, the core library, and `colcon build` of the five ROS packages.
# Idempotent: every step is skipped when its inputs have not changed since it last succeeded.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
STAMPS="$VENV/.hierplan-stamps"
PY_WANT="${HIERPLAN_PYTHON:-python3.11}"
# One setup at a time on this checkout (parallel `make` runs would clash in build/).
exec 9>"${TMPDIR:-/tmp}/hierplan-setup-$(echo "$ROOT" | sha256sum | cut -c1-12).lock"
flock 9

PACKAGES=(hierplan_msgs hierplan_global hierplan_mid hierplan_vision hierplan_terk_bridge)

step() { printf '\033[1m[setup]\033[0m %s\n' "$*"; }
fail() { printf '\033[1;31m[setup] FAILED: %s\033[0m\n' "$*" >&2; exit 1; }
trap 'fail "step \"${CURRENT:-?}\" (line $LINENO) exited with status $?"' ERR

hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -d' ' -f1; }
stamp_ok() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

CURRENT="python"
if [ ! -x "$VENV/bin/python" ]; then
  command -v "$PY_WANT" >/dev/null || fail "$PY_WANT not found: hierplan needs CPython 3.11 (the ros-jazzy wheels are cp311)"
  step "creating $VENV with $($PY_WANT --version)"
  "$PY_WANT" -m venv "$VENV"
fi
"$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
  || fail ".venv is not Python 3.11; remove .venv and rerun"
touch "$VENV/COLCON_IGNORE"

CURRENT="requirements"
REQ_HASH="$(hash_of requirements.lock pyproject.toml)"
if ! stamp_ok requirements "$REQ_HASH"; then
  step "installing pinned requirements (requirements.lock); zeroc-ice builds from source once (~6 min), pip caches it"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements.lock
  stamp_set requirements "$REQ_HASH"
else
  step "requirements up to date"
fi

CURRENT="core-library"
# The core library is used in place from src/ (like an editable install, without a build step).
SITE="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
echo "$ROOT/src" > "$SITE/hierplan-src.pth"
# Runs after hierplan-src.pth and before ros_wheels_bootstrapper.pth (alphabetical order):
# every venv Python gets the workspace environment (see src/hierplan/runtime/env.py).
echo "import hierplan.runtime.env as _e; _e.apply_workspace_env()" > "$SITE/hierplan-workspace.pth"

# The C kernels loaded with ctypes (the pure-Python versions are the fallback). Each library is
# rebuilt only when its C source is newer; ISO C99 keeps floating-point contraction off so the
# results match the Python versions bit for bit; written to a temporary name and moved into
# place, so a running test never loads a half-written file.
compile_kernel() {  # what, C source, shared library
  CURRENT="$1"
  if [ ! -f "$3" ] || [ "$2" -nt "$3" ]; then
    step "compiling $3"
    command -v cc >/dev/null || fail "no C compiler (cc) for $2"
    cc -std=c99 -O2 -Wall -shared -fPIC -o "$3.tmp.$$" "$2" -lm || fail "cc $2"
    mv -f "$3.tmp.$$" "$3"
  else
    step "$1 kernels up to date"
  fi
}
# hierplan.grid: A*, LPA*, D* Lite.
compile_kernel "grid-native" src/hierplan/grid/_native/gridsearch.c \
  src/hierplan/grid/_native/libgridsearch.so
# hierplan.planning: inflated feasible sets, funnel search, C-space helpers.
compile_kernel "planning-native" src/hierplan/planning/_native/planning.c \
  src/hierplan/planning/_native/libplanning.so

CURRENT="vision-native"
# hierplan.vision's kernels build themselves on first use (hierplan/vision/native.py, the one
# place that knows their flags); building them here means no node or test compiles at start-up,
# and a broken compiler fails set-up loudly instead of silently falling back to Python.
step "vision kernels"
"$VENV/bin/python" -c 'import sys; from hierplan.vision import native; sys.exit(native.load() is None)' \
  || fail "hierplan.vision native kernels did not build or load (cc -O3 -shared over src/hierplan/vision/_native/*.c)"

CURRENT="cmake-paths"
PYINC="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
NPINC="$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')"
if grep -rlq --include='*.cmake' '/opt/python/cp311-cp311' "$VENV/share" 2>/dev/null; then
  step "repairing stale include paths in the wheels' CMake files"
  grep -rl --include='*.cmake' '/opt/python/cp311-cp311' "$VENV/share" | while read -r f; do
    sed -i -E \
      -e "s#/opt/python/cp311-cp311/lib/python3\.11/site-packages/numpy/(_core|core)/include#${NPINC}#g" \
      -e "s#/opt/python/cp311-cp311/include/python3\.11#${PYINC}#g" "$f"
  done
  if grep -rlq --include='*.cmake' '/opt/python/cp311-cp311' "$VENV/share"; then
    fail "unrepaired paths remain: $(grep -rho --include='*.cmake' '/opt/python/cp311-cp311[^;\" ]*' "$VENV/share" | sort -u | head -3 | tr '\n' ' ')"
  fi
else
  step "CMake include paths already repaired"
fi

CURRENT="colcon build"
SRC_HASH="$( (find "${PACKAGES[@]}" colcon.meta -type f -not -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum; echo "$VENV") | sha256sum | cut -d' ' -f1)"
if stamp_ok colcon "$SRC_HASH" && [ -d install/hierplan_msgs ]; then
  step "workspace build up to date"
else
  step "colcon build (${PACKAGES[*]})"
  export PATH="$VENV/bin:$PATH"
  export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export PYTHONWARNINGS="ignore"
  "$VENV/bin/colcon" --log-base log build \
    --base-paths "${PACKAGES[@]}" --symlink-install \
    --metas colcon.meta \
    --event-handlers console_cohesion- summary+ status- \
    --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DPYTHON_EXECUTABLE="$VENV/bin/python" \
    || fail "colcon build (see log/latest_build)"
  stamp_set colcon "$SRC_HASH"
fi
for p in "${PACKAGES[@]}"; do
  [ -f "install/$p/share/ament_index/resource_index/packages/$p" ] || fail "ament index entry of $p missing after build"
done
step "ready: ./hierplan --help"
