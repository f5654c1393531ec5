#!/usr/bin/env bash
# The whole test suite: what README.md's test command runs and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cargo test --workspace
if [ -f firmware/Makefile ]; then
  make -C firmware test
fi
