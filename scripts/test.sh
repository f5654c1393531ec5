#!/usr/bin/env bash
# The whole test suite: what README.md's test command runs and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cargo test --workspace
# The protocol must stay usable on a microcontroller: build it without std.
cargo build -p motor --no-default-features
make -C firmware test
bash scripts/arm.sh
# Python tools (OpenCV calibration) in a project venv.
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import cv2, numpy, pytest" 2>/dev/null; then
  python3 -m venv .venv
  .venv/bin/pip install -q "opencv-python-headless<5" numpy pytest
fi
.venv/bin/python -m pytest tools -q
# Closed loop: every bundled world with every policy, 60 simulated seconds each (release
# build), checked against the claims in README.md.
bash scripts/sim-suite.sh
