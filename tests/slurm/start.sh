#!/usr/bin/env bash
# Starts a private single-node Slurm cluster on localhost: munged (own socket), slurmctld, slurmd,
# all state in DIR. Ports from CTLD_PORT / SLURMD_PORT (default 6817 / 6818), so that two runs on
# one machine do not collide. On success prints `SLURM_CONF=DIR/slurm.conf` as its last line.
# Stop with stop.sh DIR (it kills by the pid files in DIR).
# Usage: tests/slurm/start.sh DIR
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
[ $# -eq 1 ] || { echo "usage: $0 DIR" >&2; exit 2; }
dir=$(realpath -m "$1")
for b in munged munge slurmctld slurmd sinfo sbatch; do
  command -v "$b" >/dev/null || { echo "start.sh: $b not found (run tests/slurm/install.sh)" >&2; exit 3; }
done
mkdir -p "$dir"/state "$dir"/spool "$dir"/log "$dir"/munge
host=$(hostname -s)
cpus=$(nproc)
# slurmd refuses a node whose RealMemory exceeds what it sees: take what `slurmd -C` reports.
mem=$(slurmd -C 2>/dev/null | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' | head -1)
mem=${mem:-1000}

# munged as the munge user, on a socket of its own in DIR.
chown munge:munge "$dir/munge" 2>/dev/null || true
chmod 0755 "$dir/munge"
run_munge() {
  if [ "$(id -u)" = 0 ] && id munge >/dev/null 2>&1; then
    runuser -u munge -- "$@"
  else
    "$@"
  fi
}
run_munge munged --socket="$dir/munge/munge.socket" --pid-file="$dir/munge/munged.pid" \
  --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed" --num-threads=2
for _ in $(seq 50); do
  [ -S "$dir/munge/munge.socket" ] && break
  sleep 0.1
done
munge -S "$dir/munge/munge.socket" -n | unmunge -S "$dir/munge/munge.socket" >/dev/null \
  || { echo "start.sh: munge self-test failed (see $dir/munge/munged.log)" >&2; exit 4; }

sed -e "s|@DIR@|$dir|g" -e "s|@HOST@|$host|g" -e "s|@CPUS@|$cpus|g" -e "s|@MEM@|$mem|g" \
    -e "s|@CTLD_PORT@|${CTLD_PORT:-6817}|g" -e "s|@SLURMD_PORT@|${SLURMD_PORT:-6818}|g" \
    -e "s|@CLUSTER@|fg$(basename "$dir" | tr -cd 'a-z0-9' | tail -c 20)|g" \
    "$here/slurm.conf.in" > "$dir/slurm.conf"
export SLURM_CONF="$dir/slurm.conf"

# Both daemonize and write the pid files named in slurm.conf; -i ignores stale state.
slurmctld -i -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"

# Wait (at most 20 s) for the node to be schedulable.
for _ in $(seq 200); do
  state=$(sinfo -h -N -o %t 2>/dev/null | head -1 || true)
  case "$state" in
    idle|mix|alloc) echo "SLURM_CONF=$SLURM_CONF"; exit 0 ;;
  esac
  sleep 0.1
done
echo "start.sh: the node did not become idle (state '${state:-none}'); logs in $dir/log" >&2
exit 5
