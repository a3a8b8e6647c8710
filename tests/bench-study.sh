#!/usr/bin/env bash
# Runs the default study (`cfcs compare`, 30 paired seeds) into a temporary directory and
# prints its wall time and episodes per second, as measured by the study itself.
set -euo pipefail
cd "$(dirname "$0")/.."
./tests/bootstrap.sh
cargo build --release --locked -p cfcs-cli
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
./target/release/cfcs compare --out "$out" "$@" > /dev/null
python3 - "$out/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
steps = sum(r["steps"] for a in ("fcs", "ccs") for r in s["arms"][a]["runs"])
eps = sum(r["episodes"] for a in ("fcs", "ccs") for r in s["arms"][a]["runs"])
print(f"default study: {len(s['seeds'])} paired seeds, {eps} episodes, {steps} steps")
print(f"wall time {s['wall_seconds']:.1f} s on {s['threads']} threads: {s['episodes_per_second']:.0f} episodes/s, {steps / s['wall_seconds']:.0f} steps/s")
PY
