#!/usr/bin/env bash
# Checks that building the farm alone (`cargo build --release`: normal and build dependencies)
# resolves every shared dependency with the same features as the tests' build of the whole
# workspace (the farm and the learning crate, with their dev-dependencies: what scripts/test.sh
# builds), so the two builds share one set of compiled dependencies (issue #47; the alignment is
# in Cargo.toml's dependencies and build-dependencies).
# Prints each crate whose features differ and exits 1 when any does. Needs only cargo and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
# tree EDGES ARGS…: every package with its features
tree() { local e="$1"; shift
  cargo tree --offline "$@" -e "$e" -f '{p} [{f}]' --prefix none --no-dedupe 2>/dev/null \
    || cargo tree "$@" -e "$e" -f '{p} [{f}]' --prefix none --no-dedupe; }
root="$(mktemp)"; ws="$(mktemp)"
trap 'rm -f "$root" "$ws"' EXIT
tree normal,build -p dexfarm > "$root"
tree normal,build,dev --workspace > "$ws"
python3 - "$root" "$ws" <<'PY'
import re, sys
def load(path):
    feats = {}
    for line in open(path):
        m = re.match(r"(\S+ v\S+)(?: \([^)]*\))?(?: \(\*\))? \[(.*)\]", line.strip())
        if m:
            feats.setdefault(m.group(1), set()).update(f for f in m.group(2).split(",") if f)
    return feats
root, ws = load(sys.argv[1]), load(sys.argv[2])
bad = [(k, sorted(ws[k] - root[k])) for k in sorted(root) if k in ws and ws[k] != root[k]]
for k, extra in bad:
    print(f"check_features: {k}: the workspace adds {extra}; add them to Cargo.toml's alignment block")
if bad:
    sys.exit(1)
print(f"check_features: the farm's {len(root)} dependencies have the workspace's features")
PY
