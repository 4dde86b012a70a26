//! Fuzz target: sweep-file and parameter-file parsing and validation must never panic.
//!
//! Every input is tried as a sweep file (`plan_from_str`, then the plan's shard, estimate and
//! unit description when it is valid), as a continuation file (`continuation_from_str`), as a
//! TOML and a JSON parameter file (`params_from_str`, `param_set_from_str`), and its first line
//! as a `--shard` value. `fuzz_regression_inputs_parse_without_panicking` (tests/reliability.rs)
//! makes the same calls on the regression corpus tests/data/fuzz/.
//! Errors are fine (they are the point); a panic, an abort or a hang is a finding.
#![no_main]

use std::path::Path;

use facegear_planner::{
    continuation_from_str, param_set_from_str, params_from_str, parse_shard, plan_from_str, Format,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // A `model.params` file is looked up here: a directory that does not exist, so a named file
    // is an error, never a read of something on the fuzzing machine.
    let base = Path::new("/nonexistent/facegear-fuzz");
    if let Ok(plan) = plan_from_str(text, "fuzz.toml", base) {
        let _ = plan.estimate();
        let _ = plan.describe_units();
        for n in [1, 2, 3] {
            for k in 0..n {
                let _ = plan.shard(k, n);
            }
        }
    }
    let _ = continuation_from_str(text, "fuzz.toml", base);
    let _ = params_from_str(text, Format::Toml, "fuzz.toml");
    let _ = params_from_str(text, Format::Json, "fuzz.json");
    let _ = param_set_from_str(text, Format::Toml, "fuzz.toml");
    let _ = param_set_from_str(text, Format::Json, "fuzz.json");
    // `--shard K/N` strings: the first line of the input.
    let _ = parse_shard(text.lines().next().unwrap_or(""));
});
