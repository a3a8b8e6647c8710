#!/usr/bin/env bash
# Lock-step speed over DDS against in-process training, a bare ros2-client ping-pong (one
# Float64 each way) and a step ping-pong (a lock-step step's messages and QoS alone: 8 Range and
# one 60x80 Image out, one Twist back, no simulation or learning), all measured in the same run
# (release builds, one private network namespace if possible). Prints steps per second of each
# and their ratios. Each round runs the three unpinned, then pinned: the lock-step with
# `cfcs_launch.py --pin`, each ping-pong's two sides on the same two CPUs (taskset), so that each
# ratio compares like with like. `./tests/bench-dds.sh [ROUNDS]` (default 3).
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
  # The CPUs of `cfcs_launch.py --pin`'s default (the first two this script may use): the pinned
  # rounds run the simulator's side of each pair on the first, the brain's on the second.
  read -r C0 C1 < <("$PY" -c "import sys; sys.path.insert(0, '.'); import os; from sim_py import cfcs_launch; print(*cfcs_launch.pin_cpus('auto', os.sched_getaffinity(0)))")
  "$B/cfcs" train --config "$T/bench.toml" --seed 1 --out "$T/inproc" 2>/dev/null | tail -1 | tee "$T/inproc.txt"
  for r in $(seq "$ROUNDS"); do
    for mode in free pinned; do
      if [ "$mode" = pinned ]; then S=(taskset -c "$C0"); R=(taskset -c "$C1"); L=(--pin "$C0,$C1"); else S=(); R=(); L=(); fi
      "${R[@]}" "$B/examples/pingpong" pong >/dev/null 2>&1 & P=$!
      "${S[@]}" "$B/examples/pingpong" ping 5000 | tee "$T/ping.$mode.$r.txt"
      wait $P || true
      "${R[@]}" "$B/examples/pingpong" step-pong >/dev/null 2>&1 & P=$!
      "${S[@]}" "$B/examples/pingpong" step-ping 5000 | tee "$T/step.$mode.$r.txt"
      wait $P || true
      "$PY" sim_py/cfcs_launch.py --config "$T/bench.toml" --seed 1 --out "$T/ros.$mode.$r" --no-figures --bin-dir "$B" "${L[@]}" >"$T/launch.$mode.$r.txt" 2>&1
    done
  done
  "$PY" - "$T" "$ROUNDS" "$C0" "$C1" <<'PYEOF'
import json, re, sys
t, rounds, c0, c1 = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
m = re.search(r"\(([\d.]+) steps/s\)", open(f"{t}/inproc.txt").read())
inproc = float(m.group(1))
print(f"in process (one core): {inproc:.0f} steps/s")
same_all = True
for mode, what in (("free", "unpinned"),
                   ("pinned", f"pinned (the simulator and each ping on CPU {c0}, the brain and each pong on CPU {c1})")):
    rows = []
    print(f"-- {what}")
    for r in range(1, rounds + 1):
        ros = json.load(open(f"{t}/ros.{mode}.{r}/summary.json"))["run"]
        dds = ros["steps"] / ros["seconds"]
        rate = lambda f: float(re.search(r"rate (\d+)/s", open(f"{t}/{f}.{mode}.{r}.txt").read()).group(1))
        ping, step = rate("ping"), rate("step")
        same_all &= open(f"{t}/ros.{mode}.{r}/episodes.csv").read() == open(f"{t}/inproc/episodes.csv").read()
        # The episodes alone: the run's time less its time between episodes (each final status
        # to the next reset's answer), to show what the episode boundaries cost.
        within = ros["steps"] / (ros["seconds"] - ros.get("between_episodes_seconds", 0.0))
        rows.append((dds / ping, dds, ping, step, within))
        print(f"round {r}: lock-step over DDS {ros['steps']} steps in {ros['seconds']:.1f} s = {dds:.0f} steps/s "
              f"(after {ros.get('startup_seconds', 0):.2f} s of start-up); "
              f"bare ping-pong {ping:.0f} round trips/s; step ping-pong {step:.0f} steps/s; "
              f"ratios {dds / ping:.2f} (lock-step/ping-pong), {step / ping:.2f} (step/ping-pong), "
              f"{dds / step:.2f} (lock-step/step); within episodes {within:.0f} steps/s, "
              f"{within / ping:.2f} of the ping-pong ({100 * (1 - dds / within):.1f} % of the run between episodes)")
    ratio, dds, ping, step, _ = sorted(rows)[len(rows) // 2]
    print(f"median round, {mode}: lock-step {dds:.0f} steps/s, ping-pong {ping:.0f} round trips/s, "
          f"step ping-pong {step:.0f} steps/s")
    print(f"ratios, {mode}: DDS/in-process {dds / inproc:.3f}, DDS/ping-pong {ratio:.2f} "
          f"(rounds: {', '.join(f'{x[0]:.2f}' for x in rows)}); step ping-pong/ping-pong "
          f"{', '.join(f'{x[3] / x[2]:.2f}' for x in rows)}; lock-step/step ping-pong "
          f"{', '.join(f'{x[1] / x[3]:.2f}' for x in rows)}; within episodes/ping-pong (not the goal's figure) "
          f"{', '.join(f'{x[4] / x[2]:.2f}' for x in rows)}")
print(f"episode outcomes identical to in process: {same_all}")
PYEOF
}
if command -v ip >/dev/null && unshare -rn true 2>/dev/null; then
  export -f body; export B T PY ROOT ROUNDS
  unshare -rn bash -c 'ip link set lo up multicast on; ip route add 224.0.0.0/4 dev lo 2>/dev/null || true; cd "$ROOT"; body'
else
  body
fi
rm -rf "$T"
