#!/usr/bin/env bash
# The container test: builds docker/Dockerfile with podman and runs the graph as three
# containers (khepera_sim, cfcs_brain, the rclpy orchestrator) in one pod whose only network is
# loopback, then checks that their episodes.csv and intervals.csv equal the in-process
# `cfcs train` of the same seed and configuration, and that the one-container main job starts.
#
# No image registry is reachable on these machines, so it first builds local stand-ins of the
# two base images under their official names from Debian packages (debian:bookworm-slim with
# mmdebstrap; rust:1-bookworm from it with build tools and this machine's Rust toolchain), as
# ../shared/notes/containers-on-this-machine.md describes. A user with Docker Hub needs none of
# that: `docker build -f docker/Dockerfile -t cfcs .` and docker/compose.yaml.
# Idempotent: stand-ins and packages are made only when missing. Needs root (or sudo) for apt.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
log() { echo "docker-test: $*" >&2; }
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
t0=$(date +%s)

need=()
for c in podman mmdebstrap runc; do command -v "$c" >/dev/null || need+=("$c"); done
if [ ${#need[@]} -gt 0 ]; then
  log "installing ${need[*]}"
  $SUDO apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq podman mmdebstrap runc >/dev/null
fi
# podman's default rlimits for root exceed these machines' hard limits.
if ! grep -qs default_ulimits /etc/containers/containers.conf; then
  $SUDO mkdir -p /etc/containers
  printf '[containers]\ndefault_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]\n' \
    | $SUDO tee /etc/containers/containers.conf >/dev/null
fi
PODMAN=(podman --runtime=runc --cgroup-manager=cgroupfs)
BUILD=("${PODMAN[@]}" build --isolation chroot --network host --pull=never)
CA=/etc/ssl/certs/ca-certificates.crt   # this machine's bundle (its HTTPS goes through a proxy)
CA_ARGS=()
if [ -f "$CA" ]; then
  CA_ARGS=(-v "$CA:/run/host-ca/ca.crt:ro" --build-arg PIP_CERT=/run/host-ca/ca.crt
           --build-arg CARGO_HTTP_CAINFO=/run/host-ca/ca.crt)
fi
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"; "${PODMAN[@]}" pod rm -f cfcs-test >/dev/null 2>&1 || true' EXIT

if ! "${PODMAN[@]}" image exists docker.io/library/debian:bookworm-slim; then
  log "stand-in debian:bookworm-slim from Debian packages (mmdebstrap)"
  mmdebstrap --quiet --variant=minbase --include=ca-certificates bookworm "$WORK/bookworm.tar"
  "${PODMAN[@]}" import "$WORK/bookworm.tar" docker.io/library/debian:bookworm-slim >/dev/null
  rm -f "$WORK/bookworm.tar"
fi
if ! "${PODMAN[@]}" image exists docker.io/library/rust:1-bookworm; then
  log "stand-in rust:1-bookworm: build tools and this machine's toolchain"
  SYSROOT="$(rustc --print sysroot)"
  TC="$(basename "$SYSROOT")"
  cat > "$WORK/Containerfile.rust" <<EOF
FROM docker.io/library/debian:bookworm-slim
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential pkg-config ca-certificates git && rm -rf /var/lib/apt/lists/*
RUN mkdir -p /usr/local/rustup/toolchains/$TC /usr/local/cargo/bin \
 && cp -a /toolchain/bin /toolchain/lib /usr/local/rustup/toolchains/$TC/ \
 && for b in cargo rustc rustdoc; do ln -s /usr/local/rustup/toolchains/$TC/bin/\$b /usr/local/cargo/bin/\$b; done
ENV RUSTUP_HOME=/usr/local/rustup CARGO_HOME=/usr/local/cargo PATH=/usr/local/cargo/bin:\$PATH
EOF
  "${BUILD[@]}" -v "$SYSROOT:/toolchain:ro" -t docker.io/library/rust:1-bookworm \
    -f "$WORK/Containerfile.rust" "$WORK" >"$WORK/rust-image.log" 2>&1 \
    || { tail -30 "$WORK/rust-image.log" >&2; log "rust stand-in failed"; exit 1; }
fi

log "building the project's image (docker/Dockerfile)"
tb=$(date +%s)
dangling() { "${PODMAN[@]}" images -q --no-trunc --filter dangling=true | sort -u; }
before="$(dangling)"
"${BUILD[@]}" "${CA_ARGS[@]}" -t localhost/cfcs:test -f docker/Dockerfile . >"$WORK/build.log" 2>&1 \
  || { tail -40 "$WORK/build.log" >&2; log "image build failed"; exit 1; }
log "image built in $(( $(date +%s) - tb )) s"
# The images this build left untagged (the builder stage, a previous cfcs:test), some 4.5 GB a
# run: removed, and only those, so that repeated runs do not fill the disk.
mapfile -t leftovers < <(comm -13 <(printf '%s\n' "$before") <(dangling) | grep .)
if [ "${#leftovers[@]}" -gt 0 ]; then
  "${PODMAN[@]}" rmi -f "${leftovers[@]}" >/dev/null 2>&1 || true
  log "removed ${#leftovers[@]} untagged image(s) the build left"
fi

# A small learning run (seed 3: successes and rule GA runs), as the ROS equivalence test uses.
OUT="$WORK/results"
mkdir -p "$OUT"
cat > "$OUT/run.toml" <<'EOF'
interval_episodes = 6
max_intervals = 2
frozen_episodes = 0
[sim.episode]
max_steps = 100
success_radius = 0.35
[learner.rule_ga]
interval = 40
EOF
RUN=("${PODMAN[@]}" run --rm -v "$OUT:/results")
log "three containers in one pod, loopback only"
"${PODMAN[@]}" pod rm -f cfcs-test >/dev/null 2>&1 || true
"${PODMAN[@]}" pod create --network none --name cfcs-test >/dev/null
ENV=(-e ROS_DOMAIN_ID=7 -e ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
"${RUN[@]}" -d --pod cfcs-test --name cfcs-test-sim "${ENV[@]}" localhost/cfcs:test \
  khepera_sim --ros-args -p config_file:=/results/run.toml >/dev/null
"${RUN[@]}" -d --pod cfcs-test --name cfcs-test-brain "${ENV[@]}" localhost/cfcs:test \
  cfcs_brain --ros-args -p config_file:=/results/run.toml -p seed:=3 -p arm:=ccs >/dev/null
tr=$(date +%s)
if ! "${RUN[@]}" --pod cfcs-test --name cfcs-test-orchestrator "${ENV[@]}" localhost/cfcs:test \
    python3 sim_py/orchestrator.py --seed 3 --arm ccs --config /results/run.toml --out /results/ros \
    >"$WORK/orchestrator.log" 2>&1; then
  tail -30 "$WORK/orchestrator.log" >&2
  "${PODMAN[@]}" logs cfcs-test-sim 2>&1 | tail -10 >&2 || true
  "${PODMAN[@]}" logs cfcs-test-brain 2>&1 | tail -10 >&2 || true
  log "the orchestrator failed"; exit 1
fi
log "three-container run in $(( $(date +%s) - tr )) s"
"${PODMAN[@]}" stop -t 10 cfcs-test-sim cfcs-test-brain >/dev/null
"${PODMAN[@]}" pod rm -f cfcs-test >/dev/null

log "the same run in process (cfcs train in the image)"
"${RUN[@]}" --network none localhost/cfcs:test \
  cfcs train --config /results/run.toml --seed 3 --arm ccs --out /results/inproc >/dev/null
for f in episodes.csv intervals.csv; do
  cmp "$OUT/ros/$f" "$OUT/inproc/$f" || { diff "$OUT/ros/$f" "$OUT/inproc/$f" | head >&2; log "$f differs"; exit 1; }
done
log "episodes.csv ($(($(wc -l <"$OUT/ros/episodes.csv") - 1)) episodes) and intervals.csv equal the in-process run"

log "the one-container main job starts (cfcs_launch.py, one interval)"
"${RUN[@]}" --network none localhost/cfcs:test \
  python3 sim_py/cfcs_launch.py --config /results/run.toml --seed 3 --max-intervals 1 --out /results/main \
  >"$WORK/main.log" 2>&1 || { tail -30 "$WORK/main.log" >&2; log "the main job failed"; exit 1; }
[ -s "$OUT/main/episodes.csv" ] && [ -s "$OUT/main/fig7_trajectories.png" ] \
  || { log "the main job wrote no results"; exit 1; }
log "passed in $(( $(date +%s) - t0 )) s"
