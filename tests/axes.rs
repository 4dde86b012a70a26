//! Parameter axes, chains along them, the gear-dynamics columns, `export` and `sweep --dry-run`
//! end to end.

use crate::common::{run, scratch, stderr, stdout, sweep_ok};

/// A small chain along zeta_m at one ω_h, up and down.
const ZETA_CHAIN: &str = r#"name = "zeta-chain"
[grid]
omega = [1.22]
zeta_m = { start = 0.04, stop = 0.08, count = 5 }
chain = "zeta_m"
direction = "both"
[solver]
method = "rk4"
steps_per_period = 64
[analysis]
transient_periods = 40
record_periods = 16
lyapunov = false
[plan]
segment_length = 5
"#;

#[test]
fn a_chain_along_zeta_m_exports_its_axis_and_load_columns() {
    let dir = scratch("zeta-chain");
    let file = dir.join("zeta.toml");
    std::fs::write(&file, ZETA_CHAIN).unwrap();
    let out = dir.join("data");
    sweep_ok(&file, &out, &["--threads", "1"]);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["resolved"]["grid"]["chain"], "zeta_m");
    assert_eq!(manifest["resolved"]["grid"]["columns"][0], "zeta_m");
    // Changes are located on ω_h and backlash only: neighbours along zeta_m (one ω_h) give no
    // rows (they used to be rows "located on omega" at 1.22 with a zero-width bracket), and the
    // command says so (exit 2: no table at all).
    let o = run(&["bifurcations", out.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("location along zeta_m is not supported"), "{}", stderr(&o));
    assert!(!out.join("bifurcations").exists(), "bifurcation rows on a zeta_m chain");

    let csv = dir.join("csv");
    let o = run(&["export", out.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = std::fs::read_to_string(csv.join("summary.csv")).unwrap();
    let mut lines = summary.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} in {header:?}"))
    };
    let (zeta, dir_c, pp, dlf, mean, omega) =
        (col("zeta_m"), col("direction"), col("lam_pp"), col("dlf"), col("lam_mean"), col("omega"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 10, "5 zeta_m x 2 directions");
    let mut seen = Vec::new();
    for r in &rows {
        assert_eq!(r[omega].parse::<f64>().unwrap(), 1.22);
        let z: f64 = r[zeta].parse().unwrap();
        seen.push((r[dir_c].to_string(), (z * 100.0).round() as i64));
        let (p, d, m): (f64, f64, f64) =
            (r[pp].parse().unwrap(), r[dlf].parse().unwrap(), r[mean].parse().unwrap());
        assert!(p > 0.0 && d > 1.0 && m > 0.0, "lam_pp {p}, dlf {d}, lam_mean {m}");
    }
    seen.sort();
    let expected: Vec<(String, i64)> =
        ["down", "up"].iter().flat_map(|d| (4..=8).map(move |z| (d.to_string(), z))).collect();
    assert_eq!(seen, expected);
    let points = std::fs::read_to_string(csv.join("points.csv")).unwrap();
    let head = points.lines().next().unwrap();
    assert!(head.ends_with(",lam,dlam,zeta_m"), "{head}");
    assert_eq!(points.lines().count(), 1 + 10 * 16);
}

#[test]
fn dry_run_prints_the_plan_and_writes_nothing() {
    let dir = scratch("dry-run");
    let file = dir.join("zeta.toml");
    std::fs::write(&file, ZETA_CHAIN).unwrap();
    let out = dir.join("never");
    let o = run(&["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--dry-run"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for needle in
        ["jobs: 10", "chain along zeta_m", "estimated time:", "output size:", "zeta_m: 5 values"]
    {
        assert!(text.contains(needle), "{needle:?} not in\n{text}");
    }
    assert!(!out.exists(), "--dry-run created {}", out.display());
    let entries: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(entries.len(), 1, "only the sweep file: {entries:?}");
}

#[test]
fn bad_axes_exit_2_naming_them() {
    let dir = scratch("bad-axes");
    for (grid, needle) in [
        ("omega = [1.0]\neps = [0.1]\n", "grid.eps"),
        ("omega = [1.0]\nzeta_m = []\n", "grid.zeta_m"),
        ("omega = [1.0]\nzeta_mm = [0.1]\n", "did you mean `zeta_m`"),
        ("rpm = [1000.0]\n", "grid.rpm: needs a physical parameter set"),
    ] {
        let file = dir.join("bad.toml");
        std::fs::write(&file, format!("name = \"bad\"\n[grid]\n{grid}")).unwrap();
        let o = run(&["sweep", file.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{grid}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{needle:?} not in {}", stderr(&o));
        assert!(!dir.join("o").exists());
    }
}
