"""Segmented chain against the unbroken chain: compare.py UNBROKEN SEGMENTED [SEGMENTED ...].

For every job: the class must agree; where either row is `period-n`, both must be the same
periodic attractor: the same class and every section point of each within TOL (1e-6) of the
unbroken row's lambda extent (lam_max - lam_min) of a point of the other (max over the stored
states). Prints the counts and every row that differs; exit status 1 when a periodic attractor
differs or classes agree on fewer than MIN_AGREE (99 %) of the jobs.
"""
import sys
from collections import defaultdict

import pyarrow.dataset as pads

TOL = 1e-6
MIN_AGREE = 0.99


def load(d):
    t = pads.dataset(d + "/summary", format="parquet").to_table().to_pydict()
    rows = {t["job_id"][i]: {k: t[k][i] for k in t} for i in range(len(t["job_id"]))}
    p = pads.dataset(d + "/points", format="parquet").to_table()
    names = [n for n in p.column_names if n not in ("job_id", "omega", "backlash", "k", "direction")]
    p = p.to_pydict()
    pts = defaultdict(list)
    for i, j in enumerate(p["job_id"]):
        pts[j].append(tuple(p[n][i] for n in names))
    return rows, pts


def covered(a, b):
    """Largest distance from a point of a to the nearest point of b (max norm)."""
    return max(min(max(abs(x - y) for x, y in zip(pa, pb)) for pb in b) for pa in a)


def periodic(c):
    return c.startswith("period-")


ref, ref_pts = load(sys.argv[1])
status = 0
for d in sys.argv[2:]:
    rows, pts = load(d)
    same = [j for j in ref if rows[j]["class"] == ref[j]["class"]]
    bad_orbits, worst = [], 0.0
    n_periodic = 0
    for j in ref:
        r, q = ref[j], rows[j]
        if not (periodic(r["class"]) or periodic(q["class"])):
            continue
        n_periodic += 1
        if r["class"] != q["class"]:
            bad_orbits.append((j, "class"))
            continue
        extent = r["lam_max"] - r["lam_min"]
        dev = max(covered(ref_pts[j], pts[j]), covered(pts[j], ref_pts[j])) / extent
        worst = max(worst, dev)
        if dev > TOL:
            bad_orbits.append((j, f"points {dev:.2e} of the extent"))
    share = len(same) / len(ref)
    print(f"{d}: {len(same)}/{len(ref)} classes agree ({100 * share:.1f} %); "
          f"periodic attractors: {n_periodic - len(bad_orbits)}/{n_periodic} the same "
          f"(largest section-point distance {worst:.1e} of the extent)")
    for j in sorted(set(ref) - set(same)):
        print(f"  omega {rows[j]['omega']:.4f}: {rows[j]['class']} vs unbroken {ref[j]['class']}")
    for j, why in bad_orbits:
        if rows[j]["class"] == ref[j]["class"]:
            print(f"  omega {rows[j]['omega']:.4f}: {rows[j]['class']}: {why}")
    if bad_orbits or share < MIN_AGREE:
        status = 1
sys.exit(status)
