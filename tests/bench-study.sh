#!/usr/bin/env bash
# Runs the default study (`cfcs compare`, the registered 150 pairs; extra arguments go to it,
# e.g. --seeds 101..130) into a temporary directory and
# prints its wall time and episodes per second, as measured by the study itself, and the CPU
# time it used: 2 x wall - CPU is the core-seconds a thread sat idle (the runs' scheduling),
# CPU / steps the work per step (this machine's speed drifts 10-40 % between runs).
set -euo pipefail
cd "$(dirname "$0")/.."
./tests/bootstrap.sh
cargo build --release --locked -p cfcs-cli
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
python3 - "$out" "$@" <<'PY'
import json, resource, subprocess, sys
out = sys.argv[1]
subprocess.run(["./target/release/cfcs", "compare", "--out", out] + sys.argv[2:], check=True,
               stdout=subprocess.DEVNULL)
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
cpu = ru.ru_utime + ru.ru_stime
s = json.load(open(f"{out}/summary.json"))
steps = sum(r["steps"] for a in ("fcs", "ccs") for r in s["arms"][a]["runs"])
eps = sum(r["episodes"] for a in ("fcs", "ccs") for r in s["arms"][a]["runs"])
w, t = s["wall_seconds"], s["threads"]
print(f"default study: {len(s['seeds'])} paired seeds, {eps} episodes, {steps} steps")
print(f"wall time {w:.1f} s on {t} threads: {s['episodes_per_second']:.0f} episodes/s, {steps / w:.0f} steps/s")
print(f"CPU time {cpu:.1f} s ({steps / cpu:.0f} steps per CPU-second); idle {max(t * w - cpu, 0):.1f} core-seconds")
PY
