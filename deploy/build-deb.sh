#!/usr/bin/env bash
# Build the Debian package with cargo-deb and check what went into it:
# the binaries, the systemd unit, the config as a conffile, the docs.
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
out="$(cargo deb "$@" | tee /dev/stderr)"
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
# The packaged binary must accept the packaged config.
mkdir -p "$work/root"
dpkg-deb -x "$deb" "$work/root"
"$work/root/usr/bin/crane-planner" check-config "$work/root/etc/crane-planner/config.toml"
# The packaged rules load, and their unit tests pass, where promtool exists.
if command -v promtool >/dev/null 2>&1; then
  promtool check rules "$work/root/usr/share/doc/crane-planner/prometheus/crane-planner.rules.yml"
  (cd "$work/root/usr/share/doc/crane-planner/prometheus" && promtool test rules crane-planner.rules.test.yml crane-planner.rules.slow.test.yml)
fi

[ "$fail" = 0 ] || { echo "build-deb: FAIL" >&2; exit 1; }
echo "build-deb: ok: $deb"
