#!/usr/bin/env bash
# Sets up the Python side of the ROS 2 graph on a fresh machine, idempotently: a venv at
# .venv with the pinned ROS 2 Jazzy wheels (rclpy on rmw_fastrtps_cpp, common interfaces, the
# rosidl generators) and the cfcs_msgs interface package built from msgs/ and installed into it.
# Prints the venv's python path on success.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
VENV="${CFCS_VENV:-$ROOT/.venv}"
PY="${CFCS_PYTHON:-python3.11}"
REQ="$ROOT/sim_py/requirements.txt"
log() { echo "ros-setup: $*" >&2; }
stamp="$VENV/.cfcs-setup-$(cat "$REQ" "$ROOT"/msgs/cfcs_msgs/{CMakeLists.txt,package.xml} "$ROOT"/msgs/cfcs_msgs/*/* | sha256sum | cut -c1-16)"
if [ -f "$stamp" ]; then echo "$VENV/bin/python"; exit 0; fi
command -v "$PY" >/dev/null || { log "$PY is required (the ROS 2 Jazzy wheels are cp311)"; exit 1; }
if [ ! -x "$VENV/bin/python" ]; then
  log "creating $VENV"
  "$PY" -m venv "$VENV"
fi
log "installing pinned wheels from sim_py/requirements.txt"
"$VENV/bin/pip" install -q --disable-pip-version-check -r "$REQ" >&2
log "building cfcs_msgs"
BUILD="$(mktemp -d)"
trap 'rm -rf "$BUILD"' EXIT
PYINC="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
NPINC="$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')"
export CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH"
"$VENV/bin/cmake" -S "$ROOT/msgs/cfcs_msgs" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_INSTALL_PREFIX="$VENV" -DPython3_EXECUTABLE="$VENV/bin/python" \
  -DCMAKE_PROJECT_INCLUDE="$ROOT/sim_py/cmake/fix_wheel_includes.cmake" \
  -DCFCS_PYTHON_INCLUDE="$PYINC" -DCFCS_NUMPY_INCLUDE="$NPINC" -DBUILD_TESTING=OFF >"$BUILD/configure.log" 2>&1 \
  || { tail -40 "$BUILD/configure.log" >&2; log "cmake configure failed"; exit 1; }
"$VENV/bin/cmake" --build "$BUILD" -j2 >"$BUILD/build.log" 2>&1 || { tail -40 "$BUILD/build.log" >&2; log "build failed"; exit 1; }
"$VENV/bin/cmake" --install "$BUILD" >"$BUILD/install.log" 2>&1 || { tail -20 "$BUILD/install.log" >&2; log "install failed"; exit 1; }
"$VENV/bin/python" -c 'import rclpy, cfcs_msgs.msg, cfcs_msgs.srv, sensor_msgs.msg' \
  || { log "cfcs_msgs is not importable after the build"; exit 1; }
rm -f "$VENV"/.cfcs-setup-*
touch "$stamp"
log "ready"
echo "$VENV/bin/python"
