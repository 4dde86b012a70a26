//! The docs keep their word: every relative link of every Markdown file of the repository points
//! to a file that exists (and, with `#anchor`, to one of its headings); every command of the
//! `sh`/`bash` blocks of README.md and docs/guide/ runs and exits as documented; and a `toml`
//! block whose first line names a file (`# sweeps/first.toml`) is that file, byte for byte.
//!
//! The commands run against the test binary in a scratch directory per page, in page order (a
//! later command reads what an earlier one wrote), with `facegear` first on `PATH`. What makes
//! them cheap: the scratch directory's `sweeps/` holds shrunk copies of the repository's sweep
//! files (at most 4 values per range and 2 per list, 40 + 16 periods, one job per work unit; a
//! continuation over at most 0.1 of ω_h, 30 points a branch, one level of switching, 2 backlash
//! values; a stability chart of at most 4 × 4 cells), `tests/` is the repository's, and `basins` planes are at most 24 × 24 cells of 60 + 16
//! periods. A command's expected exit code is 0 unless its comment says `exit N`. Lines of other
//! programs (`bash .ci/run`, `sbatch`, `python3`, …) are not run; a program the test does not
//! know is a failure, so that no new command escapes it.

use crate::common::{repo, scratch};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Programs whose lines in a guide block are shown, not run (they need a cluster, a network or
/// the whole test suite). Anything else but `facegear` is a failure of this test.
const NOT_RUN: &[&str] =
    &["bash", "sh", "sbatch", "squeue", "scontrol", "tail", "parallel", "python3", "cargo"];

/// The pages whose commands run: the README and every guide page.
fn command_pages(root: &Path) -> Vec<PathBuf> {
    let mut pages = vec![root.join("README.md")];
    let mut guide: Vec<PathBuf> = std::fs::read_dir(root.join("docs/guide"))
        .expect("docs/guide")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    guide.sort();
    pages.extend(guide);
    pages
}

/// Every Markdown file of the repository (not under hidden directories or `target/`).
fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(dir).expect("read dir").map(|e| e.expect("entry").path()).collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        if path.is_dir() {
            if !name.starts_with('.') && name != "target" && !path.ends_with("results/figures") {
                markdown_files(&path, out);
            }
        } else if name.ends_with(".md") {
            out.push(path);
        }
    }
}

/// A fenced code block: its info string (`sh`, `toml`, …), the line it starts on (1-based, the
/// fence's) and its lines.
struct Block {
    lang: String,
    line: usize,
    lines: Vec<String>,
}

/// The prose lines (outside fences, with their 1-based numbers) and the fenced blocks of a page.
fn split_page(text: &str) -> (Vec<(usize, &str)>, Vec<Block>) {
    let mut prose = Vec::new();
    let mut blocks = Vec::new();
    let mut open: Option<Block> = None;
    for (i, line) in text.lines().enumerate() {
        let fence = line.trim_start().starts_with("```");
        match (&mut open, fence) {
            (None, true) => {
                let lang = line.trim_start().trim_start_matches('`').trim().to_string();
                open = Some(Block { lang, line: i + 1, lines: Vec::new() });
            }
            (Some(_), true) => blocks.extend(open.take()),
            (Some(b), false) => b.lines.push(line.to_string()),
            (None, false) => prose.push((i + 1, line)),
        }
    }
    assert!(open.is_none(), "an unclosed code fence");
    (prose, blocks)
}

/// `line` without its inline code spans (a link inside backticks is text, not a link).
fn without_code_spans(line: &str) -> String {
    line.split('`').step_by(2).collect::<Vec<_>>().join(" ")
}

/// The targets of the inline links and images of a prose line: `[text](target)`.
fn link_targets(line: &str) -> Vec<String> {
    let line = without_code_spans(line);
    let mut targets = Vec::new();
    let mut rest = line.as_str();
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        let end = after.find(')').unwrap_or(after.len());
        let target = after[..end].split_whitespace().next().unwrap_or_default();
        targets.push(target.trim_matches(|c| c == '<' || c == '>').to_string());
        rest = &after[end..];
    }
    targets
}

/// The anchors of a page's headings, as GitHub makes them: lower case, letters, digits, `_`
/// and `-` kept, spaces to `-`, everything else dropped; a repeated heading gets `-1`, `-2`, ….
fn anchors(text: &str) -> Vec<String> {
    let (prose, _) = split_page(text);
    let mut seen: Vec<String> = Vec::new();
    let mut bases: Vec<String> = Vec::new();
    for (_, line) in prose {
        let Some(title) = line.strip_prefix('#') else { continue };
        let title = title.trim_start_matches('#');
        if !title.starts_with(' ') {
            continue;
        }
        let mut slug = String::new();
        for c in title.trim().chars() {
            if c.is_alphanumeric() || c == '_' || c == '-' {
                slug.extend(c.to_lowercase());
            } else if c == ' ' {
                slug.push('-');
            }
        }
        let n = bases.iter().filter(|b| **b == slug).count();
        seen.push(if n == 0 { slug.clone() } else { format!("{slug}-{n}") });
        bases.push(slug);
    }
    seen
}

#[test]
fn every_relative_link_of_the_markdown_resolves() {
    let root = repo();
    let mut files = Vec::new();
    markdown_files(&root, &mut files);
    assert!(files.len() > 10, "found only {} Markdown files under {}", files.len(), root.display());
    let mut broken = Vec::new();
    let mut checked = 0;
    for file in &files {
        let text = std::fs::read_to_string(file).expect("read page");
        let (prose, _) = split_page(&text);
        let rel = file.strip_prefix(&root).unwrap_or(file).display().to_string();
        for (n, line) in prose {
            for target in link_targets(line) {
                if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
                    continue;
                }
                checked += 1;
                let (path, anchor) = target.split_once('#').unwrap_or((&target, ""));
                let dest =
                    if path.is_empty() { file.clone() } else { file.parent().unwrap().join(path) };
                if !dest.exists() {
                    broken.push(format!("{rel}:{n}: {target}: no such file"));
                } else if !anchor.is_empty() && dest.extension().is_some_and(|x| x == "md") {
                    let heads = anchors(&std::fs::read_to_string(&dest).expect("read target"));
                    if !heads.iter().any(|h| h == anchor) {
                        broken.push(format!("{rel}:{n}: {target}: no heading #{anchor}"));
                    }
                }
            }
        }
    }
    assert!(checked > 100, "only {checked} links checked: is the link parser broken?");
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn a_toml_block_that_names_a_file_is_that_file() {
    let root = repo();
    let mut named = 0;
    for page in command_pages(&root) {
        let text = std::fs::read_to_string(&page).expect("read page");
        for block in split_page(&text).1.iter().filter(|b| b.lang == "toml") {
            let Some(path) = block.lines.first().and_then(|l| l.strip_prefix("# ")) else {
                continue;
            };
            if path.contains(' ') || !path.ends_with(".toml") {
                continue;
            }
            named += 1;
            let file = std::fs::read_to_string(root.join(path))
                .unwrap_or_else(|e| panic!("{}:{}: {path}: {e}", page.display(), block.line));
            let shown = block.lines.join("\n") + "\n";
            assert_eq!(shown, file, "{}:{}: the block is not {path}", page.display(), block.line);
        }
    }
    assert!(named > 0, "no toml block names its file (README's first sweep should)");
}

/// `text` (a sweep file) made cheap to run: see the module docs.
fn shrink(text: &str) -> String {
    use toml::Value;
    let mut doc: toml::Table = text.parse().expect("a shipped sweep file parses");
    let continuation = doc.contains_key("continuation");
    let stability = doc.contains_key("stability");
    if let Some(Value::Table(grid)) = doc.get_mut("grid") {
        for (key, value) in grid.iter_mut() {
            if key != "direction" && key != "chain" {
                shrink_axis(value);
            }
        }
    }
    let table = |doc: &mut toml::Table, name: &str| -> toml::Table {
        match doc.remove(name) {
            Some(Value::Table(t)) => t,
            _ => toml::Table::new(),
        }
    };
    let cap = |t: &mut toml::Table, key: &str, most: i64, absent: Option<i64>| {
        let v = t.get(key).and_then(Value::as_integer).or(absent);
        if let Some(v) = v {
            t.insert(key.to_string(), Value::Integer(v.min(most)));
        }
    };
    let mut solver = table(&mut doc, "solver");
    cap(&mut solver, "steps_per_period", 64, None);
    doc.insert("solver".into(), Value::Table(solver));
    if continuation {
        let mut c = table(&mut doc, "continuation");
        cap(&mut c, "max_points", 30, Some(30));
        if c.get("switch").and_then(Value::as_bool) != Some(false) {
            cap(&mut c, "switch_depth", 1, Some(1));
        }
        if let Some(Value::Table(omega)) = c.get_mut("omega") {
            let start = omega.get("start").and_then(Value::as_float).expect("omega.start");
            let stop = omega.get("stop").and_then(Value::as_float).expect("omega.stop");
            omega.insert("stop".into(), Value::Float(stop.min(start + 0.1)));
        }
        if let Some(Value::Array(b)) = c.get_mut("backlash") {
            b.truncate(2);
        }
        doc.insert("continuation".into(), Value::Table(c));
    } else if stability {
        let mut c = table(&mut doc, "stability");
        for key in ["omega", "values"] {
            if let Some(axis) = c.get_mut(key) {
                shrink_axis(axis);
            }
        }
        doc.insert("stability".into(), Value::Table(c));
    } else {
        let mut a = table(&mut doc, "analysis");
        cap(&mut a, "transient_periods", 40, Some(40));
        cap(&mut a, "record_periods", 16, Some(16));
        let transient = a["transient_periods"].clone();
        a.insert("max_transient_periods".into(), transient);
        let record = a["record_periods"].as_integer().expect("record_periods");
        cap(&mut a, "max_period", record / 2, None);
        cap(&mut a, "initial_states", 3, None);
        doc.insert("analysis".into(), Value::Table(a));
        let mut plan = table(&mut doc, "plan");
        plan.insert("chunk_size".into(), Value::Integer(1));
        doc.insert("plan".into(), Value::Table(plan));
    }
    toml::to_string(&doc).expect("serialise the shrunk sweep file")
}

/// A grid axis with at most 4 values per range and the first 2 entries of a list.
fn shrink_axis(value: &mut toml::Value) {
    match value {
        toml::Value::Table(range) => {
            if let Some(n) = range.get("count").and_then(toml::Value::as_integer) {
                range.insert("count".into(), toml::Value::Integer(n.min(4)));
            }
        }
        toml::Value::Array(items) => {
            items.truncate(2);
            items.iter_mut().for_each(shrink_axis);
        }
        _ => {}
    }
}

/// One command line of a guide block made cheap (the sweep-less `sweep` gets the shrunk default
/// file; `basins` planes shrink) and its expected exit code; `None` for a line of another
/// program that is shown, not run. Err for a program this test does not know.
fn command(line: &str) -> Result<Option<(String, i32)>, String> {
    let line = line.replace("cargo run --release --bin facegear -- ", "facegear ");
    let (cmd, comment) = match line.find(" #") {
        Some(at) => (line[..at].trim().to_string(), line[at..].to_string()),
        None => (line.trim().to_string(), String::new()),
    };
    let mut words: Vec<String> = cmd.split_whitespace().map(str::to_string).collect();
    match words.first().map(String::as_str) {
        Some("facegear") => {}
        Some(w) if NOT_RUN.contains(&w) => return Ok(None),
        _ => return Err(format!("a command of an unknown program: {line}")),
    }
    if words.get(1).is_some_and(|w| w == "sweep") && words.get(2).is_none_or(|w| w.starts_with('-'))
    {
        words.insert(2, "sweeps/default.toml".into());
    }
    let basins = words.iter().any(|w| w == "basins");
    if basins {
        if words.get(1).is_some_and(|w| w == "basins") && !words.iter().any(|w| w == "--grid") {
            words.extend(["--grid".into(), "16x16".into()]);
        }
        for i in 1..words.len() {
            let cap = match words[i - 1].as_str() {
                "--transient" => 60,
                "--record" => 16,
                "--grid" => {
                    let (n, m) = words[i].split_once('x').expect("--grid NxM");
                    let side = |s: &str| s.parse::<u32>().expect("a grid side").min(24);
                    words[i] = format!("{}x{}", side(n), side(m));
                    continue;
                }
                _ => continue,
            };
            let v: u64 = words[i].parse().expect("a period count");
            words[i] = v.min(cap).to_string();
        }
    }
    let expect = comment
        .split("exit ")
        .nth(1)
        .and_then(|t| t.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    Ok(Some((words.join(" "), expect)))
}

/// A scratch directory for one page: the shrunk sweep files, the repository's `tests/`, and
/// `bin/facegear` (the test binary).
fn page_dir(root: &Path, name: &str) -> PathBuf {
    let dir = scratch(&format!("docs-{name}"));
    std::fs::create_dir_all(dir.join("sweeps")).expect("sweeps dir");
    for entry in std::fs::read_dir(root.join("sweeps")).expect("sweeps/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|x| x == "toml") {
            let text = std::fs::read_to_string(&path).expect("read sweep file");
            std::fs::write(dir.join("sweeps").join(path.file_name().unwrap()), shrink(&text))
                .expect("write shrunk sweep file");
        }
    }
    std::os::unix::fs::symlink(root.join("tests"), dir.join("tests")).expect("link tests/");
    std::fs::create_dir_all(dir.join("bin")).expect("bin dir");
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_facegear"), dir.join("bin/facegear"))
        .expect("link the binary");
    dir
}

/// Runs every command of one page in order; the failures, each with its output.
fn run_page(root: &Path, page: &Path) -> (usize, Vec<String>) {
    let name = page.file_stem().and_then(|s| s.to_str()).expect("page name");
    let dir = page_dir(root, name);
    let path =
        format!("{}:{}", dir.join("bin").display(), std::env::var("PATH").unwrap_or_default());
    let text = std::fs::read_to_string(page).expect("read page");
    let rel = page.strip_prefix(root).unwrap_or(page).display().to_string();
    let (mut ran, mut failures) = (0, Vec::new());
    for block in split_page(&text).1.iter().filter(|b| b.lang == "sh" || b.lang == "bash") {
        let joined = block.lines.join("\n").replace("\\\n", " ");
        for line in joined.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')) {
            let (cmd, expect) = match command(line) {
                Ok(Some(c)) => c,
                Ok(None) => continue,
                Err(e) => {
                    failures.push(format!("{rel}:{}: {e}", block.line));
                    continue;
                }
            };
            ran += 1;
            let out = Command::new("bash")
                .args(["-c", &cmd])
                .current_dir(&dir)
                .env("PATH", &path)
                .env_remove("SLURM_ARRAY_TASK_ID")
                .env_remove("JOB_COMPLETION_INDEX")
                .output()
                .expect("spawn bash");
            if out.status.code() != Some(expect) {
                let err = String::from_utf8_lossy(&out.stderr);
                let tail: Vec<&str> = err.lines().rev().take(6).collect();
                failures.push(format!(
                    "{rel}:{}: `{cmd}` exited {:?}, expected {expect}:\n    {}",
                    block.line,
                    out.status.code(),
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n    ")
                ));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    (ran, failures)
}

#[test]
fn every_command_of_the_readme_and_the_guide_runs() {
    let root = repo();
    let pages = command_pages(&root);
    assert!(pages.len() >= 9, "README.md and the eight guide pages, found {}", pages.len());
    let results: Vec<(usize, Vec<String>)> = std::thread::scope(|s| {
        let handles: Vec<_> = pages.iter().map(|p| s.spawn(|| run_page(&root, p))).collect();
        handles.into_iter().map(|h| h.join().expect("page thread")).collect()
    });
    for (page, (ran, _)) in pages.iter().zip(&results) {
        assert!(*ran > 0, "{}: no facegear command ran", page.display());
    }
    let failures: Vec<String> = results.into_iter().flat_map(|(_, f)| f).collect();
    assert!(
        failures.is_empty(),
        "{} failing doc command(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}
