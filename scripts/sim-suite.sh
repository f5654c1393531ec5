#!/usr/bin/env bash
# The simulator suite: every bundled world with every policy for 60 simulated seconds,
# printed as the Markdown table in README.md, and checked against what the README claims:
# the default policy (with the obstacle memory) never collides and drives at least 80% of
# the oracle's distance on every world, and the seed policy runs into the textureless wall.
#   bash scripts/sim-suite.sh [--figures]   (--figures also rewrites docs/figures/sim-*.png)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
./target/release/stereopilot sim --suite --json "$tmp/suite.json" --plot "$tmp/plots" >/dev/null
if [ "${1:-}" = "--figures" ]; then
  for w in blank-wall kitchen office white-on-white dim-white; do cp "$tmp/plots/$w.png" "docs/figures/sim-$w.png"; done
fi
# The same run natively and under qemu-x86_64 (every frame 10 to 30 times slower): the loop
# runs on simulated time, so the JSON must be identical.
if command -v qemu-x86_64 >/dev/null; then
  ./target/release/stereopilot sim --world blank-wall --seconds 2 --json "$tmp/native.json" 2>/dev/null >/dev/null
  qemu-x86_64 ./target/release/stereopilot sim --world blank-wall --seconds 2 --json "$tmp/qemu.json" 2>/dev/null >/dev/null
  if ! cmp -s "$tmp/native.json" "$tmp/qemu.json"; then
    echo "FAIL: sim under qemu-x86_64 differs from the native run:" >&2
    diff "$tmp/native.json" "$tmp/qemu.json" >&2 || true
    exit 1
  fi
  echo "sim under qemu-x86_64: the same JSON as natively ($(grep -o '"distance_m": [0-9.]*' "$tmp/native.json"))"
else
  echo "SKIPPED: qemu-x86_64 is not installed (scripts/install-deps.sh installs qemu-user)"
fi
python3 - "$tmp/suite.json" <<'PY'
import json, sys
rows = json.load(open(sys.argv[1]))
by = {(r["world"], r["policy"]): r for r in rows}
worlds = list(dict.fromkeys(r["world"] for r in rows))
policies = ["seed", "no-memory", "default", "oracle"]
print("| world | " + " | ".join(f"{p}: collisions / m / clearance" for p in policies) + " |")
print("|---|" + "---|" * len(policies))
for w in worlds:
    cells = []
    for p in policies:
        r = by[(w, p)]
        cells.append(f"{r['collisions']} / {r['distance_m']:.1f} / {r['min_clearance_m']:.2f}")
    print(f"| {w} | " + " | ".join(cells) + " |")
failures = []
for w in worlds:
    d, o = by[(w, "default")], by[(w, "oracle")]
    if d["collisions"]:
        failures.append(f"{w}: default collided {d['collisions']} time(s)")
    share = d["distance_m"] / o["distance_m"]
    if share < 0.8:
        failures.append(f"{w}: default drove {d['distance_m']:.2f} m, {share:.0%} of the oracle's {o['distance_m']:.2f} m (under 80%)")
if by[("blank-wall", "seed")]["collisions"] == 0:
    failures.append("blank-wall: the seed policy no longer runs into the textureless wall")
for f in failures:
    print("FAIL:", f, file=sys.stderr)
sys.exit(1 if failures else 0)
PY
