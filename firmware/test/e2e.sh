#!/usr/bin/env bash
# e2e.sh SIM ELF ORDER - the host's real serial path into the simulated firmware:
#
#   pty_send (motor::SerialSink + Keepalive) -> socat pty pair -> sim bridge -> firmware ELF
#
# pty_send sets each command in PAIRS for 250 ms (so keepalive resends happen too) and
# stops on shutdown; the bridge checks that the firmware's pins and PWM step through
# PAIRS and then stop. ORDER is the nibble order both ends use (the ELF must be built
# with the same NIBBLE_ORDER).
set -euo pipefail
sim=$1 elf=$2 order=$3
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
pairs=(7,7 -8,7 3,-3 0,5 -4,-4 6,0)

command -v socat >/dev/null || { echo "e2e: socat is not installed (scripts/install-deps.sh)" >&2; exit 1; }

work=$(mktemp -d)
socat_pid='' bridge_pid=''
cleanup() {
  [ -n "$bridge_pid" ] && kill "$bridge_pid" 2>/dev/null || true
  [ -n "$socat_pid" ] && kill "$socat_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

# Build first, so compiling does not eat into the bridge's wait.
(cd "$root" && cargo build -q -p motor --example pty_send)

socat -d -d pty,raw,echo=0 pty,raw,echo=0 2>"$work/socat.log" &
socat_pid=$!
ptys=()
for _ in $(seq 100); do
  mapfile -t ptys < <(sed -n 's/.*PTY is \(.*\)$/\1/p' "$work/socat.log")
  [ ${#ptys[@]} -ge 2 ] && break
  sleep 0.1
done
[ ${#ptys[@]} -ge 2 ] || { echo "e2e: socat gave no pty pair:" >&2; cat "$work/socat.log" >&2; exit 1; }

"$sim" bridge "$elf" "${ptys[1]}" "${pairs[@]}" 0,0 >"$work/bridge.log" 2>&1 &
bridge_pid=$!
for _ in $(seq 100); do
  grep -q '^ready$' "$work/bridge.log" && break
  kill -0 "$bridge_pid" 2>/dev/null || break
  sleep 0.1
done

status=0
(cd "$root" && cargo run -q -p motor --example pty_send -- "${ptys[0]}" 9600 "$order" 250 "${pairs[@]}") || status=$?
# Every byte is written by now; give the bridge a moment to apply the last ones.
for _ in $(seq 100); do
  kill -0 "$bridge_pid" 2>/dev/null || break
  sleep 0.1
done
if kill -0 "$bridge_pid" 2>/dev/null; then
  echo "e2e: the firmware never reached the expected states" >&2
  status=1
else
  wait "$bridge_pid" || status=$?
  bridge_pid=''
fi
cat "$work/bridge.log"
if [ "$status" -ne 0 ]; then
  echo "e2e ($order): FAILED" >&2
fi
exit "$status"
