#!/usr/bin/env bash
# Mutation testing of the modules where a wrong answer would be silent (not in CI): each mutant
# cargo-mutants makes (a `+` turned `-`, a `<` turned `<=`, a function body replaced by a
# default value, ...) must fail at least one test. README.md beside this script says how to
# read the result and lists the runs made so far.
#
#   benches/mutants/run.sh                  # every module below, facegear-core's tests
#   benches/mutants/run.sh crossing classify   # only the modules whose short names are given
#   FULL=1 benches/mutants/run.sh settling  # the whole workspace's tests (end-to-end too: hours)
#   LIST=1 benches/mutants/run.sh           # list the mutants only, test nothing
#
# Environment: JOBS (parallel mutants, default 1), TIMEOUT (seconds per test run, default 300),
# OUT (output directory, default target/mutants/<module>), SHARD (e.g. 0/10: every tenth mutant,
# round-robin, for a time-boxed sample). CARGO_TARGET_DIR, when set, is used by the copy too, so
# a target directory with the dependencies built is reused.
set -euo pipefail
cd "$(dirname "$0")/../.."

if ! command -v cargo-mutants >/dev/null 2>&1; then
  echo "cargo-mutants is not installed: cargo install --locked cargo-mutants" >&2
  exit 2
fi

# Short name -> source file. One list: the modules whose mistakes give plausible wrong numbers
# rather than a crash.
declare -A MODULES=(
  [locator]=crates/core/src/analysis/bifurcation.rs
  [settling]=crates/core/src/analysis/settling.rs
  [classify]=crates/core/src/analysis/classify.rs
  [crossing]=crates/core/src/solver/crossing.rs
  [special-points]=crates/core/src/continuation/events.rs
)
ORDER=(crossing classify settling special-points locator)

names=("$@")
[ ${#names[@]} -eq 0 ] && names=("${ORDER[@]}")

for name in "${names[@]}"; do
  file=${MODULES[$name]:-}
  if [ -z "$file" ]; then
    echo "unknown module '$name' (one of: ${ORDER[*]})" >&2
    exit 2
  fi
  out=${OUT:-target/mutants/$name}
  mkdir -p "$out"
  args=(--package facegear-core --file "$file" --profile ci --output "$out"
        --jobs "${JOBS:-1}" --timeout "${TIMEOUT:-300}")
  if [ -n "${FULL:-}" ]; then
    args+=(--test-workspace=true)
  else
    # facegear-core's unit tests only: without `--lib` every mutant's build also compiles the
    # crate's examples and integration tests (twice the build time, and no test of them runs).
    args+=(--test-package facegear-core --cargo-arg=--lib)
  fi
  [ -n "${SHARD:-}" ] && args+=(--shard "$SHARD" --sharding round-robin)
  if [ -n "${LIST:-}" ]; then
    cargo mutants --list "${args[@]}"
    continue
  fi
  echo "== $name ($file): $(date -u +%FT%TZ)"
  # cargo-mutants exits non-zero when a mutant is missed: report, then go on to the next module.
  cargo mutants "${args[@]}" || true
  for kind in caught missed timeout unviable; do
    f="$out/mutants.out/$kind.txt"
    printf '%-9s %s\n' "$kind" "$( [ -f "$f" ] && wc -l <"$f" || echo 0)"
  done
  caught=$( [ -f "$out/mutants.out/caught.txt" ] && wc -l <"$out/mutants.out/caught.txt" || echo 0)
  missed=$( [ -f "$out/mutants.out/missed.txt" ] && wc -l <"$out/mutants.out/missed.txt" || echo 0)
  timeout=$( [ -f "$out/mutants.out/timeout.txt" ] && wc -l <"$out/mutants.out/timeout.txt" || echo 0)
  total=$((caught + missed + timeout))
  [ "$total" -gt 0 ] && echo "score $name: $(( (caught + timeout) * 100 / total )) % ($((caught + timeout)) of $total viable mutants caught or timed out)"
  if [ -s "$out/mutants.out/missed.txt" ]; then
    echo "missed mutants of $name (each needs a test or a one-line reason it is equivalent):"
    sed 's/^/  /' "$out/mutants.out/missed.txt"
  fi
done
