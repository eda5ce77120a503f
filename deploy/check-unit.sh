#!/usr/bin/env bash
# Check deploy/crane-planner.service and the per-crane template deploy/crane-planner@.service
# (as the instance crane-planner@bay3-1.service) with systemd's own tools:
#   1. `systemd-analyze verify` on a copy whose ExecStart points at the built binary
#      (verify refuses a unit whose executable does not exist, and /usr/bin/crane-planner
#      is only there once the .deb is installed);
#   2. `systemd-analyze security --offline=true` (both units), printing the exposure figure and
#      failing above MAX_EXPOSURE (1.5) for the unit as shipped, and above
#      MAX_EXPOSURE_REALTIME (1.5) with the real-time drop-in deploy/realtime.conf
#      applied: it allows exactly what SCHED_FIFO and pinning need (two @resources
#      syscalls, +0.2; RestrictRealtime=no, +0.1) and takes 0.1 back with an IP
#      address allow list (loopback, link-local, private ranges).
# Skips with exit 0 where systemd-analyze is missing (bare CI containers, macOS).
# Usage: deploy/check-unit.sh [path/to/crane-planner]   (default: ${CARGO_TARGET_DIR:-target}/{release,debug})
set -euo pipefail
cd "$(dirname "$0")/.."

UNIT=deploy/crane-planner.service
TEMPLATE=deploy/crane-planner@.service
INSTANCE=crane-planner@bay3-1.service
MAX_EXPOSURE=1.5
MAX_EXPOSURE_REALTIME=1.5
DROPIN=deploy/realtime.conf

if ! command -v systemd-analyze >/dev/null 2>&1; then
  echo "check-unit: systemd-analyze not found, skipping the unit checks"
  exit 0
fi

bin="${1:-${CRANE_PLANNER_BIN:-}}"
if [ -z "$bin" ]; then
  for candidate in "${CARGO_TARGET_DIR:-target}"/{release,debug}/crane-planner; do
    if [ -x "$candidate" ]; then bin="$candidate"; break; fi
  done
fi
if [ -z "$bin" ]; then
  echo "check-unit: no built binary found, building target/debug/crane-planner"
  cargo build --quiet --bin crane-planner
  bin="${CARGO_TARGET_DIR:-target}/debug/crane-planner"
fi
bin="$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")"
[ -x "$bin" ] || { echo "check-unit: $bin is not executable" >&2; exit 1; }

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# verify SOURCE NAME: `systemd-analyze verify` on SOURCE copied as NAME (verify derives
# the unit name, its type and a template's %i from the file name), ExecStart -> $bin.
verify() {
mkdir -p "$work/verify"
sed "s#/usr/bin/crane-planner#${bin}#g" "$1" >"$work/verify/$2"
echo "== systemd-analyze verify ($1 as $2, ExecStart -> $bin)"
verify_rc=0
verify_out="$(systemd-analyze verify "$work/verify/$2" 2>&1)" || verify_rc=$?
[ -n "$verify_out" ] && printf '%s\n' "$verify_out"
# verify exits 0 on some warnings (unknown keys, bad values are only "ignoring"):
# any line about our unit is a failure too.
if [ "$verify_rc" -ne 0 ] || grep -qE 'crane-planner(@[^ ]*)?\.service' <<<"$verify_out"; then
  echo "check-unit: FAIL: systemd-analyze verify reported problems ($2)" >&2
  exit 1
fi
echo "verify: ok"
}

verify "$UNIT" crane-planner.service
verify "$TEMPLATE" "$INSTANCE"

# security UNIT_FILE LABEL LIMIT: the exposure figure of UNIT_FILE, failing above LIMIT.
security() {
echo "== systemd-analyze security --offline=true ($2)"
sec_out="$(systemd-analyze security --offline=true "$1" 2>&1)" || true
unknown="$(grep -iE "unknown (key|section)|ignoring" <<<"$sec_out" || true)"
if [ -n "$unknown" ]; then
  printf '%s\n' "$unknown"
  echo "check-unit: FAIL: the security analysis ignored settings" >&2
  exit 1
fi
grep -E '^✗' <<<"$sec_out" || true
figure="$(sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p' <<<"$sec_out")"
if [ -z "$figure" ]; then
  printf '%s\n' "$sec_out"
  echo "check-unit: FAIL: no exposure figure in the output" >&2
  exit 1
fi
echo "exposure: $figure (limit $3)"
if awk -v f="$figure" -v m="$3" 'BEGIN { exit !(f > m) }'; then
  echo "check-unit: FAIL: exposure $figure > $3 ($2)" >&2
  exit 1
fi
}

security "$UNIT" "as shipped" "$MAX_EXPOSURE"
mkdir -p "$work/instance"
cp "$TEMPLATE" "$work/instance/$INSTANCE"
security "$work/instance/$INSTANCE" "$TEMPLATE as $INSTANCE" "$MAX_EXPOSURE"
# The drop-in appended as a second [Service] section: the same as systemd merging it.
mkdir -p "$work/rt"
cat "$UNIT" "$DROPIN" >"$work/rt/crane-planner.service"
security "$work/rt/crane-planner.service" "with $DROPIN" "$MAX_EXPOSURE_REALTIME"
mkdir -p "$work/rt-instance"
cat "$TEMPLATE" "$DROPIN" >"$work/rt-instance/$INSTANCE"
security "$work/rt-instance/$INSTANCE" "$INSTANCE with $DROPIN" "$MAX_EXPOSURE_REALTIME"
echo "check-unit: ok"
