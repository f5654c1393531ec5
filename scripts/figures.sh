#!/usr/bin/env bash
# Regenerates every picture in docs/figures.
#   bash scripts/figures.sh [SCENES_ROOT]   (default ../shared/data/middlebury; Teddy comes from there)
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:-../shared/data/middlebury}
cargo build --release --quiet --examples
cargo run --release --quiet --example figures -- data/tsukuba "$root/Teddy"
bin=./target/release/stereopilot
for scene in tsukuba teddy; do
  dir=data/tsukuba
  [ "$scene" = teddy ] && dir="$root/Teddy"
  ndisp=$(sed -n 's/^ndisp=//p' "$dir/calib.txt")
  m() { "$bin" disparity "$dir/im0.png" "$dir/im1.png" --max-disp "$ndisp" --color -o "docs/figures/$scene-$1.png" "${@:2}"; }
  m sad3 --cost sad --window 3
  m sad21 --cost sad --window 21
  m census --preset balanced
  m zncc --preset balanced --cost zncc --prefilter xsobel
  m sgm --preset quality
done
