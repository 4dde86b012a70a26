#!/usr/bin/env bash
# One command for the SciPy / CVODE comparison (issue 5): installs what it needs, builds the
# engine's example and the CVODE program, runs compare.py and prints the table.
# Usage: bash benches/compare/run.sh   (env: SCIPY_PERIODS=20, REPEATS=3)
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
WORK="${WORK:-$(mktemp -d /tmp/facegear-compare.XXXXXX)}"

if ! python3 -c 'import scipy, numpy' 2>/dev/null; then
  pip install scipy numpy || pip install --break-system-packages scipy numpy
fi
if [ ! -f /usr/include/cvode/cvode.h ]; then
  apt-get update && apt-get install -y libsundials-dev
fi

cd "$ROOT"
cargo build --release -p facegear-executor --example compare_engine >&2
EXAMPLE="$ROOT/target/release/examples/compare_engine"

LIBS="-lsundials_cvode -lsundials_nvecserial"
for l in sundials_sunlinsoldense sundials_sunmatrixdense; do
  if ls /usr/lib/*/lib$l.so >/dev/null 2>&1 || ls /usr/lib/lib$l.so >/dev/null 2>&1; then LIBS="$LIBS -l$l"; fi
done
cc -O2 -march=native -o "$WORK/cvode_job" "$HERE/cvode_job.c" $LIBS -lm
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
echo "SUNDIALS $(dpkg-query -W -f='${Version}' libsundials-dev 2>/dev/null || echo '?'), $(python3 -c 'import scipy; print("SciPy", scipy.__version__)')" >&2
python3 "$HERE/compare.py" "$EXAMPLE" "$WORK/cvode_job" "$WORK"
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
