#!/usr/bin/env bash
# The whole test suite: formatting, lints (clippy's and rustdoc's), every test of the
# workspace, then the ROS 2 integration tests (nodes as processes, checked from rclpy in a
# private network namespace), then the container test (tests/docker.sh: the image built with
# podman, the graph as three containers of one pod, about 8 minutes here).
# Bootstraps what it needs on a fresh machine: Debian fonts and iproute2, the pinned ROS 2
# wheels and cfcs_msgs in .venv (sim_py/setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
./tests/bootstrap.sh
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
cargo test --workspace --locked
# The in-process command links no DDS (docs/ARCHITECTURE.md, crates/cfcs-wire).
if cargo tree --locked -p cfcs-cli -e normal --prefix none | grep -E '^(ros2-client|rustdds|tokio) '; then
  echo "run-all: cfcs-cli depends on DDS" >&2
  exit 1
fi
PY="$(./sim_py/setup.sh)"
cargo build --locked -p cfcs-ros -p cfcs-cli --bins --examples
CFCS_PY="$PY" ./tests/ros/run.sh
./tests/docker.sh
