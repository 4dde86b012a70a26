//! Helpers shared by the end-to-end tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `facegear` binary built for this test run.
pub fn facegear() -> Command {
    Command::new(env!("CARGO_BIN_EXE_facegear"))
}

/// Runs `facegear` with `args`, returning its output.
pub fn run(args: &[&str]) -> Output {
    facegear().args(args).output().expect("spawn facegear")
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("repo root")
}

/// `../shared/` beside the checkout.
pub fn shared() -> PathBuf {
    repo().join("../shared")
}

/// A fresh, empty scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("facegear-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The reference results of the independent implementation (`shared/reference/`).
pub fn reference() -> serde_json::Value {
    let text = std::fs::read_to_string(shared().join("reference/regimes_default.json")).expect("reference");
    serde_json::from_str(&text).expect("reference json")
}

/// Reference (λ, λ') section points for one frequency key such as "1.03".
pub fn reference_points(omega_key: &str) -> Vec<(f64, f64)> {
    reference()["results"][omega_key]["poincare_lam_dlam"]
        .as_array()
        .expect("points")
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}
