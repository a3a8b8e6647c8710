#!/usr/bin/env bash
# The main job on a fresh machine: sets up what it needs (fonts, the ROS 2 wheels and cfcs_msgs
# in .venv, a release build of the nodes), then trains one CCS robot over ROS 2 until the
# terminal criterion has held and the primary measure's 1000 episodes are trained (or the
# interval cap) and writes results and figures to results/ros.
# Extra arguments go to sim_py/cfcs_launch.py (e.g. --seed 3 --arm fcs --out DIR).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
./tests/bootstrap.sh
PY="$(./sim_py/setup.sh)"
cargo build --release --locked -p cfcs-ros -p cfcs-cli
exec "$PY" sim_py/cfcs_launch.py "$@"
