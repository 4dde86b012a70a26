#!/usr/bin/env bash
# Before/after identity of the engine's output: runs sweeps/bench.toml and sweeps/default.toml
# with an older binary (A) and this build (B) into separate directories and compares the datasets
# column by column (wall_ms aside) with compare.py. Exits non-zero on any difference.
# Usage: bash benches/identical/run.sh OLD_BINARY [NEW_BINARY]   (from the repository root)
#   OUT=dir keeps the datasets there (default: a temporary directory, removed at the end).
#   Thread count: the binary's default (each job's result does not depend on it).
#   SWEEPS="sweeps/bench.toml" compares only those sweeps.
set -euo pipefail
cd "$(dirname "$0")/../.."
A=${1:?usage: bash benches/identical/run.sh OLD_BINARY [NEW_BINARY]}
B=${2:-target/release/facegear}
SWEEPS=${SWEEPS:-"sweeps/bench.toml sweeps/default.toml"}
if [ -z "${OUT:-}" ]; then
  OUT=$(mktemp -d /tmp/facegear-identical.XXXXXX)
  trap 'rm -rf "$OUT"' EXIT
fi
python3 -c "import pyarrow, numpy" 2>/dev/null || python3 -m pip install --quiet pyarrow numpy
status=0
for s in $SWEEPS; do
  name=$(basename "$s" .toml)
  for side in A B; do
    bin=$A; [ "$side" = B ] && bin=$B
    dir="$OUT/$name-$side"
    rm -rf "$dir"
    "$bin" sweep "$s" --out "$dir" >/dev/null 2>"$OUT/$name-$side.log"
  done
  echo "== $s: $A vs $B"
  python3 benches/identical/compare.py "$OUT/$name-A" "$OUT/$name-B" || status=1
done
exit $status
