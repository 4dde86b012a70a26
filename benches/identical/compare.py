"""Are two facegear datasets the same, value for value? Compares the summary and points tables
of dataset A and dataset B column by column (rows matched by job_id, and k for points), every
column but the timing one (wall_ms). Floats compare by their bits (NaN equal to NaN, -0.0 not
equal to 0.0). Prints one line per table and the first differences; exits 1 on any difference.

Usage: python3 benches/identical/compare.py DIR_A DIR_B
"""

import sys

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds

IGNORED = {"wall_ms"}
KEYS = {"summary": ["job_id"], "points": ["job_id", "k"]}


def load(root, table):
    t = ds.dataset(f"{root}/{table}", format="parquet").to_table()
    return t.sort_by([(k, "ascending") for k in KEYS[table]])


def same_column(a, b):
    """Indices of the rows where the two columns differ (empty when identical)."""
    if a.type != b.type:
        return None
    a, b = a.combine_chunks(), b.combine_chunks()
    null_a, null_b = a.is_null().to_numpy(zero_copy_only=False), b.is_null().to_numpy(zero_copy_only=False)
    differ = null_a != null_b
    both = ~(null_a | null_b)
    if pa.types.is_floating(a.type):
        fa = pc.fill_null(a, 0.0).to_numpy(zero_copy_only=False)
        fb = pc.fill_null(b, 0.0).to_numpy(zero_copy_only=False)
        width = {2: np.uint16, 4: np.uint32, 8: np.uint64}[fa.dtype.itemsize]
        ba, bb = fa.view(width), fb.view(width)
        nan = np.isnan(fa) & np.isnan(fb)
        differ |= both & (ba != bb) & ~nan
    else:
        la, lb = a.to_pylist(), b.to_pylist()
        differ |= both & np.array([x != y for x, y in zip(la, lb)], dtype=bool)
    return np.nonzero(differ)[0]


def compare(root_a, root_b, table):
    a, b = load(root_a, table), load(root_b, table)
    problems = []
    if a.num_rows != b.num_rows:
        problems.append(f"rows {a.num_rows} vs {b.num_rows}")
    names_a, names_b = set(a.schema.names), set(b.schema.names)
    if names_a != names_b:
        problems.append(f"columns differ: only A {sorted(names_a - names_b)}, only B {sorted(names_b - names_a)}")
    compared = 0
    if not problems:
        for name in a.schema.names:
            if name in IGNORED:
                continue
            compared += 1
            rows = same_column(a.column(name), b.column(name))
            if rows is None:
                problems.append(f"{name}: type {a.column(name).type} vs {b.column(name).type}")
            elif len(rows):
                r = int(rows[0])
                key = {k: a.column(k)[r].as_py() for k in KEYS[table]}
                problems.append(
                    f"{name}: {len(rows)} rows differ, first {key}: "
                    f"{a.column(name)[r].as_py()!r} vs {b.column(name)[r].as_py()!r}"
                )
    verdict = "identical" if not problems else "DIFFERENT"
    print(f"{table}: {a.num_rows} rows, {compared} columns compared ({', '.join(sorted(IGNORED))} aside): {verdict}")
    for p in problems[:20]:
        print(f"  {p}")
    return not problems


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    ok = all([compare(sys.argv[1], sys.argv[2], t) for t in KEYS])
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
