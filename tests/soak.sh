#!/usr/bin/env bash
# A bounded soak (not part of CI): lock-step training over DDS (sim_py/cfcs_launch.py, a criterion
# that never holds) for N minutes with hostile traffic mixed in (NaN and out-of-range ranges,
# absurd stamps, malformed images, twists from a foreign publisher), printing the RSS of both
# nodes every 30 s, then the episodes done and the refusals per reason from /diagnostics.
#   tests/soak.sh [--minutes N] [--no-hostile]   (default 10 min; --no-hostile: the same run
#   with nothing sent, for comparison)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
MIN=10
HOSTILE_RATE=1
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) MIN="$2"; shift 2 ;;
    --no-hostile) HOSTILE_RATE=0; shift ;;
    *) echo "usage: tests/soak.sh [--minutes N] [--no-hostile]" >&2; exit 2 ;;
  esac
done
./tests/bootstrap.sh
PY="$(./sim_py/setup.sh)"
cargo build --release --locked -p cfcs-ros -p cfcs-cli >&2
WORK="$(mktemp -d)"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-77}" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
printf 'max_intervals = 100000\nfrozen_episodes = 0\n[criterion]\nsuccesses = 101\n' > "$WORK/soak.toml"
"$PY" sim_py/cfcs_launch.py --config "$WORK/soak.toml" --out "$WORK/run" --no-figures --seed 2 \
  >"$WORK/launch.log" 2>&1 &
LAUNCH=$!
cat > "$WORK/hostile.py" <<'EOF'
"""Hostile traffic at the nodes, 50 messages/s (none with argument 0), until SIGINT; then
prints the refusals."""
import math, random, signal, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from sensor_msgs.msg import Image, Range
rclpy.init()
n = rclpy.create_node("soak_hostile")
q = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
ir = [n.create_publisher(Range, f"/ir{i}", q) for i in range(8)]
img = n.create_publisher(Image, "/camera/image_raw", q)
cmd = n.create_publisher(Twist, "/cmd_vel", q)
last = {}
n.create_subscription(DiagnosticArray, "/diagnostics",
                      lambda m: [last.__setitem__(s.name, {v.key: v.value for v in s.values}) for s in m.status], q)
stop = []
signal.signal(signal.SIGINT, lambda *a: stop.append(1))
rng, sent, send = random.Random(1), 0, sys.argv[1] != "0"
while not stop:
    k = rng.randrange(4) if send else 3
    if k == 0:
        r = Range(radiation_type=rng.choice([1, 2, 255]), max_range=0.05,
                  range=rng.choice([math.nan, -1.0, 0.02, math.inf]))
        r.header.stamp.sec = rng.choice([0, 5, 2**31 - 1])
        ir[rng.randrange(8)].publish(r)
    elif k == 1:
        img.publish(Image(width=80, height=60, step=240, encoding=rng.choice(["rgb8", "yuv422"]),
                          data=bytes(rng.randrange(20000))))
    elif k == 2:
        t = Twist(); t.linear.x = rng.choice([math.nan, 0.1, 1e300]); cmd.publish(t)
    sent += k < 3
    rclpy.spin_once(n, timeout_sec=0.02)
for name, v in last.items():
    refused = {k[len("rejected_"):]: v[k] for k in v if k.startswith("rejected_") and k != "rejected_inputs"}
    print(f"{name}: steps {v.get('steps')}, episodes {v.get('episodes')}, refused {v.get('rejected_inputs', v.get('rejected_commands'))} {refused}"
          f"{'' if 'foreign_commands' not in v else ', foreign commands ' + v['foreign_commands'] + ', undecodable ' + v['undecodable_commands']}"
          f"{'' if 'resends' not in v else ', perceptions resent ' + v['resends']}")
print(f"hostile messages sent: {sent}")
EOF
sleep 10
"$PY" "$WORK/hostile.py" "$HOSTILE_RATE" >"$WORK/hostile.log" 2>&1 &
HOSTILE=$!
echo "soak: $MIN min, RSS in MB (khepera_sim, cfcs_brain)"
end=$(( $(date +%s) + MIN * 60 ))
t0=$(date +%s)
while [ "$(date +%s)" -lt "$end" ]; do
  s=$(ps -o rss= -C khepera_sim | head -1); b=$(ps -o rss= -C cfcs_brain | head -1)
  awk -v t=$(( $(date +%s) - t0 )) -v s="${s:-0}" -v b="${b:-0}" \
    'BEGIN { printf "  %4d s  sim %6.1f  brain %6.1f\n", t, s / 1024, b / 1024 }' | tee -a "$WORK/rss.txt"
  kill -0 $LAUNCH 2>/dev/null || { echo "soak: the run ended early" >&2; tail -20 "$WORK/launch.log" >&2; exit 1; }
  sleep 30
done
kill -INT $HOSTILE; wait $HOSTILE || true
kill -INT $LAUNCH; wait $LAUNCH || true
cat "$WORK/hostile.log"
# After the first minute (the writers' histories fill): each node's lowest and highest reading.
awk '$1 >= 60 { for (k = 0; k < 2; k++) { v = $(4 + 2 * k); if (!(k in lo) || v < lo[k]) lo[k] = v; if (v > hi[k]) hi[k] = v } }
     END { if (0 in lo) printf "RSS from 60 s on: sim %.1f-%.1f MB (+%.1f %%), brain %.1f-%.1f MB (+%.1f %%)\n",
           lo[0], hi[0], 100 * (hi[0] / lo[0] - 1), lo[1], hi[1], 100 * (hi[1] / lo[1] - 1) }' "$WORK/rss.txt"
echo "last progress line: $(grep -h "interval" "$WORK/launch.log" | tail -1)"
