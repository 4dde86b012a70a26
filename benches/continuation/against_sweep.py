#!/usr/bin/env python3
"""Issue 16's check of a continuation against brute force, on the default face gear: at the
omega_h of stable branch points of `sweeps/continuation-period1.toml`, an up sweep with the same
model and solver (RK4, 256 steps per period; `transient_periods = 300`, `record_periods = 64`, as
sweeps/default.toml) settles on the branch's orbit. Prints, for the jobs classed period-1, the
largest difference between a recorded section point and the branch point (all 12 states, over
the orbit's lambda extent lam_max - lam_min) and between the critical Floquet multipliers.

Usage, from the repository root:
  python3 benches/continuation/against_sweep.py BIN CONT_DIR WORK_DIR [EVERY [TRANSIENT]]
CONT_DIR: `BIN continue sweeps/continuation-period1.toml --out CONT_DIR` (run first).
EVERY (default 8): every EVERY-th stable, unlabelled point of the period-1 branch.
TRANSIENT (default 300, as sweeps/default.toml): the sweep's transient_periods; a brute-force
orbit whose multiplier is near the unit circle converges slowly (|mu|^k), so a longer one shows
how much of a difference is the sweep's own convergence.
"""
import math
import subprocess
import sys
from pathlib import Path

import polars as pl

STATES = ["y1", "z1", "y2", "z2", "x2", "lam", "dy1", "dz1", "dy2", "dz2", "dx2", "dlam"]


def main():
    binary, cont, work = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
    every = int(sys.argv[4]) if len(sys.argv) > 4 else 8
    transient = int(sys.argv[5]) if len(sys.argv) > 5 else 300
    work.mkdir(parents=True, exist_ok=True)
    branch = pl.read_parquet(cont / "branches" / "*.parquet")
    b = branch["backlash"][0]
    picked = (
        branch.filter((pl.col("period") == 1) & pl.col("stable") & pl.col("label").is_null())
        .sort("omega")
        .gather_every(every)
    )
    omegas = ", ".join(repr(w) for w in picked["omega"].to_list())
    sweep = work / "at-branch-points.toml"
    sweep.write_text(
        f'name = "at-branch-points"\n[grid]\nomega = [{omegas}]\nbacklash = [{b!r}]\n'
        'direction = "up"\n[solver]\nmethod = "rk4"\nsteps_per_period = 256\n'
        f"[analysis]\ntransient_periods = {transient}\nmax_transient_periods = {10 * transient}\n"
        "record_periods = 64\n"
        f'[plan]\nsegment_length = {len(picked)}\n[output]\nstates = "all"\n'
    )
    out = work / "sweep"
    subprocess.run(["rm", "-rf", str(out)], check=True)
    subprocess.run([binary, "sweep", str(sweep), "--out", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    summary = pl.read_parquet(out / "summary" / "*.parquet")
    points = pl.read_parquet(out / "points" / "*.parquet")
    worst_x, worst_mu, matched, other, rows = 0.0, 0.0, 0, [], []
    for row in picked.iter_rows(named=True):
        w = row["omega"]
        job = summary.filter(pl.col("omega") == w).row(0, named=True)
        if job["class"] != "period-1":
            other.append((w, job["class"]))
            continue
        extent = row["lam_max"] - row["lam_min"]
        pts = points.filter(pl.col("job_id") == job["job_id"])
        dx = max(abs(pts[s] - row[s]).max() for s in STATES) / extent
        dmu = math.hypot(job["mu_re"] - row["mu_re"], abs(job["mu_im"]) - abs(row["mu_im"]))
        if dx > 1e-3:
            other.append((w, f"period-1, another orbit ({dx:.2e} of the extent)"))
            continue
        matched += 1
        worst_x, worst_mu = max(worst_x, dx), max(worst_mu, dmu)
        rows.append((dx, dmu, w, row["mu_abs"], job["transient_used"]))
    print(f"b = {b}, transient {transient}: {len(picked)} stable branch points, omega_h {picked['omega'].min():.4f}"
          f"..{picked['omega'].max():.4f}; {matched} sweep jobs on the branch's orbit")
    print(f"  largest section-point difference: {worst_x:.2e} of the lambda extent")
    print(f"  largest critical-multiplier difference: {worst_mu:.2e}")
    print("  the five largest (difference / extent, multiplier difference, omega_h, |mu|, "
          "transient_used):")
    for dx, dmu, w, mu, tu in sorted(rows, reverse=True)[:5]:
        print(f"    {dx:.2e} {dmu:.2e} at {w:.6f}, |mu| = {mu:.5f}, {tu} periods")
    within = sum(1 for r in rows if r[0] <= 1e-6 and r[1] <= 1e-6)
    print(f"  {within} of {matched} within 1e-6 in both")
    for w, c in other:
        print(f"  omega_h = {w:.6f}: the sweep is {c}")
    return 0 if matched and worst_x <= 1e-6 and worst_mu <= 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
