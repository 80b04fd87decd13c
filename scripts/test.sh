#!/usr/bin/env bash
# Runs every check CI runs, on a fresh machine: installs what the tests need (Debian packages, a
# project-local Python venv), then formatting, lints and all tests. Usage: scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
# Each step says when it starts (seconds since this script began), so a slow CI run shows where.
step() { echo "== $* [${SECONDS} s]"; }

# --- system packages the tests need (peers for protocol tests) -------------------------------------
# Debian packages whose programs the tests run as real peers.
need_apt=()
need_apt+=(nec2c)  # antenna: runs the NEC-2 decks `foxhunt moxon --nec` writes
# radio: GNU Radio's osmosdr rtl_tcp source, the real client for `rtltcp-serve` (tests/radio_gnuradio.rs);
# about 180 packages, 2.5 min to install on a fresh machine.
need_apt+=(gr-osmosdr gnuradio)
# dash: the live map's end-to-end test opens the page in headless Chromium (tests/dash_browser.rs).
need_apt+=(chromium)
# the service: systemd-analyze verifies deploy/foxhunt.service (tests/service_unit.rs).
need_apt+=(systemd)
# Install only what is missing, so a second run (or a machine that has them) skips apt entirely.
missing_apt=()
for pkg in "${need_apt[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing_apt+=("$pkg")
done
need_apt=("${missing_apt[@]+"${missing_apt[@]}"}")
if [ "${#need_apt[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    step "apt-get install ${need_apt[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
  else
    echo "scripts/test.sh: need root to install: ${need_apt[*]}" >&2
    exit 1
  fi
fi

# --- Python peers, in a project-local venv: pymavlink plays an ArduCopter / PX4 in the MAVLink tests.
# Pinned so a new pymavlink release cannot change what the tests talk to.
venv=.venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
# Install when the requirements changed since the last install (a stamp in the venv), so an existing
# checkout picks up a newly added peer too.
if ! cmp -s scripts/requirements-test.txt "$venv/requirements-installed.txt"; then
  step "pip install -r scripts/requirements-test.txt"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r scripts/requirements-test.txt
  cp scripts/requirements-test.txt "$venv/requirements-installed.txt"
fi
# The tests find their Python here; under CI=true a test whose peer is missing fails instead of skipping.
export FOXHUNT_PYTHON="$PWD/$venv/bin/python"

# A fresh CI clone builds everything once: incremental compilation's caches would only cost time there.
if [ "${CI:-}" = true ]; then
  export CARGO_INCREMENTAL=0
fi

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "aarch64 cross-build (the companion computers: Raspberry Pi, ODROID, Jetson)"
scripts/cross-aarch64.sh

step "doc tests"
# nextest does not run doc tests; run them first so the test runner's summary ends the output.
cargo test --workspace --locked --doc

step "tests"
if command -v cargo-nextest >/dev/null 2>&1; then
  cargo nextest run --workspace --locked --no-fail-fast
else
  cargo test --workspace --locked --no-fail-fast
fi
step "all checks passed"
