#!/usr/bin/env bash
# Build the Debian package with cargo-deb and check what went into it:
# the binaries (stripped, at most MAX_BIN_MB), their debug symbols in the separate
# crane-planner-dbgsym .ddeb (by build id), the systemd units, the config as a
# conffile, the docs, the Prometheus rules and Grafana dashboards.
# Usage: deploy/build-deb.sh [--install-cargo-deb] [extra cargo-deb args...]
#   --install-cargo-deb   run `cargo install cargo-deb --locked` when it is missing
# Prints the path of the .deb and its `dpkg-deb -c` listing; exits non-zero when a
# required file is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

install=0
if [ "${1:-}" = "--install-cargo-deb" ]; then install=1; shift; fi

if ! cargo deb --version >/dev/null 2>&1; then
  if [ "$install" = 1 ]; then
    cargo install cargo-deb --locked
  else
    echo "build-deb: cargo-deb is not installed; run: cargo install cargo-deb --locked" >&2
    echo "           (or: deploy/build-deb.sh --install-cargo-deb)" >&2
    exit 2
  fi
fi
command -v dpkg-deb >/dev/null 2>&1 || { echo "build-deb: dpkg-deb not found" >&2; exit 2; }

# cargo deb builds this package (the daemon); crane-sim, packaged beside it, is
# another member of the workspace.
echo "== cargo build --release -p crane-sim"
cargo build --release --locked -p crane-sim

echo "== cargo deb ($(cargo deb --version))"
# Shown as it runs and kept for the paths it prints. (Not `tee /dev/stderr`: reopening
# /dev/stderr truncates a log file that stderr is redirected to, e.g. CI's.)
deb_out="$(mktemp)"
cargo deb "$@" | tee "$deb_out"
out="$(cat "$deb_out")"
rm -f "$deb_out"
deb="$(printf '%s\n' "$out" | grep -E '\.deb$' | tail -n 1)"
[ -f "$deb" ] || { echo "build-deb: cargo deb printed no .deb path" >&2; exit 1; }

echo "== $deb"
dpkg-deb --info "$deb" | sed -n '/Package:/,$p'
echo "== contents (dpkg-deb -c)"
listing="$(dpkg-deb -c "$deb")"
printf '%s\n' "$listing"

fail=0
need() { # need <description> <path in the package, without the leading ./>
  if grep -qE "[[:space:]]\./$2\$" <<<"$listing"; then
    echo "ok: $1 ($2)"
  else
    echo "MISSING: $1 ($2)" >&2; fail=1
  fi
}
need "daemon binary" "usr/bin/crane-planner"
need "simulator binary" "usr/bin/crane-sim"
need "systemd unit" "(usr/)?lib/systemd/system/crane-planner\.service"
need "config" "etc/crane-planner/config\.toml"
need "PLC guide" "usr/share/doc/crane-planner/PLC\.md"
need "README" "usr/share/doc/crane-planner/README\.md"
need "learning reference" "usr/share/doc/crane-planner/LEARNING\.md"
need "S7 block reference" "usr/share/doc/crane-planner/S7\.md"
need "TLS set-up" "usr/share/doc/crane-planner/SECURITY\.md"
need "results" "usr/share/doc/crane-planner/RESULTS\.md"
need "reliability" "usr/share/doc/crane-planner/RELIABILITY\.md"
need "S7 SCL source" "usr/share/doc/crane-planner/s7/CranePlannerLink\.scl"
need "results figure" "usr/share/doc/crane-planner/img/profiles_8m\.png"
need "real-time drop-in" "usr/share/doc/crane-planner/realtime\.conf"
need "per-crane template unit" "(usr/)?lib/systemd/system/crane-planner@\.service"
need "operations guide (runbooks)" "usr/share/doc/crane-planner/OPERATIONS\.md"
need "Prometheus rules" "usr/share/doc/crane-planner/prometheus/crane-planner\.rules\.yml"
need "Prometheus rule tests" "usr/share/doc/crane-planner/prometheus/crane-planner\.rules\.test\.yml"
need "Prometheus rule tests (hour-long)" "usr/share/doc/crane-planner/prometheus/crane-planner\.rules\.slow\.test\.yml"
need "fleet dashboard" "usr/share/doc/crane-planner/grafana/crane-fleet\.json"
need "crane dashboard" "usr/share/doc/crane-planner/grafana/crane\.json"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
dpkg-deb --control "$deb" "$work"
if grep -qx "/etc/crane-planner/config.toml" "$work/conffiles" 2>/dev/null; then
  echo "ok: conffile /etc/crane-planner/config.toml (kept on upgrade)"
else
  echo "MISSING: /etc/crane-planner/config.toml in DEBIAN/conffiles" >&2; fail=1
fi
if grep -q "deb-systemd-helper" "$work/postinst" 2>/dev/null; then
  echo "ok: postinst registers the unit (deb-systemd-helper)"
else
  echo "MISSING: systemd handling in postinst" >&2; fail=1
fi
# Stripped binaries, their symbols in the -dbgsym package under their build id.
MAX_BIN_MB=8
ddeb="$(printf '%s\n' "$out" | grep -E 'dbgsym.*\.ddeb$' | tail -n 1)"
if [ -z "$ddeb" ]; then
  ddeb="$(ls "$(dirname "$deb")"/crane-planner-dbgsym_*.ddeb 2>/dev/null | tail -n 1 || true)"
fi
if [ -f "$ddeb" ]; then
  echo "== $ddeb"
  dbg_listing="$(dpkg-deb -c "$ddeb")"
  printf '%s\n' "$dbg_listing"
else
  echo "MISSING: the -dbgsym package (.ddeb) beside $deb" >&2; fail=1; dbg_listing=""
fi
mkdir -p "$work/root"
dpkg-deb -x "$deb" "$work/root"
for b in crane-planner crane-sim; do
  f="$work/root/usr/bin/$b"
  bytes="$(stat -c %s "$f")"
  mb="$(awk -v b="$bytes" 'BEGIN { printf "%.1f", b / 1048576 }')"
  if readelf -S "$f" | grep -qE '\.(debug_info|debug_line|symtab)'; then
    echo "NOT STRIPPED: usr/bin/$b ($mb MB) still has debug sections or a symbol table" >&2; fail=1
  elif awk -v b="$bytes" -v m="$MAX_BIN_MB" 'BEGIN { exit !(b > m * 1048576) }'; then
    echo "TOO BIG: usr/bin/$b $mb MB > $MAX_BIN_MB MB" >&2; fail=1
  else
    echo "ok: usr/bin/$b stripped, $mb MB"
  fi
  id="$(readelf -n "$f" | sed -n 's/.*Build ID: *\([0-9a-f]*\).*/\1/p')"
  if [ -n "$id" ] && grep -qE "[[:space:]]\./usr/lib/debug/\.build-id/${id:0:2}/${id:2}\.debug\$" <<<"$dbg_listing"; then
    echo "ok: symbols of usr/bin/$b in the dbgsym package (build id $id)"
  else
    echo "MISSING: symbols of usr/bin/$b (build id ${id:-none}) in the dbgsym package" >&2; fail=1
  fi
done

# The packaged binary must accept the packaged config.
"$work/root/usr/bin/crane-planner" check-config "$work/root/etc/crane-planner/config.toml"
# The packaged rules load, and their unit tests pass, where promtool exists.
if command -v promtool >/dev/null 2>&1; then
  promtool check rules "$work/root/usr/share/doc/crane-planner/prometheus/crane-planner.rules.yml"
  (cd "$work/root/usr/share/doc/crane-planner/prometheus" && promtool test rules crane-planner.rules.test.yml crane-planner.rules.slow.test.yml)
fi

[ "$fail" = 0 ] || { echo "build-deb: FAIL" >&2; exit 1; }
echo "build-deb: ok: $deb"
