#!/usr/bin/env bash
# Build the catkin workspace at the repository root into build/ and devel/
# (cmake + make, what catkin_make does), with the project's venv python.
# Re-runs only run make, which is quick when nothing changed.
# Afterwards:  source devel/setup.bash
set -eo pipefail   # no -u: catkin's setup files read unset variables

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHON="${PYTHON:-$REPO/.venv/bin/python}"
BUILD="$REPO/build"
DEVEL="$REPO/devel"

for tool in cmake make g++ catkin_find_pkg; do
  if ! command -v "$tool" >/dev/null 2>&1; then
    echo "build_catkin: error: '$tool' not found; run scripts/setup_ros.sh" >&2
    exit 1
  fi
done
if [[ ! -x "$PYTHON" ]]; then
  echo "build_catkin: error: $PYTHON not found; create it with" >&2
  echo "  /usr/bin/python3 -m venv --system-site-packages $REPO/.venv" >&2
  exit 1
fi

# Only the Python message code is used: skip the C++/Lisp/JS/EusLisp generators.
export ROS_LANG_DISABLE="${ROS_LANG_DISABLE:-gencpp:geneus:genlisp:gennodejs}"

mkdir -p "$BUILD"
# Configure once (or again when the cache was made for another python).
if ! grep -q "^PYTHON_EXECUTABLE:FILEPATH=$PYTHON\$" "$BUILD/CMakeCache.txt" 2>/dev/null; then
  echo "build_catkin: configuring $BUILD (python: $PYTHON)"
  cmake -S "$REPO" -B "$BUILD" \
    -DCATKIN_DEVEL_PREFIX="$DEVEL" \
    -DCMAKE_INSTALL_PREFIX="$REPO/install" \
    -DPYTHON_EXECUTABLE="$PYTHON" \
    -DCATKIN_ENABLE_TESTING=OFF \
    -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
echo "build_catkin: make"
make -C "$BUILD" -j"$(nproc 2>/dev/null || echo 2)" --no-print-directory

# Check the result the way the nodes use it.
# shellcheck disable=SC1091
source "$DEVEL/setup.bash"
"$PYTHON" -c "import flykites_msgs.msg, flykites_msgs.srv" \
  || { echo "build_catkin: error: flykites_msgs does not import" >&2; exit 1; }
echo "build_catkin: ok; now: source $DEVEL/setup.bash"
