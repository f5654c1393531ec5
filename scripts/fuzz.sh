#!/usr/bin/env bash
# Fuzzing (fuzz/README.md): replays the inputs kept under fuzz/regressions/, then runs every
# target in fuzz/ for SECONDS_PER_TARGET (default 20), as many at once as there are cores,
# from corpora seeded with the project's real files. Prints each target's time and
# executions; fails on any crash, timeout or out-of-memory. The long run:
#   bash scripts/fuzz.sh 300
# The product stays on stable: only this script uses the nightly toolchain (cargo-fuzz needs
# it for the sanitizer and coverage flags).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-20}
jobs=${FUZZ_JOBS:-$(nproc)}
CARGO_FUZZ_VERSION=0.13.2
targets=(image pfm calib_txt calib_yaml recording world motor method)
# Inputs longer than this are cut: the large real seeds (a 174 KB PNG, a 442 KB PFM, 11 KB of
# protocol vectors) are still read, but mutating them whole would spend the time on bytes
# that only repeat what the first few kilobytes exercise.
declare -A max_len=([image]=32768 [pfm]=8192 [motor]=2048)

if ! cargo +nightly --version > /dev/null 2>&1; then
  echo "fuzz: needs the nightly toolchain (cargo +nightly), which only fuzzing uses" >&2
  exit 1
fi
if ! cargo +nightly fuzz --version 2>/dev/null | grep -qF "$CARGO_FUZZ_VERSION"; then
  # Only the tool's own speed is at stake, so an unoptimised build: half the install time.
  cargo +nightly install cargo-fuzz --version "$CARGO_FUZZ_VERSION" --locked --debug
fi

# Corpora: the real files, copied in at run time (fuzz/corpus/ is not in git and keeps what
# earlier runs found), plus the small hand-made seeds under fuzz/seeds/.
seed() { # target, files...
  local dir=fuzz/corpus/$1
  shift
  mkdir -p "$dir"
  for f in "$@"; do
    cp "$f" "$dir/seed-$(basename "$(dirname "$f")")-$(basename "$f")"
  done
}
seed image data/tsukuba/*.png fuzz/seeds/image/*
seed pfm data/tsukuba/disp0GT.pfm fuzz/seeds/pfm/*
seed calib_txt data/tsukuba/calib.txt
seed calib_yaml crates/camera/tests/fixtures/*.yaml
fixtures=crates/camera/tests/fixtures
cat "$fixtures/ros_left.yaml" <(printf '\0') "$fixtures/ros_right.yaml" \
  > fuzz/corpus/calib_yaml/seed-ros-pair
mkdir -p fuzz/corpus/recording
for png in data/tsukuba/mask0nocc.png fuzz/seeds/recording/tiny.png; do
  cat fuzz/seeds/recording/frames.csv <(printf '\0') fuzz/seeds/recording/settings.json \
    <(printf '\0') "$png" > "fuzz/corpus/recording/seed-$(basename "$png" .png)"
done
seed world crates/sim/worlds/*.toml
seed motor docs/protocol-vectors.csv
seed method fuzz/seeds/method/*

built=$SECONDS
cargo +nightly fuzz build
echo "fuzz: built the ${#targets[@]} targets in $((SECONDS - built)) s"
bin=fuzz/target/$(rustc +nightly -vV | sed -n 's/^host: //p')/release
flags=(-rss_limit_mb=2048 -timeout=10)

logs=fuzz/logs
mkdir -p "$logs"
status=0
for t in "${targets[@]}"; do
  inputs=(fuzz/regressions/"$t"/*)
  [ -e "${inputs[0]}" ] || continue
  if "$bin/$t" "${flags[@]}" "${inputs[@]}" > "$logs/$t-regressions.log" 2>&1; then
    echo "fuzz: $t: ${#inputs[@]} kept input(s) pass"
  else
    tail -n 40 "$logs/$t-regressions.log"
    echo "fuzz: $t: a kept input under fuzz/regressions/$t/ fails again"
    status=1
  fi
done

run() { # target
  local t=$1 extra=()
  [ -f "fuzz/dicts/$t.dict" ] && extra+=("-dict=fuzz/dicts/$t.dict")
  [ -n "${max_len[$t]:-}" ] && extra+=("-max_len=${max_len[$t]}")
  mkdir -p "fuzz/artifacts/$t"
  "$bin/$t" "${flags[@]}" "${extra[@]}" -max_total_time="$seconds" -print_final_stats=1 \
    -artifact_prefix="fuzz/artifacts/$t/" "fuzz/corpus/$t" > "$logs/$t.log" 2>&1
}
declare -A running=() failed=()
wait_running() {
  for t in "${!running[@]}"; do
    wait "${running[$t]}" || failed[$t]=1
  done
  running=()
}
for t in "${targets[@]}"; do
  run "$t" &
  running[$t]=$!
  [ "${#running[@]}" -lt "$jobs" ] || wait_running
done
wait_running

for t in "${targets[@]}"; do
  log=$logs/$t.log
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
  time=$(sed -n 's/^Done [0-9]* runs in \([0-9]*\) second.*/\1/p' "$log" | tail -n 1)
  if [ -n "${failed[$t]:-}" ]; then
    grep -A 30 -m 1 -E '^==[0-9]+==|panicked at|ERROR: libFuzzer' "$log" || tail -n 40 "$log"
    echo "fuzz: $t: FOUND A CRASH; the input is in fuzz/artifacts/$t/, the log in $log"
    status=1
  else
    echo "fuzz: $t: ${time:-?} s, ${execs:-?} executions (${rate:-?}/s), nothing found"
  fi
done
echo "fuzz: the whole step took $SECONDS s"
exit $status
