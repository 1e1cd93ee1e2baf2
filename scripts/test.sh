#!/usr/bin/env bash
# Runs the whole test suite on a fresh machine (Rust toolchain, gcc and Python 3.11 only).
# - makes a Python venv (.venv, or $DEXFARM_VENV) with pyarrow, mcap and numpy, which the
#   round-trip tests of the dataset read files with, and mujoco for the cross-check of Q1
#   (scripts/crosscheck_mujoco.py; exported as $DEXFARM_PYTHON), and selenium, which drives
#   Debian's chromium (installed here when run as root) to check the report's HTML page, and
#   the Python package (python/) with torch and datasets;
# - fails when the tree is not as rustfmt formats it, when the farm alone would build a
#   dependency with other features than the workspace (scripts/check_features.sh), or when a
#   module imports one that imports it back or one on a higher layer (scripts/check_imports.py),
#   or when clippy warns (-D warnings, both crates, every target);
# - fails on compiler warnings in our crate;
# - runs every Rust test of both crates (the farm and learn/, burn, which is built only here and
#   for training) with cargo-nextest when installed, else cargo test, in one build: the release
#   profile, so after `cargo run --release` no dependency is compiled again.
# Tests that need ../shared/refdata print "SKIP: …" and pass when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${DEXFARM_VENV:-.venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check pyarrow mcap numpy mujoco==4.1.0 selenium
# the Python package (python/) with its PyTorch and Hugging Face extras, as a user installs it
# (tests/it/python.rs); PyPI's torch brings its CUDA libraries (about 6 GB, 2 minutes here), and
# the test skips its torch checks with a message where it cannot be installed
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check './python[torch,hf]' \
  || "$venv/bin/python" -m pip install --quiet --disable-pip-version-check './python[hf]' \
  || echo "test.sh: could not install the Python package's extras; their checks will be skipped" >&2
# a real browser for the report's page (tests/it/farm.rs opens report/index.html in it): Debian's
# chromium and chromium-driver, when we may install packages; the test skips without them
if [ ! -x /usr/bin/chromedriver ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null) \
    || echo "test.sh: could not install chromium; the browser check of the report will be skipped" >&2
fi
export DEXFARM_PYTHON="$PWD/$venv/bin/python"

# the house's gates, cheap and first: the tree as rustfmt formats it (rustfmt.toml), and the
# farm's dependencies with the workspace's features (one set of compiled dependencies)
cargo fmt --version >/dev/null 2>&1 || rustup component add rustfmt >/dev/null 2>&1 || true
if ! cargo fmt --version >/dev/null 2>&1; then
  echo "test.sh: SKIP the formatting gate: no rustfmt on this toolchain (rustup component add rustfmt)" >&2
elif ! cargo fmt --all --check >/dev/null; then
  echo "test.sh: the tree is not formatted; run cargo fmt --all (the diff: cargo fmt --all --check)" >&2
  exit 1
fi
bash scripts/check_features.sh
# no import circle in either crate and no upward import across the farm's layers
python3 scripts/check_imports.py --quiet
# every read of a dataset column goes through the schema's names (io::col, io::Cols): no column
# looked up by a string of its own outside src/io
if grep -rnE "column_by_name|column_with_name|index_of\(\"" src learn/src --include='*.rs' | grep -v "^src/io/"; then
  echo "test.sh: a Parquet column read by a string name outside src/io (use io::col and io::Cols)" >&2
  exit 1
fi
# a source file over 600 lines says at its top why ("One file (about N lines) …" or "(Over 600 lines: …)")
for f in $(git ls-files '*.rs' 2>/dev/null); do
  if [ "$(wc -l < "$f")" -gt 600 ] && ! head -80 "$f" | grep -qE "One file \(about|Over 600 lines"; then
    echo "test.sh: $f has over 600 lines and does not say at its top why" >&2
    exit 1
  fi
done

# build everything once (both crates in one resolution) in the release profile, the one
# `cargo run --release` builds: the README's first command and the tests share one set of
# compiled dependencies (their features aligned, scripts/check_features.sh); refuse warnings from
# our own code (the build's output stays in target/test-build.log)
mkdir -p target
log="target/test-build.log"
t_build=$SECONDS
cargo build --workspace --all-targets --release --message-format short 2>&1 | tee "$log" | grep -v "^\s*Compiling" || true
echo "test.sh: the build compiled $(grep -cE '^\s*Compiling' "$log") crates in $((SECONDS - t_build)) s" \
  "(of them ours: $(grep -cE '^\s*Compiling dexfarm' "$log"))"
if grep -E "^(src|tests|benches|learn/src|learn/tests|learn/benches)/.*warning" "$log" >/dev/null; then
  echo "test.sh: compiler warnings in the crate (see above)" >&2
  exit 1
fi
if grep -qE "^error" "$log"; then
  echo "test.sh: the build failed (see above)" >&2
  exit 1
fi

# the lint gate: clippy on both crates, every target, no warning (the lint levels are in each
# Cargo.toml's [lints.clippy], with the reason for each one turned off)
cargo clippy --version >/dev/null 2>&1 || rustup component add clippy >/dev/null 2>&1 || true
if ! cargo clippy --version >/dev/null 2>&1; then
  echo "test.sh: SKIP the lint gate: no clippy on this toolchain (rustup component add clippy)" >&2
elif t_lint=$SECONDS; ! cargo clippy --workspace --all-targets --release --quiet --message-format short -- -D warnings; then
  echo "test.sh: clippy found warnings (see above)" >&2
  exit 1
else
  echo "test.sh: clippy passed in $((SECONDS - t_lint)) s"
fi

if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --workspace --release --no-fail-fast
else
  cargo test --workspace --release --no-fail-fast
fi
