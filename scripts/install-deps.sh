#!/usr/bin/env bash
# Installs the system packages the test suite needs on a fresh Debian machine.
# Only packages not yet present are installed, so a warm machine pays nothing.
set -euo pipefail
packages=(
  socat
  # crates/camera: video-file sources decode through an ffmpeg pipe
  ffmpeg
  # firmware/: cross compiler, libc, simulator and the simavr test harness's libraries
  gcc-avr
  binutils-avr
  avr-libc
  simavr
  libsimavr-dev
  libelf-dev
  pkg-config
  # ARM cross builds of the matcher, run under qemu-user (scripts/arm.sh)
  gcc-aarch64-linux-gnu
  gcc-arm-linux-gnueabihf
  libc6-dev-arm64-cross
  libc6-dev-armhf-cross
  qemu-user
  # the phone remote's page in a headless browser (web-tests/, driven by playwright-core)
  chromium
  # crates/gpu's tests: Mesa's software Vulkan driver (lavapipe) and the Vulkan loader
  mesa-vulkan-drivers
  libvulkan1
  # the Debian package: its postinst (adduser), systemd-analyze verify for the unit, and
  # dpkg-shlibdeps for its dependencies (dpkg-dev)
  adduser
  systemd
  dpkg-dev
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# cargo-deb builds the Debian package (scripts/test.sh, scripts/release.sh).
if ! command -v cargo-deb >/dev/null; then
  echo "installing: cargo-deb"
  cargo install --quiet --locked cargo-deb --version 3.8.0
fi
