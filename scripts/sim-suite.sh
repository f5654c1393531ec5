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
  for w in blank-wall kitchen office; do cp "$tmp/plots/$w.png" "docs/figures/sim-$w.png"; done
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
    if d["distance_m"] < 0.8 * o["distance_m"]:
        failures.append(f"{w}: default drove {d['distance_m']:.2f} m, under 80% of the oracle's {o['distance_m']:.2f} m")
if by[("blank-wall", "seed")]["collisions"] == 0:
    failures.append("blank-wall: the seed policy no longer runs into the textureless wall")
for f in failures:
    print("FAIL:", f, file=sys.stderr)
sys.exit(1 if failures else 0)
PY
