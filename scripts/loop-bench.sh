#!/usr/bin/env bash
# What the run loop adds beyond matching, at QVGA: replays N copies of a scene scaled to
# 320x240 through `stereopilot run` as fast as possible, once to the dry-run sink and once
# to a real pty (socat), and once to the dry-run sink with the phone remote on and a client
# reading its three views, and once with the Foxglove tap on (--mcap, then --mcap and
# --foxglove), and prints run's closing line (median matching ms, loop overhead
# ms = delivery to byte written minus matching, latency ms).
#   bash scripts/loop-bench.sh [SCENE_DIR] [PAIRS] [method flags...]
# STEREOPILOT=path/to/binary uses that build instead of building the release one.
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-../shared/data/middlebury/Teddy}
n=${2:-200}
shift $(( $# > 2 ? 2 : $# )) || true
flags=("$@")
[ ${#flags[@]} -gt 0 ] || flags=(--preset balanced)
command -v ffmpeg >/dev/null || { echo "ffmpeg is not installed" >&2; exit 2; }
if [ -z "${STEREOPILOT:-}" ]; then
  cargo build --release --quiet
  STEREOPILOT=./target/release/stereopilot
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"; [ -n "${socat_pid:-}" ] && kill "$socat_pid" 2>/dev/null; kill $(jobs -p) 2>/dev/null || true' EXIT
mkdir -p "$tmp/seq/left" "$tmp/seq/right"
ffmpeg -loglevel error -i "$scene/im0.png" -vf scale=320:240 -pix_fmt gray "$tmp/l.png"
ffmpeg -loglevel error -i "$scene/im1.png" -vf scale=320:240 -pix_fmt gray "$tmp/r.png"
for i in $(seq -w 1 "$n"); do
  ln "$tmp/l.png" "$tmp/seq/left/$i.png"
  ln "$tmp/r.png" "$tmp/seq/right/$i.png"
done
echo "dry-run sink, ${flags[*]}:"
"$STEREOPILOT" run --replay "$tmp/seq" --motor dry-run --pace fastest --quiet \
  --max-disp 64 "${flags[@]}" 2>&1 >/dev/null | grep finished
if command -v socat >/dev/null; then
  socat -d -d pty,raw,echo=0,link="$tmp/a" pty,raw,echo=0,link="$tmp/b" 2>/dev/null &
  socat_pid=$!
  for _ in $(seq 50); do [ -e "$tmp/b" ] && break; sleep 0.1; done
  cat "$tmp/b" >/dev/null 2>&1 &
  echo "pty sink (socat), ${flags[*]}:"
  "$STEREOPILOT" run --replay "$tmp/seq" --motor "$tmp/a" --pace fastest --quiet \
    --max-disp 64 "${flags[@]}" 2>&1 | grep finished
fi
if command -v curl >/dev/null; then
  port=$((20000 + RANDOM % 20000))
  token=loopbench$RANDOM$RANDOM
  (
    for _ in $(seq 100); do
      curl -sk -o /dev/null "https://127.0.0.1:$port/?token=$token" && break
      sleep 0.05
    done
    for v in left right disparity; do
      curl -sk -o /dev/null "https://127.0.0.1:$port/stream/$v.mjpg?token=$token" &
    done
    wait
  ) &
  echo "dry-run sink with the remote on and a client reading its views, ${flags[*]}:"
  # (Its certificate goes to a throwaway config folder.)
  XDG_CONFIG_HOME="$tmp/config" "$STEREOPILOT" run --replay "$tmp/seq" --motor dry-run \
    --pace fastest --quiet --max-disp 64 --remote "127.0.0.1:$port" --remote-token "$token" \
    "${flags[@]}" 2>&1 >/dev/null | grep finished
fi
echo "dry-run sink with --mcap (every channel recorded), ${flags[*]}:"
"$STEREOPILOT" run --replay "$tmp/seq" --motor dry-run --pace fastest --quiet \
  --max-disp 64 --mcap "$tmp/a.mcap" "${flags[@]}" 2>&1 >/dev/null | grep -E "finished|foxglove: [0-9]"
echo "  ($(du -k "$tmp/a.mcap" | cut -f1) KiB for $n pairs)"
port=$((20000 + RANDOM % 20000))
client=none
if [ -x .venv/bin/python ] && .venv/bin/python -c "import websockets" 2>/dev/null; then
  .venv/bin/python tools/foxglove_subscribe.py "ws://127.0.0.1:$port" &
  sub_pid=$!
  client="a client subscribed to every channel"
fi
echo "dry-run sink with --mcap and --foxglove ($client), ${flags[*]}:"
"$STEREOPILOT" run --replay "$tmp/seq" --motor dry-run --pace fastest --quiet \
  --max-disp 64 --mcap "$tmp/b.mcap" --foxglove "127.0.0.1:$port" "${flags[@]}" 2>&1 >/dev/null |
  grep -E "finished|foxglove: [0-9]"
[ -n "${sub_pid:-}" ] && wait "$sub_pid"
true
