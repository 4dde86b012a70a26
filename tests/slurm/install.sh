#!/usr/bin/env bash
# Installs what tests/slurm.rs needs for a real single-node Slurm: Debian's slurm-wlm and munge.
# Idempotent and fast when they are there already. Called by .ci/run (and by the test itself
# outside CI when the binaries are missing). Needs root and apt-get; otherwise it says why and
# exits 1 (the test then skips with that message outside CI and fails in CI).
set -euo pipefail
need=(munged munge unmunge slurmctld slurmd sbatch squeue scontrol sinfo)
missing() {
  local b
  for b in "${need[@]}"; do
    command -v "$b" >/dev/null 2>&1 || PATH="$PATH:/usr/sbin:/sbin" command -v "$b" >/dev/null 2>&1 || { echo "$b"; return 0; }
  done
  return 1
}
if ! m=$(missing); then
  echo "slurm: $(dpkg-query -W -f '${Version}' slurmctld 2>/dev/null || echo present) and munge already installed"
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo "slurm install: $m is missing and this is not root: cannot apt-get install slurm-wlm munge" >&2
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "slurm install: $m is missing and there is no apt-get" >&2
  exit 1
fi
start=$(date +%s)
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null
apt-get install -y -qq slurm-wlm munge >/dev/null
if m=$(missing); then
  echo "slurm install: $m still missing after apt-get install slurm-wlm munge" >&2
  exit 1
fi
echo "slurm: installed slurm-wlm $(dpkg-query -W -f '${Version}' slurmctld 2>/dev/null) and munge in $(( $(date +%s) - start )) s"
