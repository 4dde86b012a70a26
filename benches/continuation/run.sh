#!/usr/bin/env bash
# Issue 16 "must show" (speed): the whole period-1 family of the default face gear over
# omega_h 0.5..2.5 with its period-2 offshoots (sweeps/continuation-offshoots.toml) against the
# 401-job default up-sweep (sweeps/default.toml), same binary, one thread each, whole-process
# timings interleaved (continuation, sweep, continuation, sweep, ...): the machine is shared,
# so only the ratio within one run means anything. Usage, from the repository root:
#   bash benches/continuation/run.sh [BIN]        # REPEAT pairs (default 3); prints each run
#                                                 # and the ratio of the medians
#   bash benches/continuation/run.sh BIN continue # one run of one side (for an external timer)
#   bash benches/continuation/run.sh BIN sweep
# OUT (default /tmp/facegear-contbench) holds the datasets of the last runs.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/release/facegear}
ONE=${2:-}
REPEAT=${REPEAT:-3}
OUT=${OUT:-/tmp/facegear-contbench}
mkdir -p "$OUT"

side() { # continue | sweep
  case "$1" in
    continue) rm -rf "$OUT/continue"
      "$BIN" continue sweeps/continuation-offshoots.toml --out "$OUT/continue" --threads 1 ;;
    sweep) rm -rf "$OUT/sweep"
      "$BIN" sweep sweeps/default.toml --out "$OUT/sweep" --threads 1 ;;
    *) echo "unknown side $1 (continue | sweep)" >&2; exit 2 ;;
  esac
}

if [ -n "$ONE" ]; then
  side "$ONE" >/dev/null 2>"$OUT/$ONE.log"
  exit 0
fi

declare -a cont sweep
for i in $(seq "$REPEAT"); do
  for s in continue sweep; do
    start=$(date +%s.%N)
    side "$s" >/dev/null 2>"$OUT/$s.log"
    t=$(echo "$(date +%s.%N) - $start" | bc)
    echo "run $i $s: wall $t s"
    if [ "$s" = continue ]; then cont+=("$t"); else sweep+=("$t"); fi
  done
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
mc=$(median "${cont[@]}"); ms=$(median "${sweep[@]}")
echo "median wall: continuation $mc s, sweep $ms s; sweep / continuation = $(echo "scale=2; $ms / $mc" | bc)"
tail -1 "$OUT/continue.log"
