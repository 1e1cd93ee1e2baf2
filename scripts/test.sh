#!/usr/bin/env bash
# Runs the whole test suite on a fresh machine (Rust toolchain, gcc and Python 3.11 only).
# - makes a Python venv (.venv, or $DEXFARM_VENV) with pyarrow, mcap and numpy, which the
#   round-trip tests of the dataset read files with, and mujoco for the cross-check of Q1
#   (scripts/crosscheck_mujoco.py; exported as $DEXFARM_PYTHON), and selenium, which drives
#   Debian's chromium (installed here when run as root) to check the report's HTML page;
# - fails on compiler warnings in our crate;
# - runs every Rust test with cargo-nextest when installed, else cargo test: the farm crate
#   first, then the learning crate (learn/, burn), which is built only here and for training.
# Tests that need ../shared/refdata print "SKIP: …" and pass when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${DEXFARM_VENV:-.venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check pyarrow mcap numpy mujoco==4.1.0 selenium
# a real browser for the report's page (tests/it/farm.rs opens report/index.html in it): Debian's
# chromium and chromium-driver, when we may install packages; the test skips without them
if [ ! -x /usr/bin/chromedriver ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null) \
    || echo "test.sh: could not install chromium; the browser check of the report will be skipped" >&2
fi
export DEXFARM_PYTHON="$PWD/$venv/bin/python"

# build everything once (same profile as the tests) and refuse warnings from our own code
log="$(mktemp)"
cargo build --all-targets --message-format short 2>&1 | tee "$log" | grep -v "^\s*Compiling" || true
cargo build -p dexfarm-learn --all-targets --message-format short 2>&1 | tee -a "$log" | grep -v "^\s*Compiling" || true
if grep -E "^(src|tests|benches|learn/src|learn/tests|learn/benches)/.*warning" "$log" >/dev/null; then
  echo "test.sh: compiler warnings in the crate (see above)" >&2
  exit 1
fi
if grep -qE "^error" "$log"; then
  echo "test.sh: the build failed (see above)" >&2
  exit 1
fi

if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --no-fail-fast
  cargo nextest run --no-fail-fast -p dexfarm-learn
else
  cargo test --no-fail-fast
  cargo test --no-fail-fast -p dexfarm-learn
fi
