#!/usr/bin/env python3
"""Issue 17 "must show": the cost of 16 starts per job on the default grid, and where they find
coexisting attractors.

Runs sweeps/default.toml (one start per job) and sweeps/attractors.toml (the same sweep with
`initial_states = 16`) REPEAT times each, interleaved, as whole processes, and reports the CPU
time (user + system of the process) of each run, the median ratio (target: at most 6), and,
from the multi-start dataset: the summary classes against the single-start sweep's (they must be
equal: start 0 is the usual start), the jobs with several attractors, and those of them inside
the windows where sweeps/hysteresis.toml's up and down sweeps differ.

Usage, from the repository root:
    python3 benches/attractors/run.py [BIN] [REPEAT]
"""
import os
import resource
import shutil
import statistics
import subprocess
import sys

import pyarrow.dataset as ds

BIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/facegear"
REPEAT = int(sys.argv[2]) if len(sys.argv) > 2 else 1
OUT = os.environ.get("OUT", "/tmp/facegear-attractors-bench")
# The windows where the hysteresis sweep's up and down chains differ (docs/model.md).
WINDOWS = [(1.18, 1.19), (1.253, 1.267), (1.98, 2.02)]


def cpu_of(cmd):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main():
    os.makedirs(OUT, exist_ok=True)
    times = {"default": [], "attractors": []}
    for _ in range(REPEAT):
        for name in ("default", "attractors"):
            out = os.path.join(OUT, name)
            shutil.rmtree(out, ignore_errors=True)
            t = cpu_of([BIN, "sweep", f"sweeps/{name}.toml", "--out", out, "--threads", "1"])
            times[name].append(t)
            print(f"{name}: {t:.1f} s CPU", flush=True)
    one, many = statistics.median(times["default"]), statistics.median(times["attractors"])
    print(f"median CPU: 1 start {one:.1f} s, 16 starts {many:.1f} s: ratio {many / one:.2f} (target <= 6)")

    single = {r["job_id"]: r["class"] for r in ds.dataset(f"{OUT}/default/summary").to_table().to_pylist()}
    multi = ds.dataset(f"{OUT}/attractors/summary").to_table().to_pylist()
    same = sum(single.get(r["job_id"]) == r["class"] for r in multi)
    print(f"summary classes equal to the single-start sweep's: {same}/{len(multi)}")
    several = sorted((r["omega"], r["n_attractors"]) for r in multi if r["n_attractors"] > 1)
    print(f"jobs with several attractors: {len(several)}/{len(multi)}")
    att = ds.dataset(f"{OUT}/attractors/attractors").to_table().to_pylist()
    by_job = {}
    for a in att:
        by_job.setdefault(round(a["omega"], 6), []).append(f"{a['class']} {a['basin_fraction']:.2f}")
    for lo, hi in WINDOWS:
        inside = [(w, n) for w, n in several if lo - 1e-9 <= w <= hi + 1e-9]
        grid = [r["omega"] for r in multi if lo - 1e-9 <= r["omega"] <= hi + 1e-9]
        print(f"window {lo}-{hi}: {len(inside)} of {len(grid)} grid jobs with several attractors")
        for w, _ in inside:
            print(f"  omega_h {w:.4f}: {', '.join(by_job[round(w, 6)])}")


if __name__ == "__main__":
    main()
