#!/usr/bin/env bash
# The dry run's time estimate against real runs.
#
# For three sweep files -- a shrunk sweeps/bench.toml (independent jobs, RK8), sweeps/first.toml
# (one up chain) and a slice of sweeps/overnight.toml (its solver, analysis and chain layout on
# 201 omega_h x 2 backlash, both directions: 12 chain segments with warm-ups) -- this runs
# `facegear sweep FILE --dry-run`, then the sweep itself, and prints the estimated time, the
# measured wall and CPU time and their ratio. The derived files are written to the scratch
# directory and printed, so the run can be repeated by hand.
#
# Usage: benches/estimate/run.sh [FACEGEAR] [THREADS]
#   FACEGEAR  the binary (default: $CARGO_TARGET_DIR/ci/facegear, else target/ci/facegear)
#   THREADS   --threads for both the dry run and the sweep (default 2)
# The estimate should be within 2x of the measured wall time on each file. On a machine shared
# with other work both the calibration and the run slow down together; run it when idle for
# numbers to quote.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-${CARGO_TARGET_DIR:-$here/target}/ci/facegear}
threads=${2:-2}
scratch=$(mktemp -d "${TMPDIR:-/tmp}/facegear-estimate.XXXXXX")
trap 'rm -rf "$scratch"' EXIT

sed -e 's/^omega = .*/omega = { start = 0.5, stop = 2.5, count = 100 }/' \
    -e 's/^backlash = .*/backlash = [1.0, 3.0]/' \
    -e 's/^name = .*/name = "bench-small"/' \
    "$here/sweeps/bench.toml" >"$scratch/bench-small.toml"
cp "$here/sweeps/first.toml" "$scratch/first.toml"
sed -e 's/^omega = .*/omega = { start = 0.5, stop = 2.5, count = 201 }/' \
    -e 's/^backlash = .*/backlash = [1.0, 3.0]/' \
    -e 's/^name = .*/name = "overnight-slice"/' \
    "$here/sweeps/overnight.toml" >"$scratch/overnight-slice.toml"

printf '%-16s %8s %12s %10s %10s %8s  %s\n' file jobs estimate_s wall_s cpu_s ratio rate
for f in bench-small first overnight-slice; do
    file="$scratch/$f.toml"
    dry=$("$bin" sweep "$file" --dry-run --threads "$threads" --out "$scratch/$f.dry")
    est=$(sed -n 's/^estimated time: \([0-9.]*\) s.*/\1/p' <<<"$dry")
    rate=$(sed -n 's/^estimated time: .*(\([0-9.]* µs per period\).*/\1/p' <<<"$dry")
    jobs=$(sed -n 's/^jobs: //p' <<<"$dry")
    /usr/bin/time -f '%e %U %S' -o "$scratch/$f.time" \
        "$bin" sweep "$file" --threads "$threads" --out "$scratch/$f.out" >/dev/null 2>"$scratch/$f.log" \
        || { cat "$scratch/$f.log" >&2; exit 1; }
    read -r wall user sys <"$scratch/$f.time"
    cpu=$(awk -v u="$user" -v s="$sys" 'BEGIN { printf "%.2f", u + s }')
    ratio=$(awk -v e="$est" -v w="$wall" 'BEGIN { printf "%.2f", e / w }')
    printf '%-16s %8s %12s %10s %10s %8s  %s\n' "$f" "$jobs" "$est" "$wall" "$cpu" "$ratio" "$rate"
done
