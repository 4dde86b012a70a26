"""Class agreement and cost of settling sweeps: compare.py REF A [B ...] (dataset dirs)."""
import sys
import pyarrow.dataset as pads


def load(d):
    t = pads.dataset(d + "/summary", format="parquet").to_table().to_pydict()
    return {t["job_id"][i]: {k: t[k][i] for k in t} for i in range(len(t["job_id"]))}


ref = load(sys.argv[1])
for d in sys.argv[2:]:
    rows = load(d)
    same = [j for j in ref if rows[j]["class"] == ref[j]["class"]]
    rhs = sum(r["rhs_evals"] for r in rows.values())
    unsettled = sum(1 for r in rows.values() if r.get("settled") is False)
    print(f"{d}: {len(same)}/{len(ref)} classes agree ({100 * len(same) / len(ref):.1f} %), "
          f"rhs_evals {rhs}, unsettled {unsettled}")
    for j in sorted(set(ref) - set(same)):
        r = rows[j]
        print(f"  omega {r['omega']:.4f}: {r['class']} (settled {r.get('settled')}, "
              f"transient {r.get('transient_used')}) vs ref {ref[j]['class']}")
