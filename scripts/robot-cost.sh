#!/usr/bin/env bash
# What `run` costs on the robot's CPU: its CPU share (of one core; 100% = one core busy) and
# resident memory, at 320x240, over a replay paced at the camera's rate (15 and 30 fps), with
# --preset steer and --preset fast, on one thread and on all cores. The replay is a recording
# of the simulator's room world (bundled), so nothing outside the repository is needed.
#   bash scripts/robot-cost.sh [SECONDS]     (default 20 s of frames per configuration)
# Prints a Markdown table; run it on the board itself for the board's figures.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-20}
[ -x /usr/bin/time ] || { echo "/usr/bin/time is needed (apt-get install time)" >&2; exit 2; }
cargo build --release --quiet
bin=./target/release/stereopilot
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# 30 fps of simulated camera for `seconds`: replays at 15 fps read every frame too (at half
# the rate, so for twice as long: the shares are per second either way).
$bin sim --world room --seconds "$seconds" --fps 30 --record "$tmp/rec" >/dev/null 2>&1
cores=$(nproc)
echo "CPU: $(lscpu | sed -n 's/^Model name: *//p' | head -1), $cores cores"
echo
echo "| preset | fps | threads | CPU share (of one core) | resident memory | frames |"
echo "|---|---|---|---|---|---|"
for preset in steer fast; do
  for fps in 15 30; do
    for threads in 1 "$cores"; do
      # shellcheck disable=SC2086
      /usr/bin/time -f '%P %M' -o "$tmp/time" $bin run --replay "$tmp/rec" --motor dry-run \
        --pace "$fps" --preset "$preset" --threads "$threads" --quiet >/dev/null 2>"$tmp/err" ||
        { cat "$tmp/err" >&2; exit 1; }
      read -r cpu rss <"$tmp/time"
      pairs=$(sed -n 's/.*: \([0-9]*\) pairs in.*/\1/p' "$tmp/err" | tail -1)
      echo "| $preset | $fps | $threads | $cpu | $((rss / 1024)) MiB | $pairs |"
    done
  done
done
