#!/usr/bin/env bash
# ARM checks: cross-build for the robot's boards, run the matcher tests under qemu-user,
# check that disparity maps are bit-identical to the x86-64 ones, and run the camera tests
# and the V4L2 capture path (against fake webcams) on armv7.
#
# Under qemu every instruction is emulated (10 to 30 times slower), so the property tests run
# a quarter of their cases here (x86-64 runs them all); the exhaustive NEON-against-portable
# tests and the bit-identical maps run in full. `PROPTEST_CASES_PERCENT=100 bash
# scripts/arm.sh` is the full run. Everything here is built with the `qemu` profile (no debug
# info, dependencies at opt-level 1: see Cargo.toml), which halves the build.
set -euo pipefail
cd "$(dirname "$0")/.."
export PROPTEST_CASES_PERCENT="${PROPTEST_CASES_PERCENT:-25}"
rustup target add aarch64-unknown-linux-gnu armv7-unknown-linux-gnueabihf >/dev/null
# The maps come from the stereo crate's `maps` example (the command line's matching flags,
# PNGs in, raw bits out): cross-building it needs no more than the matcher's tests do.
cargo build -q -p stereo --example maps
host=./target/debug/examples/maps
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# 16 and 64 disparities: x86-64 runs its AVX2 register kernels on multiples of 16, aarch64
# its NEON ones, armv7 the portable ones (auto-vectorised with NEON).
methods=("--max-disp 16 --cost sad" "--max-disp 16 --preset fast" "--max-disp 16 --preset balanced"
  "--max-disp 16 --preset balanced --cost zncc --prefilter xsobel" "--max-disp 16 --preset quality"
  "--max-disp 64 --cost sad" "--max-disp 64 --cost census --census 5x5" "--max-disp 64 --mode grid"
  "--max-disp 64 --preset steer" "--max-disp 64 --preset steer --segments"
  "--max-disp 64 --mode sgm --window 1 --paths 4")
for target in aarch64-unknown-linux-gnu armv7-unknown-linux-gnueabihf; do
  case $target in
    aarch64*) qemu="qemu-aarch64 -L /usr/aarch64-linux-gnu" ;;
    armv7*) qemu="qemu-arm -L /usr/arm-linux-gnueabihf" ;;
  esac
  t=$(date +%s)
  echo "== $target: matcher tests under qemu"
  cargo test -q -p stereo --profile qemu --target "$target"
  echo "== $target: matcher tests: $(($(date +%s) - t)) s"
  t=$(date +%s)
  cargo build -q -p stereo --profile qemu --example maps --target "$target"
  arm=./target/$target/qemu/examples/maps
  same=0
  for m in "${methods[@]}"; do
    # shellcheck disable=SC2086
    $host data/tsukuba/im0.png data/tsukuba/im1.png "$tmp/x86.bin" $m
    # shellcheck disable=SC2086
    $qemu "$arm" data/tsukuba/im0.png data/tsukuba/im1.png "$tmp/arm.bin" $m
    if cmp -s "$tmp/x86.bin" "$tmp/arm.bin"; then
      same=$((same + 1))
    else
      echo "$target: $m differs from x86-64" >&2
      exit 1
    fi
  done
  echo "$target bit-identical maps: $same passed, 0 failed ($(($(date +%s) - t)) s)"
done
# The camera crate (negotiation, conversion, controls, pairing, the V4L2 layer's kernel
# layouts) on the 32-bit board, then the binary's capture path end to end against the
# preloaded fake webcams (tests/fake-v4l2), the armv7 build under qemu-arm.
target=armv7-unknown-linux-gnueabihf
t=$(date +%s)
echo "== $target: camera tests under qemu"
cargo test -q -p camera --profile qemu --target "$target"
echo "== $target: V4L2 capture against the fake webcams"
# Without the phone remote and Foxglove (default features: tokio, TLS and the Foxglove SDK are
# well over half of this build, and the capture path uses none of them).
cargo build -q --profile qemu --target "$target" --bin stereopilot --no-default-features
STEREOPILOT_FAKE_TARGET=$target STEREOPILOT_FAKE_PROFILE=qemu cargo test -q --test cli_v4l2
echo "== $target: camera and capture: $(($(date +%s) - t)) s"
# That build refuses what it left out, in one line and with a non-zero exit.
bin=./target/$target/qemu/stereopilot
qemu="qemu-arm -L /usr/arm-linux-gnueabihf"
for flags in "--foxglove" "--mcap $tmp/x.mcap" "--remote" "--ros2"; do
  # shellcheck disable=SC2086
  if said=$($qemu "$bin" sim --world blank-wall --seconds 1 $flags 2>&1); then
    echo "sim $flags ran in a build without its feature" >&2
    exit 1
  fi
  grep -q "^error: .*built without .*(cargo feature [a-z0-9]*)$" <<<"$said" || { echo "sim $flags: $said" >&2; exit 1; }
done
echo "$target without default features: --foxglove, --mcap, --remote and --ros2 refused in one line"
