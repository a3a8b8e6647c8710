#!/usr/bin/env bash
# Runs the ROS 2 integration tests (tests/ros/test_*.py) with the venv's rclpy against the
# debug build of the nodes, in a private network namespace when one can be made (no multicast
# leaves it, parallel runs never meet); otherwise localhost-only discovery on distinct domains.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
PY="${CFCS_PY:-$ROOT/.venv/bin/python}"
export CFCS_BIN_DIR="${CFCS_BIN_DIR:-$ROOT/target/debug}"
cd "$ROOT/tests/ros"
[ $# -gt 0 ] || set -- $(ls test_*.py | sed 's/\.py$//')
# The tests' files (node logs, checkpoints, runs) go into one directory of this run, removed
# when every test passed (unless CFCS_KEEP_TMP is set) and kept, with its path printed, when
# one failed.
work="$(mktemp -d "${TMPDIR:-/tmp}/cfcs-ros-tests-XXXXXX")"
export TMPDIR="$work"
inner="ip link set lo up multicast on 2>/dev/null || ip link set lo up; ip route add 224.0.0.0/4 dev lo 2>/dev/null || true; exec \"$PY\" -m unittest -v $*"
status=0
if command -v ip >/dev/null && unshare -rn true 2>/dev/null; then
  echo "ros tests: private network namespace" >&2
  unshare -rn bash -c "$inner" || status=$?
else
  echo "ros tests: no network namespace here; localhost-only discovery" >&2
  "$PY" -m unittest -v "$@" || status=$?
fi
if [ "$status" -eq 0 ] && [ -z "${CFCS_KEEP_TMP:-}" ]; then
  rm -rf "$work"
else
  echo "ros tests: their files (node logs, checkpoints, runs) are kept in $work" >&2
fi
exit "$status"
