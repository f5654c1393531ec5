#!/usr/bin/env bash
# The speed-up of matching on N threads (default 2) over one, for every mode and preset, on
# a Middlebury scene (the left and right views at full size, 64 disparities): `stereopilot
# bench` runs each setting on 1 and on N threads in turn, ROUNDS times over, so that noise
# from other work on the machine hits both; each run is the median of REPEAT frames after a
# warm-up. Prints a Markdown table of the medians of those medians, the median of each
# round's own ratio (its two runs, seconds apart, see the same machine more often than runs
# minutes apart), the ratio of the fastest frames (what two free cores give), the CPU and
# the load average.
#   bash scripts/threads-bench.sh [SCENE_DIR] [ROUNDS] [REPEAT]   (THREADS=4 for 4 threads;
#   STEREOPILOT=path/to/stereopilot to time that binary instead of a fresh release build)
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-../shared/data/middlebury/Teddy}
rounds=${2:-5}
repeat=${3:-20}
n=${THREADS:-2}
bin=${STEREOPILOT:-}
if [ -z "$bin" ]; then
  cargo build --release --quiet -p stereopilot
  bin="${CARGO_TARGET_DIR:-target}/release/stereopilot"
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
settings=(
  "dense SAD 9x9|--mode dense"
  "grid SAD 9x9|--mode grid"
  "SGM census 9x7, 4 paths|--mode sgm --paths 4"
  "SGM census 9x7, 8 paths|--mode sgm --paths 8"
  "preset fast|--preset fast"
  "preset balanced|--preset balanced"
  "preset quality|--preset quality"
  "preset steer|--preset steer"
  "preset planes|--preset planes"
)
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
for r in $(seq "$rounds"); do
  for i in "${!settings[@]}"; do
    read -r -a flags <<<"${settings[$i]#*|}"
    for t in 1 "$n"; do
      "$bin" bench "$scene/im0.png" "$scene/im1.png" --max-disp 64 \
        --repeat "$repeat" --threads "$t" --json "$tmp/$i-$t-$r.json" "${flags[@]}" >/dev/null
    done
  done
done
names=$(printf '%s\n' "${settings[@]}" | cut -d'|' -f1)
python3 - "$tmp" "$rounds" "$n" <<PY
import json, statistics, sys
tmp, rounds, n = sys.argv[1], int(sys.argv[2]), sys.argv[3]
names = """$names""".splitlines()
print(f"| mode | ms, 1 thread | ms, {n} threads | speed-up | median of the rounds' speed-ups | speed-up of the fastest frames |")
print("|---|---:|---:|---:|---:|---:|")
for i, name in enumerate(names):
    runs = {t: [json.load(open(f"{tmp}/{i}-{t}-{r}.json")) for r in range(1, rounds + 1)] for t in ("1", n)}
    med = {t: statistics.median(j["median_ms"] for j in runs[t]) for t in runs}
    low = {t: min(j["min_ms"] for j in runs[t]) for t in runs}
    per = statistics.median(a["median_ms"] / b["median_ms"] for a, b in zip(runs["1"], runs[n]))
    print(f"| {name} | {med['1']:.2f} | {med[n]:.2f} | {med['1'] / med[n]:.2f}x | {per:.2f}x | {low['1'] / low[n]:.2f}x |")
PY
j=$(ls "$tmp"/0-1-1.json)
python3 -c "import json,sys; j=json.load(open('$j')); print(f\"{j['width']}x{j['height']}, disparities {j['min_disp']}..{j['max_disp']}, $rounds rounds of $repeat frames, $scene\")"
echo "CPU: $(lscpu | grep 'Model name' | sed 's/.*: *//'), $(nproc) cores; load average before: $load_before, after: $(cut -d' ' -f1-3 /proc/loadavg)"
