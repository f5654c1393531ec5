#!/usr/bin/env bash
# The whole test suite: what README.md's test command runs and what CI runs. Each step
# prints how long it took, so the budget (45 minutes on a slow 2-core machine) stays visible.
set -euo pipefail
cd "$(dirname "$0")/.."
started=$(date +%s)
step() {
  local name=$1 t
  shift
  t=$(date +%s)
  echo "== $name"
  "$@"
  echo "== $name: $(($(date +%s) - t)) s (total $(($(date +%s) - started)) s)"
}
step "system packages" bash scripts/install-deps.sh
# The stereo crate's modules import one way, down its pipeline: the graph drawn from its own
# paths has no cycle (the script's self-test first: a tree with a cycle must fail).
stereo_imports() {
  python3 scripts/stereo-imports.py --self-test
  python3 scripts/stereo-imports.py
}
step "stereo imports" stereo_imports
# The GPU crate's tests run in their own step below, where a missing adapter fails them.
step "Rust suites" cargo test --workspace --exclude stereopilot-gpu
# The GPU path (crates/gpu: wgpu, WGSL) on Mesa's software Vulkan driver, lavapipe
# (mesa-vulkan-drivers, from the system packages step): its maps equal the CPU matcher's bit
# for bit on the bundled and shared scenes and on random sizes. Lavapipe is there, so no
# adapter is a failure here, not the skip it is on a machine without one. Times on lavapipe
# say nothing of a GPU's. The device crate's GPU test (AnyMatcher on the GPU) runs here too.
step "GPU on lavapipe" env STEREOPILOT_GPU_REQUIRED=1 cargo test -p stereopilot-gpu \
  -p stereopilot-device --features stereopilot-device/gpu
# The parsers under cargo-fuzz (nightly, for the fuzzer only), 20 s a target; the regression
# inputs replay first. The long run is `bash scripts/fuzz.sh 300` (fuzz/README.md).
step "fuzzing" bash scripts/fuzz.sh
# The protocol must stay usable on a microcontroller: build it without std.
step "motor crate without std" cargo build -p motor --no-default-features
step "firmware" make -C firmware test
step "ARM under qemu" bash scripts/arm.sh
# Python tools (OpenCV calibration) in a project venv.
python_tools() {
  if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import cv2, numpy, pytest, maturin, mcap, websockets, cyclonedds" 2>/dev/null; then
    python3 -m venv .venv
    .venv/bin/pip install -q "opencv-python-headless<5" numpy pytest "maturin>=1.5,<2" mcap websockets \
      "cyclonedds>=11,<12" --only-binary=cyclonedds
  fi
  .venv/bin/python -m pytest tools -q
}
step "Python tools" python_tools
# Closed loop: every bundled world with every policy, 60 simulated seconds each (release
# build), checked against the claims in README.md; and the same run under qemu-x86_64.
step "simulator suite" bash scripts/sim-suite.sh
# Every AVX/AVX2 intrinsic of that release build inlined into its kernel: one left out of
# line (a kernel reached from code not compiled for AVX2, e.g. through a closure too large to
# inline) costs a call per vector operation, ten times the frame's instructions.
intrinsics_inlined() {
  if [ "$(uname -m)" != x86_64 ]; then
    echo "SKIPPED: not an x86-64 build"
    return
  fi
  local out
  out=$(nm -C target/release/stereopilot | grep 'core_arch::x86::avx' || true)
  if [ -n "$out" ]; then
    echo "AVX intrinsics compiled out of line:"
    echo "$out"
    return 1
  fi
  echo "no AVX/AVX2 intrinsic compiled out of line"
}
step "AVX2 intrinsics inlined" intrinsics_inlined
# The Python package (crates/py: pyo3 + numpy, built by maturin): the abi3 wheel in release,
# installed into the venv, its tests against the release binary the suite built (every
# preset bit for bit against `disparity --pfm`, the OpenCV-shaped wrappers, arrays, threads,
# decide, eval and sim). It has its own workspace and target dir (crates/py/target). Built
# with the gpu feature, so Matcher(device="gpu") runs on lavapipe and must equal the CPU's
# map (STEREOPILOT_GPU_REQUIRED: no adapter fails the test here instead of skipping it).
python_package() {
  rm -rf crates/py/target/wheels
  .venv/bin/maturin build -m crates/py/Cargo.toml --release --locked --quiet --features gpu \
    -o crates/py/target/wheels
  .venv/bin/pip install -q --force-reinstall --no-deps crates/py/target/wheels/stereopilot-*.whl
  STEREOPILOT_BIN=target/release/stereopilot STEREOPILOT_GPU_REQUIRED=1 \
    .venv/bin/python -m pytest crates/py/tests -q
}
step "Python package" python_package
# The phone remote's page in headless Chromium at a phone's viewport, against sim --remote
# (the release build the suite made): views, tilt driving, release stops, the joystick.
web_tests() {
  npm ci --prefix web-tests --no-audit --no-fund --silent
  node web-tests/remote.test.mjs target/release/stereopilot
}
step "remote page in Chromium" web_tests
# Foxglove and MCAP, on the release build the simulator suite made: a sim's MCAP file read
# back with the `mcap` package (channels, schemas, counts, a pair equal to --record's),
# replayed by run --replay FILE.mcap, and the live server spoken to by a `websockets`
# client (foxglove.websocket.v1: advertised channels, subscriptions deliver).
step "Foxglove and MCAP" .venv/bin/python tools/foxglove_check.py target/release/stereopilot
# ROS 2 over DDS without ROS: a Python peer on Eclipse Cyclone DDS (the `cyclonedds` wheel,
# ROS 2 message types in IDL, `rt/` topic names, discovery by unicast over loopback) against
# sim --ros2: the disparity image and cmd_vel arrive with the right fields, its Twist drives.
step "ROS 2 over DDS" .venv/bin/python tools/ros2_check.py target/release/stereopilot
# The Debian package (cargo-deb) from the release build the simulator suite made, installed
# with dpkg (as root) and run from /usr/bin; the unit verified where it is installed. The
# cross-built packages and tarballs are scripts/release.sh (slow, not run here).
package() {
  make -s -C firmware hex
  cargo build --release --quiet
  rm -f target/debian/stereopilot_*.deb
  cargo deb --no-build --quiet
  local deb
  deb=$(ls target/debian/stereopilot_*_amd64.deb)
  echo "built $deb ($(du -k "$deb" | cut -f1) KiB)"
  if [ "$(id -u)" != 0 ]; then
    echo "SKIPPED: installing the package needs root"
    return
  fi
  dpkg -i "$deb" >/dev/null
  # Removed again when the step ends (a failure leaves it installed, to look at).
  trap 'trap - RETURN; dpkg --purge stereopilot >/dev/null' RETURN
  /usr/bin/stereopilot --version | grep -qx "stereopilot $(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)"
  /usr/bin/stereopilot config example | cmp - /etc/stereopilot/robot.toml
  /usr/bin/stereopilot config check /etc/stereopilot/robot.toml >/dev/null
  id -nG stereopilot | tr ' ' '\n' | grep -qx dialout
  id -nG stereopilot | tr ' ' '\n' | grep -qx video
  test -s /usr/share/stereopilot/firmware/stereopilot-motor.hex
  local unit
  unit=$(dpkg -L stereopilot | grep '/stereopilot\.service$')
  if command -v systemd-analyze >/dev/null; then
    # Any word about the unit (an unknown key is only a warning) fails the step.
    local said
    said=$(systemd-analyze verify "$unit" 2>&1) || { echo "$said"; return 1; }
    if grep stereopilot <<<"$said"; then
      return 1
    fi
  else
    echo "SKIPPED: systemd-analyze is not installed"
  fi
  # doctor from the package on the example config: the config is valid; a build machine has
  # no cameras and no serial adapter, so those checks fail and doctor exits 2.
  local rc=0 said
  said=$(/usr/bin/stereopilot doctor --config /etc/stereopilot/robot.toml 2>&1) || rc=$?
  sed 's/^/  doctor: /' <<<"$said"
  grep -q '^OK   config      /etc/stereopilot/robot.toml: valid$' <<<"$said"
  grep -q '^\(OK  \|WARN\) cpu ' <<<"$said"
  if ! ls /dev/video* >/dev/null 2>&1 && [ ! -e /dev/ttyUSB0 ]; then
    [ "$rc" = 2 ] && grep -q '^FAIL cameras ' <<<"$said" && grep -q '^FAIL motor       /dev/ttyUSB0 does not exist' <<<"$said"
  fi
  echo "installed, ran and removed $(basename "$deb")"
}
step "Debian package" package
