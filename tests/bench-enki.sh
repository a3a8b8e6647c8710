#!/usr/bin/env bash
# Our simulator against Enki on equal work, side by side: Enki's stock Khepera (8 IR sensors and
# its 50-pixel linear camera) in a 1 m walled arena, stepped at 0.1 s, against our full step under
# the same load (8 IR + a 50 x 1 camera, kinematics, collisions; the `enki_load` example). Both are
# pinned to one core and run interleaved for several rounds; each figure and the ratios are
# printed. Not part of CI (CI has no copy of Enki).
#
#   ENKI_SRC=/path/to/enki ./tests/bench-enki.sh [rounds] [seconds per run]
#
# ENKI_SRC is a checkout of the public enki-community/enki repository (measured at bb486bf).
# Enki is built (Release, its `enki` library target only) with the CMake from the project's venv
# into a temporary directory; nothing of it enters this repository.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
ROUNDS="${1:-3}"
SECONDS_PER_RUN="${2:-3}"
: "${ENKI_SRC:?set ENKI_SRC to a checkout of https://github.com/enki-community/enki}"
[ -f "$ENKI_SRC/enki/PhysicalEngine.h" ] || { echo "ENKI_SRC=$ENKI_SRC is not an Enki checkout" >&2; exit 2; }
PY="$(./sim_py/setup.sh)"
CMAKE="$(dirname "$PY")/cmake"
[ -x "$CMAKE" ] || CMAKE="$(command -v cmake)"
CORE="${BENCH_CORE:-$(($(nproc) - 1))}"
T="$(mktemp -d)"
trap 'rm -rf "$T"' EXIT

echo "building Enki ($(git -C "$ENKI_SRC" rev-parse --short HEAD 2>/dev/null || echo 'unknown commit')) with $("$CMAKE" --version | head -1)"
"$CMAKE" -S "$ENKI_SRC" -B "$T/enki-build" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_POLICY_VERSION_MINIMUM=3.5 >"$T/cmake.log" 2>&1 || { cat "$T/cmake.log"; exit 1; }
"$CMAKE" --build "$T/enki-build" --target enki -j "$(nproc)" >"$T/build.log" 2>&1 || { tail -30 "$T/build.log"; exit 1; }

# Our harness against Enki's API: the same arena, sensors and control loop as `enki_load`
# (forward, turning away when the front IR sensor reads high), Enki's units being cm.
cat >"$T/enki_load.cpp" <<'CPP'
#include <enki/PhysicalEngine.h>
#include <enki/robots/khepera/Khepera.h>
#include <chrono>
#include <cstdio>
#include <cstdlib>

int main(int argc, char* argv[]) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 2.0;
  Enki::World world(100, 100);  // a 1 m x 1 m walled arena
  auto* robot = new Enki::Khepera(Enki::Khepera::CAPABILITIY_BASIC_SENSORS |
                                  Enki::Khepera::CAPABILITY_CAMERA);
  robot->pos = Enki::Point(50, 10);
  robot->angle = 0.3;
  world.addObject(robot);  // the world owns and frees it
  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  unsigned long steps = 0;
  double sink = 0;
  double elapsed = 0;
  do {
    for (int i = 0; i < 1000; ++i) {
      const bool near = robot->infraredSensor2.getValue() > 300;
      robot->leftSpeed = 15;  // 0.15 m/s, our command 1.0
      robot->rightSpeed = near ? -15 : 9;
      world.step(0.1);
      sink += robot->camera.image[25].r() + robot->infraredSensor0.getValue();
    }
    steps += 1000;
    elapsed = std::chrono::duration<double>(clock::now() - start).count();
  } while (elapsed < seconds);
  std::printf("enki 50x1: %.0f steps/s (%lu steps in %.2f s; checksum %.3g)\n",
              steps / elapsed, steps, elapsed, sink);
  return 0;
}
CPP
c++ -O3 -DNDEBUG -std=c++17 -I"$ENKI_SRC" "$T/enki_load.cpp" "$T/enki-build/enki/libenki.a" -o "$T/enki_load"
cargo build -q --release --locked -p khepera --example enki_load
OURS="$ROOT/target/release/examples/enki_load"

echo "pinned to core $CORE, $ROUNDS rounds of $SECONDS_PER_RUN s each"
for r in $(seq 1 "$ROUNDS"); do
  e=$(taskset -c "$CORE" "$T/enki_load" "$SECONDS_PER_RUN")
  o=$(taskset -c "$CORE" "$OURS" "$SECONDS_PER_RUN" 50 1)
  f=$(taskset -c "$CORE" "$OURS" "$SECONDS_PER_RUN" 80 60)
  echo "round $r: $e"
  echo "round $r: $o"
  echo "round $r: $f"
  echo "$e|$o" >>"$T/rounds.txt"
done
python3 - "$T/rounds.txt" <<'PY'
import re, statistics, sys
ratios = []
for line in open(sys.argv[1]):
    enki, ours = (float(re.search(r": (\d+) steps/s", part).group(1)) for part in line.split("|"))
    ratios.append(ours / enki)
print("ours / Enki on equal work, per round: " + ", ".join(f"{r:.2f}" for r in ratios))
print(f"median ratio {statistics.median(ratios):.2f}")
PY
