//! Records the git revision the binary was built from, for every dataset's manifest.
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    Command::new("git")
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn main() {
    let rev = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = git(&["--no-optional-locks", "status", "--porcelain", "--untracked-files=no"])
        .is_some_and(|s| !s.is_empty());
    println!("cargo:rustc-env=FACEGEAR_GIT_REV={rev}{}", if dirty { "-dirty" } else { "" });
    // Rebuilt when HEAD moves: the HEAD file, the branch it names, packed refs and the index,
    // wherever git keeps them (a worktree's .git is a file naming its own directory). A path
    // that does not exist would make cargo rerun this script, and rebuild the crate, every time.
    let mut watch = Vec::new();
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        watch.push(format!("{dir}/HEAD"));
        watch.push(format!("{dir}/index"));
    }
    if let Some(common) = git(&["rev-parse", "--path-format=absolute", "--git-common-dir"]) {
        watch.push(format!("{common}/packed-refs"));
        if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
            watch.push(format!("{common}/{branch}"));
        }
    }
    watch.retain(|p| std::path::Path::new(p).exists());
    for path in &watch {
        println!("cargo:rerun-if-changed={path}");
    }
    if watch.is_empty() {
        // Not a git checkout (a source tarball): the revision is "unknown" for good.
        println!("cargo:rerun-if-changed=build.rs");
    }
}
