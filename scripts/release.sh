#!/usr/bin/env bash
# Release artefacts into dist/ (gitignored): the Debian packages for amd64, arm64 and armhf
# (cargo-deb) and a plain tarball for each (the binary, the systemd unit, the example config,
# the firmware hex, README and the licence note), with SHA-256 checksums in dist/SHA256SUMS.
#
# Slow: the two ARM targets are full release cross builds (minutes each on a small machine),
# so this is not part of the test command. Needs cargo-deb, avr-gcc and the cross linkers
# (scripts/install-deps.sh installs them).
set -euo pipefail
cd "$(dirname "$0")/.."
started=$(date +%s)
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)
targets=(x86_64-unknown-linux-gnu aarch64-unknown-linux-gnu armv7-unknown-linux-gnueabihf)

make -s -C firmware hex
cargo build --release
# The packaged config is the example the binary prints (tests/cli_config.rs holds them equal).
if ! ./target/release/stereopilot config example | cmp -s - packaging/robot.toml; then
  echo "packaging/robot.toml is not \`stereopilot config example\`: regenerate it" >&2
  exit 1
fi
rm -rf dist
mkdir -p dist
for target in "${targets[@]}"; do
  t=$(date +%s)
  if [ "$target" = x86_64-unknown-linux-gnu ]; then
    # The host build above: target/release/stereopilot.
    cargo deb --no-build --output dist/
    bin=target/release/stereopilot
  else
    rustup target add "$target" >/dev/null
    cargo deb --target "$target" --output dist/
    bin=target/$target/release/stereopilot
  fi
  name=stereopilot-$version-$target
  stage=$(mktemp -d)
  mkdir "$stage/$name"
  cp "$bin" packaging/stereopilot.service packaging/robot.toml README.md \
    firmware/build/stereopilot-motor.hex "$stage/$name/"
  # Stripped, as cargo-deb strips the packaged one.
  case $target in
    x86_64*) strip=strip ;;
    aarch64*) strip=aarch64-linux-gnu-strip ;;
    armv7*) strip=arm-linux-gnueabihf-strip ;;
  esac
  "$strip" "$stage/$name/stereopilot"
  # The repository has no licence texts yet: the tarball says what Cargo.toml declares.
  licences=$(ls LICENSE* COPYING* 2>/dev/null || true)
  if [ -n "$licences" ]; then
    # shellcheck disable=SC2086
    cp $licences "$stage/$name/"
  else
    license=$(sed -n 's/^license = "\(.*\)"/\1/p' Cargo.toml | head -n 1)
    printf 'stereopilot %s is licensed under %s (SPDX), as its Cargo.toml declares.\n' \
      "$version" "$license" >"$stage/$name/LICENSE"
  fi
  tar -C "$stage" --owner=0 --group=0 -czf "dist/$name.tar.gz" "$name"
  rm -rf "$stage"
  echo "== $target: $(($(date +%s) - t)) s"
done
(cd dist && sha256sum -- *.deb *.tar.gz >SHA256SUMS)
ls -l dist
echo "== release: $(($(date +%s) - started)) s"
