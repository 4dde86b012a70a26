#!/usr/bin/env bash
# Cost of issue 12's guards on sweeps/bench.toml (1600 jobs, rk8 at max_step = 0.4): the engine
# before them (BEFORE=path to an older facegear binary) against this checkout's (AFTER, default
# target/release/facegear), run in turn A B A B … REPEAT times (default 3), wall medians and
# their ratio, then the class and contact counts of the last dataset of each.
# The engine with settled transients (issue 13) would extend unsettled jobs up to 10× their
# transient: AFTER runs sweeps/bench.toml as it is, which fixes max_transient_periods at the
# transient (BEFORE_SWEEP, default a copy without that key, for an engine that predates it).
#   BEFORE=/path/to/old/facegear bash benches/guards/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
BEFORE=${BEFORE:?set BEFORE to the older facegear binary}
AFTER=${AFTER:-target/release/facegear}
REPEAT=${REPEAT:-3}
OUT=${OUT:-/tmp/facegear-guards}
rm -rf "$OUT"; mkdir -p "$OUT"
BEFORE_SWEEP=${BEFORE_SWEEP:-$OUT/bench-before.toml}
[ -f "$BEFORE_SWEEP" ] || grep -v '^max_transient_periods' sweeps/bench.toml > "$BEFORE_SWEEP"
times_a=(); times_b=()
for i in $(seq 1 "$REPEAT"); do
  for side in before after; do
    bin=$BEFORE; sweep=$BEFORE_SWEEP
    [ "$side" = after ] && bin=$AFTER && sweep=sweeps/bench.toml
    rm -rf "$OUT/$side"
    t0=$(date +%s.%N)
    "$bin" sweep "$sweep" --out "$OUT/$side" >/dev/null 2>"$OUT/$side.log"
    t1=$(date +%s.%N)
    dt=$(echo "$t1 - $t0" | bc -l)
    echo "run $i $side: ${dt} s"
    if [ "$side" = before ]; then times_a+=("$dt"); else times_b+=("$dt"); fi
  done
done
python3 - "$OUT" "${times_a[*]}" "${times_b[*]}" <<'PY'
import sys, statistics, collections, glob
import pyarrow.parquet as pq, pyarrow as pa
out, ta, tb = sys.argv[1], [float(x) for x in sys.argv[2].split()], [float(x) for x in sys.argv[3].split()]
ma, mb = statistics.median(ta), statistics.median(tb)
print(f"wall median: before {ma:.1f} s, after {mb:.1f} s, after/before {mb/ma:.3f}")
for side in ("before", "after"):
    t = pa.concat_tables([pq.read_table(f) for f in sorted(glob.glob(f"{out}/{side}/summary/*.parquet"))])
    d = t.to_pydict()
    cls = collections.Counter(d["class"])
    con = collections.Counter(d["contact"])
    key = lambda kv: (not kv[0].startswith("period-"), int(kv[0][7:]) if kv[0].startswith("period-") else 0, kv[0])
    print(f"{side}: {len(d['class'])} jobs; classes " + ", ".join(f"{k} {v}" for k, v in sorted(cls.items(), key=key)))
    print(f"{side}: contact " + ", ".join(f"{k} {v}" for k, v in sorted(con.items())))
PY
