#!/usr/bin/env bash
# Instructions per frame for each method, counted by callgrind: repeatable where wall-clock
# times are not. A frame's count is (count with 3 frames - count with 1 frame) / 2, so image
# loading and start-up cancel out.
#   bash scripts/instructions.sh LEFT.png RIGHT.png   (e.g. a 320x240 pair, 64 disparities)
set -euo pipefail
cd "$(dirname "$0")/.."
left=$1 right=$2
command -v valgrind >/dev/null || { echo "valgrind is not installed" >&2; exit 2; }
# The binary: $STEREOPILOT if set, else a fresh release build in $CARGO_TARGET_DIR (or target).
bin=${STEREOPILOT:-}
if [ -z "$bin" ]; then
  cargo build --release --quiet
  bin="${CARGO_TARGET_DIR:-target}/release/stereopilot"
fi
methods=("--cost sad --window 5" "--cost sad --window 21" "--cost sad --window 9" "--cost census --census 5x5" "--mode grid --cost sad" "--preset fast" "--preset balanced" "--mode sgm --window 1 --paths 4" "--preset quality")
count() {
  # shellcheck disable=SC2086
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" bench "$left" "$right" \
    --max-disp 64 --repeat "$1" $2 2>&1 | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
echo "| method | instructions per frame |"
echo "|---|---|"
for m in "${methods[@]}"; do
  one=$(count 1 "$m")
  three=$(count 3 "$m")
  echo "| \`$m\` | $(( (three - one) / 2 )) |"
done
