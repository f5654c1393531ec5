#!/usr/bin/env bash
# The whole test suite: what README.md's test command runs and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cargo test --workspace
# The protocol must stay usable on a microcontroller: build it without std.
cargo build -p motor --no-default-features
make -C firmware test
