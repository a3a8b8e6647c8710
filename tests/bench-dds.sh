#!/usr/bin/env bash
# Lock-step speed over DDS against in-process training and a bare ros2-client ping-pong, all
# measured in the same run (release builds, one private network namespace if possible).
# Prints steps per second of each and their ratios.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
PY="$(./sim_py/setup.sh)"
cargo build -q --release --locked -p cfcs-ros -p cfcs-cli --bins --examples
T="$(mktemp -d)"
cat > "$T/bench.toml" <<'TOML'
interval_episodes = 50
max_intervals = 4
TOML
B="$ROOT/target/release"
body() {
  export ROS_DOMAIN_ID=77 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  "$B/examples/pingpong" pong >/dev/null 2>&1 & P=$!
  "$B/examples/pingpong" ping 5000 | tee "$T/ping.txt"
  wait $P || true
  "$B/cfcs" train --config "$T/bench.toml" --seed 1 --out "$T/inproc" 2>/dev/null | tail -1 | tee "$T/inproc.txt"
  "$PY" sim_py/launch.py --config "$T/bench.toml" --seed 1 --out "$T/ros" --no-figures --bin-dir "$B" >"$T/launch.txt" 2>&1
  "$PY" - "$T" <<'PYEOF'
import json, re, sys
t = sys.argv[1]
ros = json.load(open(f"{t}/ros/summary.json"))["run"]
dds = ros["steps"] / ros["seconds"]
m = re.search(r"\(([\d.]+) steps/s\)", open(f"{t}/inproc.txt").read())
inproc = float(m.group(1))
ping = float(re.search(r"rate (\d+)/s", open(f"{t}/ping.txt").read()).group(1))
same = open(f"{t}/ros/episodes.csv").read() == open(f"{t}/inproc/episodes.csv").read()
print(f"lock-step over DDS: {ros['steps']} steps in {ros['seconds']:.1f} s = {dds:.0f} steps/s")
print(f"in process (one core): {inproc:.0f} steps/s")
print(f"bare ping-pong: {ping:.0f} round trips/s")
print(f"ratios: DDS/in-process {dds / inproc:.3f}, DDS/ping-pong {dds / ping:.2f}")
print(f"episode outcomes identical to in process: {same}")
PYEOF
}
if command -v ip >/dev/null && unshare -rn true 2>/dev/null; then
  export -f body; export B T PY ROOT
  unshare -rn bash -c 'ip link set lo up multicast on; ip route add 224.0.0.0/4 dev lo 2>/dev/null || true; cd "$ROOT"; body'
else
  body
fi
rm -rf "$T"
