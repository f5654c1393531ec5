#!/usr/bin/env bash
# Regenerates the results table in README.md: every cost x window x mode on the shared
# Middlebury scenes, printed as Markdown.
#   bash scripts/results.sh [SCENES_ROOT]   (default ../shared/data/middlebury)
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:-../shared/data/middlebury}
cargo build --release --quiet
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for mode in dense grid; do
  for cost in sad ssd; do
    for win in 3 9 21; do
      ./target/release/stereopilot eval "$root"/*/ --mode "$mode" --cost "$cost" --window "$win" \
        --json "$tmp/$mode-$cost-$win.json" >/dev/null
    done
  done
done
python3 - "$tmp" <<'PY'
import json, sys, pathlib
rows = []
print("| method | bad-0.5 | bad-1 | bad-2 | bad-4 | bad-2 (all) | avg err px | density % | ms/scene |")
print("|---|---|---|---|---|---|---|---|---|")
for mode in ("dense", "grid"):
    for cost in ("sad", "ssd"):
        for win in (3, 9, 21):
            r = json.loads((pathlib.Path(sys.argv[1]) / f"{mode}-{cost}-{win}.json").read_text())
            m = r["mean"]
            b = m["bad_nonocc"]
            print(f"| {r['method']} | {b[0]:.1f} | {b[1]:.1f} | {b[2]:.1f} | {b[3]:.1f} | "
                  f"{m['bad_all'][2]:.1f} | {m['avg_err']:.2f} | {m['density']:.1f} | {r['mean_ms']:.1f} |")
PY
