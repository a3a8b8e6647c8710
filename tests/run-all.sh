#!/usr/bin/env bash
# The whole test suite: formatting, lints, and every test of the workspace.
# Bootstraps what it needs (Debian fonts for the figures) on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."
./tests/bootstrap.sh
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
