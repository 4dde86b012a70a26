//! Coexisting attractors of a multi-start sweep (`[analysis] initial_states`): found where the
//! up and down sweeps of the hysteresis window end on different attractors, the summary rows
//! those of a single-start sweep, and the rows independent of threads, shards and resumes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::common::{dataset_rows_without, run, scratch, stderr, sweep_ok, table_rows};

/// Up and down chains over ω_h 1.25 – 1.2575 of the default model (docs/model.md reports the
/// up and down sweeps to differ over 1.253 – 1.267): the up chain stays on the period-2 orbit,
/// the down chain on a period-12 / period-24 orbit.
fn window_sweep(dir: &Path, name: &str, starts: u32) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\n[grid]\nomega = {{ start = 1.25, stop = 1.2575, count = 4 }}\n\
             direction = \"both\"\n[solver]\nmethod = \"rk4\"\n\
             [analysis]\ntransient_periods = 300\nrecord_periods = 64\nlocate = false\n\
             initial_states = {starts}\nseed = 3\n[plan]\nsegment_length = 1000\n"
        ),
    )
    .unwrap();
    path
}

/// (direction, ω bits) → (summary class, n_attractors, λ range).
type Jobs = BTreeMap<(String, u64), (String, u32, (f64, f64))>;
/// (direction, ω bits) → its attractors' (class, starts, basin fraction, λ range).
type Attractors = BTreeMap<(String, u64), Vec<(String, u32, f64, (f64, f64))>>;

fn read(dir: &Path) -> (Jobs, Attractors) {
    let py = format!(
        "import pyarrow.dataset as ds, json\n\
         s = ds.dataset('{0}/summary').to_table().to_pylist()\n\
         a = ds.dataset('{0}/attractors').to_table().to_pylist()\n\
         print(json.dumps([s, a]))\n",
        dir.display()
    );
    let o = std::process::Command::new("python3").args(["-c", &py]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let key = |r: &serde_json::Value| {
        (r["direction"].as_str().unwrap().to_string(), r["omega"].as_f64().unwrap().to_bits())
    };
    let mut jobs = Jobs::new();
    for r in v[0].as_array().unwrap() {
        assert_eq!(r["status"], "ok", "{r}");
        let n = r["n_attractors"].as_u64().unwrap() as u32;
        let range = (r["lam_min"].as_f64().unwrap(), r["lam_max"].as_f64().unwrap());
        jobs.insert(key(r), (r["class"].as_str().unwrap().to_string(), n, range));
    }
    let mut attractors = Attractors::new();
    for r in v[1].as_array().unwrap() {
        attractors.entry(key(r)).or_default().push((
            r["class"].as_str().unwrap().to_string(),
            r["starts"].as_u64().unwrap() as u32,
            r["basin_fraction"].as_f64().unwrap(),
            (r["lam_min"].as_f64().unwrap(), r["lam_max"].as_f64().unwrap()),
        ));
    }
    (jobs, attractors)
}

/// (direction, ω bits) → the tracks of the job's attractors, in attractor order.
fn read_tracks(dir: &Path) -> BTreeMap<(String, u64), Vec<u32>> {
    let py = format!(
        "import pyarrow.dataset as ds, pyarrow.parquet as pq, json\n\
         s = ds.dataset('{0}/summary').to_table().to_pylist()\n\
         t = pq.read_table('{0}/attractor_tracks.parquet').to_pylist()\n\
         print(json.dumps([s, t]))\n",
        dir.display()
    );
    let o = std::process::Command::new("python3").args(["-c", &py]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut key_of = BTreeMap::new();
    for r in v[0].as_array().unwrap() {
        let key =
            (r["direction"].as_str().unwrap().to_string(), r["omega"].as_f64().unwrap().to_bits());
        key_of.insert(r["job_id"].as_u64().unwrap(), key);
    }
    let mut rows: Vec<(u64, u64, u32)> = v[1]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let f = |k: &str| r[k].as_u64().unwrap();
            (f("job_id"), f("attractor"), f("track") as u32)
        })
        .collect();
    rows.sort();
    let mut out: BTreeMap<(String, u64), Vec<u32>> = BTreeMap::new();
    for (job, _, track) in rows {
        out.entry(key_of[&job].clone()).or_default().push(track);
    }
    out
}

#[test]
fn a_multistart_sweep_finds_both_attractors_where_up_and_down_sweeps_differ() {
    let dir = scratch("attractors-window");
    let single = dir.join("single");
    sweep_ok(&window_sweep(&dir, "single", 1), &single, &[]);
    assert!(!single.join("attractors").exists(), "one start: no attractors table");
    let multi = dir.join("multi");
    let o = sweep_ok(&window_sweep(&dir, "multi", 6), &multi, &["--threads", "2"]);
    assert!(stderr(&o).contains("extra start(s)"), "{}", stderr(&o));

    // The summary rows are the single-start sweep's (attractor 0 is the usual start's).
    let skip = ["n_attractors", "unit_id"];
    let (s1, _) = dataset_rows_without(&single, &skip);
    let (s6, _) = dataset_rows_without(&multi, &skip);
    assert!(s1 == s6, "a multi-start sweep changed the summary rows");
    // And attractor 0's points are the single-start points.
    let p1 = table_rows(&single.join("points"), &[]);
    let p6: Vec<String> = table_rows(&multi.join("points"), &[])
        .into_iter()
        .filter(|l| l.ends_with("attractor=0 "))
        .map(|l| l.replace("attractor=0 ", ""))
        .collect();
    assert_eq!(p1.len(), p6.len());
    assert!(p1 == p6, "attractor 0's points differ from the single-start points");

    let (jobs, attractors) = read(&multi);
    assert_eq!(jobs.len(), 8);
    let mut differ = 0;
    for ((dirn, w), (class, n, _)) in &jobs {
        let list = &attractors[&(dirn.clone(), *w)];
        assert_eq!(list.len() as u32, *n, "n_attractors is the table's row count");
        assert_eq!(&list[0].0, class, "attractor 0 is the summary row's");
        assert_eq!(list.iter().map(|a| a.1).sum::<u32>(), 6, "every start counted once");
        let total: f64 = list.iter().map(|a| a.2).sum();
        assert!((total - 1.0).abs() < 1e-12, "basin fractions sum to {total}");
        let other = if dirn == "up" { "down" } else { "up" };
        let (other_class, _, (lo, hi)) = &jobs[&(other.to_string(), *w)];
        if other_class != class {
            differ += 1;
            // Where the two sweeps end on different attractors, each job finds both: the other
            // chain's attractor is one of this job's, told by its λ range (its class from a
            // further start's shorter settling may differ: period-6 for the period-12 orbit).
            let found = list.iter().skip(1).any(|a| {
                let tol = 0.02 * (hi - lo);
                (a.3 .0 - lo).abs() < tol && (a.3 .1 - hi).abs() < tol
            });
            assert!(
                found,
                "{dirn} ω = {}: {list:?} lacks the {other} chain's {other_class} ({lo}, {hi})",
                f64::from_bits(*w)
            );
        }
    }
    assert!(differ >= 4, "the up and down sweeps differ at {differ} of 8 jobs");
    // Tracks: in this window both attractors persist along each chain, so each direction's
    // line has two tracks, each present at all four ω (whatever its index within the job).
    let tracks = read_tracks(&multi);
    for dirn in ["up", "down"] {
        let mut per_track: BTreeMap<u32, usize> = BTreeMap::new();
        for ((d, _), list) in &tracks {
            if d == dirn {
                assert_eq!(list.len(), 2, "{dirn}: {list:?}");
                for t in list {
                    *per_track.entry(*t).or_default() += 1;
                }
            }
        }
        assert_eq!(per_track.len(), 2, "{dirn}: tracks {per_track:?}");
        assert!(per_track.values().all(|&n| n == 4), "{dirn}: tracks {per_track:?}");
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(multi.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["attractors"]["tracks"], 4);
    assert_eq!(manifest["attractors"]["extra_starts"], 40);
    assert!(manifest["attractors"]["captured_early"].as_u64().unwrap() > 0);
    assert!(manifest["attractors"]["jobs_with_coexisting_attractors"].as_u64().unwrap() >= 4);

    // The figures draw every attractor: the bifurcation diagram of the multi-start sweep.
    let o = run(&["plot", multi.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(multi.join("bifurcation-up.svg"))
        .or_else(|_| std::fs::read_to_string(multi.join("bifurcation.svg")))
        .unwrap();
    assert!(svg.contains("several attractors"), "no coexistence marker in the legend");

    // One thread: the same rows, attractors included.
    let one = dir.join("one");
    sweep_ok(&window_sweep(&dir, "multi", 6), &one, &["--threads", "1"]);
    assert!(dataset_rows_without(&one, &["unit_id"]) == dataset_rows_without(&multi, &["unit_id"]));
    // The attractor table and the derived tracks (`attractor_tracks.parquet`, the dataset
    // directory's only Parquet file).
    let a = |d: &Path| (table_rows(&d.join("attractors"), &[]), table_rows(d, &[]));
    assert!(!a(&multi).1.is_empty(), "no attractor_tracks.parquet");
    assert!(a(&one) == a(&multi), "attractors differ between 1 and 2 threads");

    // Segments of two jobs (each later segment joins its chain or is re-run from the chain's
    // state and further starts): the unbroken chain's rows.
    let seg_file = window_sweep(&dir, "segmented", 6);
    let text = std::fs::read_to_string(&seg_file)
        .unwrap()
        .replace("segment_length = 1000", "segment_length = 2");
    std::fs::write(&seg_file, text).unwrap();
    let segmented = dir.join("segmented");
    sweep_ok(&seg_file, &segmented, &["--threads", "2"]);
    assert!(a(&segmented) == a(&multi), "attractors differ in a segmented chain");
    let skip = ["unit_id", "wall_ms"];
    assert!(dataset_rows_without(&segmented, &skip) == dataset_rows_without(&multi, &skip));

    // Two shards merged: the same rows.
    let sharded = dir.join("sharded");
    for k in 0..2 {
        sweep_ok(&window_sweep(&dir, "multi", 6), &sharded, &["--shard", &format!("{k}/2")]);
    }
    let merged = dir.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(a(&merged) == a(&multi), "attractors differ after a shard merge");

    // An interrupted commit (the last summary part lost, its attractor part left an orphan),
    // then --resume: the same rows.
    let resumed = dir.join("resumed");
    sweep_ok(&window_sweep(&dir, "multi", 6), &resumed, &["--commit-units", "1"]);
    let mut parts: Vec<PathBuf> =
        std::fs::read_dir(resumed.join("summary")).unwrap().map(|e| e.unwrap().path()).collect();
    parts.sort();
    let last = parts.pop().unwrap();
    assert!(resumed.join("attractors").join(last.file_name().unwrap()).exists());
    std::fs::remove_file(&last).unwrap();
    let o = sweep_ok(&window_sweep(&dir, "multi", 6), &resumed, &["--resume"]);
    assert!(a(&resumed) == a(&multi), "attractors differ after a resume: {}", stderr(&o));
}

#[test]
fn bad_initial_states_and_seed_exit_2_naming_the_key() {
    let dir = scratch("attractors-bad");
    for (text, key) in [
        ("initial_states = 0", "analysis.initial_states"),
        ("initial_states = 5000", "analysis.initial_states"),
        ("initial_states = 2.5", "analysis.initial_states"),
        ("seed = -1", "analysis.seed"),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(
            &path,
            format!("name = \"bad\"\n[grid]\nomega = [1.2]\n[analysis]\n{text}\n"),
        )
        .unwrap();
        let out = dir.join("out");
        let o = run(&["sweep", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{text}: {}", stderr(&o));
        assert!(!out.exists(), "{text}: nothing is written");
    }
}

/// Per job and attractor: (first k, last k, points); and per job its summary `transient_used`.
type Sections = (BTreeMap<(u64, u32), (u64, u64, u64)>, BTreeMap<u64, u64>);

fn read_sections(dir: &Path) -> Sections {
    let py = format!(
        "import pyarrow.dataset as ds, json\n\
         p = ds.dataset('{0}/points').to_table(columns=['job_id', 'attractor', 'k']).to_pylist()\n\
         s = ds.dataset('{0}/summary').to_table(columns=['job_id', 'transient_used']).to_pylist()\n\
         print(json.dumps([p, s]))\n",
        dir.display()
    );
    let o = std::process::Command::new("python3").args(["-c", &py]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut sections: BTreeMap<(u64, u32), (u64, u64, u64)> = BTreeMap::new();
    for r in v[0].as_array().unwrap() {
        let key = (r["job_id"].as_u64().unwrap(), r["attractor"].as_u64().unwrap() as u32);
        let k = r["k"].as_u64().unwrap();
        let e = sections.entry(key).or_insert((k, k, 0));
        *e = (e.0.min(k), e.1.max(k), e.2 + 1);
    }
    let transient = v[1]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["job_id"].as_u64().unwrap(), r["transient_used"].as_u64().unwrap()))
        .collect();
    (sections, transient)
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// The points of every attractor count `k` from that attractor's own start: attractor 0's
/// window starts at the summary row's `transient_used`, a further start's after at least the
/// job's 300 transient periods (its exponent run follows its first window: k from 300 + 64 + 64
/// on), never at the exponent run's own 64 warm-up periods. And the manifest counts the jobs
/// with coexisting attractors of the whole dataset after a merge and after a `--resume` of the
/// merged dataset, not those of the last run's jobs (none after a resume).
#[test]
fn every_attractors_k_counts_from_its_start_and_merged_manifests_count_coexistence() {
    let dir = scratch("attractors-k");
    let file = window_sweep(&dir, "multi", 6);
    let whole = dir.join("whole");
    sweep_ok(&file, &whole, &[]);
    let (sections, transient) = read_sections(&whole);
    let mut further = 0;
    for (&(job, a), &(first, last, n)) in &sections {
        assert_eq!(last - first + 1, n, "job {job} attractor {a}: k not consecutive");
        assert_eq!(n, 64, "job {job} attractor {a}: one point per recorded period");
        if a == 0 {
            assert_eq!(first, transient[&job], "job {job}: attractor 0's first k");
        } else {
            further += 1;
            assert!(first >= 300 + 64 + 64, "job {job} attractor {a}: first k = {first}");
        }
    }
    assert!(further >= 4, "{further} further attractors");
    let coexisting = manifest(&whole)["attractors"]["jobs_with_coexisting_attractors"].clone();
    assert!(coexisting.as_u64().unwrap() >= 4, "{coexisting}");

    let sharded = dir.join("sharded");
    for k in 0..2 {
        sweep_ok(&file, &sharded, &["--shard", &format!("{k}/2")]);
    }
    let merged = dir.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&merged);
    assert_eq!(m["attractors"]["jobs_with_coexisting_attractors"], coexisting, "after merge");
    sweep_ok(&file, &merged, &["--resume"]);
    let m = manifest(&merged);
    assert_eq!(m["attractors"]["jobs_with_coexisting_attractors"], coexisting, "after --resume");
    assert_eq!(read_sections(&merged), (sections, transient));
}
