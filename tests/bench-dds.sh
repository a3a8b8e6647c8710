#!/usr/bin/env bash
# Lock-step speed over DDS against in-process training, a bare ros2-client ping-pong (one
# Float64 each way) and a step ping-pong (a lock-step step's messages and QoS alone: 8 Range and
# one 60x80 Image out, one Twist back, no simulation or learning), all measured in the same run
# (release builds, one private network namespace if possible). Prints steps per second of each
# and their ratios. `./tests/bench-dds.sh [ROUNDS]` (default 3).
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
# Rounds of (ping-pong, step ping-pong, lock-step), interleaved: this machine's DDS speed
# drifts by 10-40 % within minutes, so a ratio is only taken within a round, and the median
# round is reported.
ROUNDS="${1:-3}"
body() {
  export ROS_DOMAIN_ID=77 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  "$B/cfcs" train --config "$T/bench.toml" --seed 1 --out "$T/inproc" 2>/dev/null | tail -1 | tee "$T/inproc.txt"
  for r in $(seq "$ROUNDS"); do
    "$B/examples/pingpong" pong >/dev/null 2>&1 & P=$!
    "$B/examples/pingpong" ping 5000 | tee "$T/ping.$r.txt"
    wait $P || true
    "$B/examples/pingpong" step-pong >/dev/null 2>&1 & P=$!
    "$B/examples/pingpong" step-ping 5000 | tee "$T/step.$r.txt"
    wait $P || true
    "$PY" sim_py/launch.py --config "$T/bench.toml" --seed 1 --out "$T/ros.$r" --no-figures --bin-dir "$B" >"$T/launch.$r.txt" 2>&1
  done
  "$PY" - "$T" "$ROUNDS" <<'PYEOF'
import json, re, sys
t, rounds = sys.argv[1], int(sys.argv[2])
m = re.search(r"\(([\d.]+) steps/s\)", open(f"{t}/inproc.txt").read())
inproc = float(m.group(1))
rows = []
for r in range(1, rounds + 1):
    ros = json.load(open(f"{t}/ros.{r}/summary.json"))["run"]
    dds = ros["steps"] / ros["seconds"]
    rate = lambda f: float(re.search(r"rate (\d+)/s", open(f"{t}/{f}.{r}.txt").read()).group(1))
    ping, step = rate("ping"), rate("step")
    same = open(f"{t}/ros.{r}/episodes.csv").read() == open(f"{t}/inproc/episodes.csv").read()
    rows.append((dds / ping, dds, ping, step, same))
    print(f"round {r}: lock-step over DDS {ros['steps']} steps in {ros['seconds']:.1f} s = {dds:.0f} steps/s "
          f"(after {ros.get('startup_seconds', 0):.2f} s of start-up); "
          f"bare ping-pong {ping:.0f} round trips/s; step ping-pong {step:.0f} steps/s; "
          f"ratios {dds / ping:.2f} (lock-step/ping-pong), {step / ping:.2f} (step/ping-pong), "
          f"{dds / step:.2f} (lock-step/step)")
ratio, dds, ping, step, _ = sorted(rows)[len(rows) // 2]
print(f"in process (one core): {inproc:.0f} steps/s")
print(f"median round: lock-step {dds:.0f} steps/s, ping-pong {ping:.0f} round trips/s, "
      f"step ping-pong {step:.0f} steps/s")
print(f"ratios: DDS/in-process {dds / inproc:.3f}, DDS/ping-pong {ratio:.2f} "
      f"(rounds: {', '.join(f'{x[0]:.2f}' for x in rows)}); step ping-pong/ping-pong "
      f"{', '.join(f'{x[3] / x[2]:.2f}' for x in rows)}; lock-step/step ping-pong "
      f"{', '.join(f'{x[1] / x[3]:.2f}' for x in rows)}")
print(f"episode outcomes identical to in process: {all(x[4] for x in rows)}")
PYEOF
}
if command -v ip >/dev/null && unshare -rn true 2>/dev/null; then
  export -f body; export B T PY ROOT ROUNDS
  unshare -rn bash -c 'ip link set lo up multicast on; ip route add 224.0.0.0/4 dev lo 2>/dev/null || true; cd "$ROOT"; body'
else
  body
fi
rm -rf "$T"
