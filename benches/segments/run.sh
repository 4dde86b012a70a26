#!/usr/bin/env bash
# Issue 13 "must show": sweeps/default.toml (one up chain of 401 jobs) split into segments of 50
# gives the unbroken chain's classes on >= 99 % of the jobs and the same periodic attractors on
# all of them (compare.py). Usage, from the repository root:
#   bash benches/segments/run.sh [BIN [BASELINE_BIN]]
# BASELINE_BIN (optional): an older binary whose segmented run is compared too (the "before";
# the exit status is then 1 when that one misses).
# SEGMENT (default 50) and THREADS (default 2) select the segmented run.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/release/facegear}
BASE_BIN=${2:-}
OUT=${OUT:-/tmp/facegear-segments}
SEGMENT=${SEGMENT:-50}
THREADS=${THREADS:-2}
mkdir -p "$OUT"
grep -q '^segment_length = 401$' sweeps/default.toml
sed "s/^segment_length = 401$/segment_length = $SEGMENT/" sweeps/default.toml >"$OUT/segmented.toml"
cp sweeps/default.toml "$OUT/unbroken.toml"
run() { # BIN SWEEP OUTDIR THREADS
  rm -rf "$3"
  local start end
  start=$(date +%s.%N)
  "$1" sweep "$2" --out "$3" --threads "$4" 2>"$3.log" >/dev/null
  end=$(date +%s.%N)
  echo "$(basename "$3"): wall $(echo "$end - $start" | bc) s, threads $4; $(grep 'chain joins' "$3.log" || true)"
}
run "$BIN" "$OUT/unbroken.toml" "$OUT/unbroken" 1
run "$BIN" "$OUT/segmented.toml" "$OUT/segmented" "$THREADS"
dirs=("$OUT/segmented")
if [ -n "$BASE_BIN" ]; then
  run "$BASE_BIN" "$OUT/segmented.toml" "$OUT/segmented-baseline" "$THREADS"
  dirs+=("$OUT/segmented-baseline")
fi
python3 benches/segments/compare.py "$OUT/unbroken" "${dirs[@]}"
