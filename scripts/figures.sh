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
# White on white (README, Plain white rooms): the 31st frame of a simulated run, its maps
# and what the floor detector makes of it.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" sim --world white-on-white --seconds 4 --record "$tmp/wr" >/dev/null 2>&1
left=$tmp/wr/pairs/000030-left.png
right=$tmp/wr/pairs/000030-right.png
cp "$left" docs/figures/white-on-white-left.png
"$bin" disparity "$left" "$right" --preset steer --color -o docs/figures/white-on-white-steer.png
"$bin" disparity "$left" "$right" --preset steer --segments --color -o docs/figures/white-on-white-steer-segments.png
./target/release/examples/floor_view "$tmp/wr" 30 docs/figures/white-on-white-floor.png
