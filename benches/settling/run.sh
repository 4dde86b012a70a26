#!/usr/bin/env bash
# Issue 13 "must show": the up-sweep 0.5..2.5 (301 points, rk4) with a minimum 600 + 200 and the
# settle rule (cap 6000) against a fixed 4000 + 400 (class agreement) and against the fixed
# 600 + 200 (cost). Usage: bash benches/settling/run.sh [BIN]   (from the repository root)
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/release/facegear}
OUT=${OUT:-/tmp/facegear-settling}
mkdir -p "$OUT"
for s in fixed-600 settled-600 fixed-4000; do
  rm -rf "$OUT/$s"
  start=$(date +%s.%N)
  "$BIN" sweep "benches/settling/$s.toml" --out "$OUT/$s" --threads 1 >/dev/null 2>&1
  end=$(date +%s.%N)
  echo "$s wall $(echo "$end - $start" | bc) s"
done
python3 benches/settling/compare.py "$OUT/fixed-4000" "$OUT/settled-600" "$OUT/fixed-600"
