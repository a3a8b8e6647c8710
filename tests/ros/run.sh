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
inner="ip link set lo up multicast on 2>/dev/null || ip link set lo up; ip route add 224.0.0.0/4 dev lo 2>/dev/null || true; exec \"$PY\" -m unittest -v $*"
if command -v ip >/dev/null && unshare -rn true 2>/dev/null; then
  echo "ros tests: private network namespace" >&2
  exec unshare -rn bash -c "$inner"
fi
echo "ros tests: no network namespace here; localhost-only discovery" >&2
exec "$PY" -m unittest -v "$@"
