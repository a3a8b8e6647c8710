#!/usr/bin/env bash
# Installs what the build, the figures and the ROS 2 tests need on a fresh Debian machine; idempotent and quiet
# when everything is already there.
set -euo pipefail
need=()
command -v cargo >/dev/null || { echo "bootstrap: cargo (Rust toolchain) is required" >&2; exit 1; }
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
command -v ip >/dev/null || need+=(iproute2)
if [ ${#need[@]} -gt 0 ]; then
  echo "bootstrap: installing ${need[*]}" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
fi
