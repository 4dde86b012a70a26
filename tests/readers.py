"""Reads a facegear dataset with pyarrow, polars and DuckDB exactly as docs/reference/datasets.md promises.

Usage: python3 tests/readers.py DATASET_DIR
"""
import sys

import duckdb
import polars as pl
import pyarrow as pa
import pyarrow.dataset as ds

d = sys.argv[1]

SUMMARY = {
    "job_id": pa.uint64(), "omega": pa.float64(), "backlash": pa.float64(), "direction": pa.string(),
    "class": pa.string(), "period": pa.uint32(), "lle": pa.float64(), "contact": pa.string(),
    "lam_min": pa.float64(), "lam_max": pa.float64(), "lam_rms": pa.float64(), "rhs_evals": pa.uint64(),
    "wall_ms": pa.float64(), "status": pa.string(), "message": pa.string(),
}
POINTS = {"job_id": pa.uint64(), "omega": pa.float64(), "backlash": pa.float64(), "direction": pa.string(), "k": pa.uint32()}
STATES = ["y1", "z1", "y2", "z2", "x2", "lam", "dy1", "dz1", "dy2", "dz2", "dx2", "dlam"]

s = ds.dataset(f"{d}/summary", format="parquet").to_table()
for name, typ in SUMMARY.items():
    f = s.schema.field(name)
    assert f.type == typ, (name, f.type, typ)
assert s.schema.field("message").nullable
assert set(s.column("status").to_pylist()) <= {"ok", "diverged", "failed"}
for c in s.column("class").to_pylist():
    assert c in ("quasi-periodic", "chaotic", "diverged", "unclassified") or c.startswith("period-"), c
assert set(s.column("contact").to_pylist()) <= {"no-impact", "single-sided", "double-sided", "unclassified"}
p = ds.dataset(f"{d}/points", format="parquet").to_table()
for name, typ in POINTS.items():
    assert p.schema.field(name).type == typ, (name, p.schema.field(name).type)
for st in STATES:
    assert p.schema.field(st).type == pa.float64(), st
n_summary, n_points = s.num_rows, p.num_rows
assert n_summary > 0 and n_points > 0

lf = pl.scan_parquet(f"{d}/points/*.parquet").collect()
assert lf.height == n_points and lf.schema["k"] == pl.UInt32 and lf.schema["lam"] == pl.Float64
ls = pl.scan_parquet(f"{d}/summary/*.parquet").collect()
assert ls.height == n_summary and ls.schema["job_id"] == pl.UInt64

con = duckdb.connect()
(count,) = con.execute(f"SELECT count(*) FROM read_parquet('{d}/summary/*.parquet')").fetchone()
assert count == n_summary
rows = con.execute(
    f"SELECT class, count(*) FROM read_parquet('{d}/summary/*.parquet') GROUP BY class ORDER BY class"
).fetchall()
assert sum(r[1] for r in rows) == n_summary
(joined,) = con.execute(
    f"SELECT count(*) FROM read_parquet('{d}/points/*.parquet') p "
    f"JOIN read_parquet('{d}/summary/*.parquet') s USING (job_id)"
).fetchone()
assert joined == n_points
print("pyarrow ok, polars ok, duckdb ok:", n_summary, "jobs,", n_points, "points,", dict(rows))
