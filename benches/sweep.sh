#!/usr/bin/env bash
# Whole-sweep benchmark (issue 5): sweeps/bench.toml (1600 jobs x 800 periods, RK8 max_step 0.4,
# Lyapunov on) at 1 and 2 threads -> wall time, jobs/s, speed-up, peak RSS; then peak RSS of a
# shortened job on a 1.6 k grid and on a 100x larger 160 k grid (memory must not grow with the
# grid). Prints a table. Usage: bash benches/sweep.sh   (from the repository root)
#   REPEAT=N  runs each bench.toml timing N times and keeps the fastest (default 1).
set -euo pipefail
cd "$(dirname "$0")/.."

REPEAT=${REPEAT:-1}
# OMEGA_COUNT=N runs bench.toml with N instead of 400 frequencies (4 N jobs), for a loaded machine.
OMEGA_COUNT=${OMEGA_COUNT:-400}
JOBS=$((OMEGA_COUNT * 4))
# BIN=path uses an existing binary (e.g. an older build, for before/after) instead of building.
if [ -z "${BIN:-}" ]; then
  cargo build --release -p facegear-executor >&2
  BIN=target/release/facegear
fi
TMP=$(mktemp -d /tmp/facegear-sweepbench.XXXXXX)
trap 'rm -rf "$TMP"' EXIT
sed "s/count = 400 }/count = $OMEGA_COUNT }/" sweeps/bench.toml >"$TMP/bench.toml"

# Peak RSS (kB) and wall (s) of a command, from /usr/bin/time -v when present, else from
# bash's clock and /proc (VmHWM sampled is not reliable: needs GNU time for RSS).
run_timed() { # out_var_prefix, command...
  local log="$TMP/time.log"
  if [ -x /usr/bin/time ]; then
    /usr/bin/time -v "${@:2}" >"$TMP/stdout.log" 2>"$log"
    local wall rss
    wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$log" | awk -F: '{ if (NF==3) print $1*3600+$2*60+$3; else print $1*60+$2 }')
    rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$log")
    printf -v "$1_wall" '%s' "$wall"
    printf -v "$1_rss" '%s' "$rss"
  else
    local t0 t1
    t0=$(date +%s.%N); "${@:2}" >"$TMP/stdout.log" 2>&1; t1=$(date +%s.%N)
    printf -v "$1_wall" '%s' "$(echo "$t1 - $t0" | bc)"
    printf -v "$1_rss" '%s' "n/a"
  fi
}

best_of() { # prefix threads
  local best_wall="" best_rss=""
  for _ in $(seq "$REPEAT"); do
    rm -rf "$TMP/bench"
    run_timed r "$BIN" sweep "$TMP/bench.toml" --out "$TMP/bench" --threads "$2"
    if [ -z "$best_wall" ] || awk "BEGIN{exit !($r_wall < $best_wall)}"; then best_wall=$r_wall; fi
    if [ -z "$best_rss" ] || [ "$r_rss" -gt "$best_rss" ]; then best_rss=$r_rss; fi
  done
  printf -v "$1_wall" '%s' "$best_wall"
  printf -v "$1_rss" '%s' "$best_rss"
}

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')" >&2
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2

best_of t1 1
best_of t2 2

# The shortened job: 8 transient + 8 recorded periods, RK4 16/period, 8 samples/period, no
# Lyapunov exponent.
short_sweep() { # file count
  cat >"$1" <<EOF
name = "rss-$2"
description = "peak RSS check: $2 x 4 jobs, shortened"
[grid]
omega = { start = 0.5, stop = 2.5, count = $2 }
backlash = { start = 1.0, stop = 4.0, count = 4 }
direction = "independent"
[solver]
method = "rk4"
steps_per_period = 16
[analysis]
transient_periods = 8
record_periods = 8
samples_per_period = 8
lyapunov = false
[output]
dir = "unused"
states = ["lam", "dlam"]
EOF
}
short_sweep "$TMP/small.toml" 400
short_sweep "$TMP/large.toml" 40000
run_timed s "$BIN" sweep "$TMP/small.toml" --out "$TMP/small" --threads 2
run_timed l "$BIN" sweep "$TMP/large.toml" --out "$TMP/large" --threads 2

echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
awk -v w1="$t1_wall" -v w2="$t2_wall" -v r1="$t1_rss" -v r2="$t2_rss" \
    -v jobs="$JOBS" -v sw="$s_wall" -v sr="$s_rss" -v lw="$l_wall" -v lr="$l_rss" 'BEGIN {
  printf "| run | jobs | threads | wall (s) | jobs/s | speed-up | peak RSS (MiB) |\n"
  printf "|---|---:|---:|---:|---:|---:|---:|\n"
  printf "| bench.toml (800 periods, rk8 max_step 0.4) | %d | 1 | %.2f | %.0f | 1.00 | %.1f |\n", jobs, w1, jobs/w1, r1/1024
  printf "| bench.toml (800 periods, rk8 max_step 0.4) | %d | 2 | %.2f | %.0f | %.2f | %.1f |\n", jobs, w2, jobs/w2, w1/w2, r2/1024
  printf "| shortened (16 periods, rk4 16, no LLE) | 1600 | 2 | %.2f | %.0f | | %.1f |\n", sw, 1600/sw, sr/1024
  printf "| shortened (16 periods, rk4 16, no LLE) | 160000 | 2 | %.2f | %.0f | | %.1f |\n", lw, 160000/lw, lr/1024
  printf "\nRSS ratio 160k / 1.6k jobs: %.2f (target <= 1.2)\n", lr/sr
  printf "bench.toml on 2 threads: %.2f s for %d jobs, %.2f s scaled to 1600 (target <= 5 s), speed-up %.2f (target >= 1.9)\n", w2, jobs, w2*1600/jobs, w1/w2
}'
