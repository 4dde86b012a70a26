//! Unit tests across the crate: bad inputs (data-driven), shipped files, purity of the plan,
//! job ids, units, shards, spacing and the physical set.

use std::path::{Path, PathBuf};

use facegear_core::{Params, PhysicalParams};

use crate::*;

// ---------------------------------------------------------------------------------------------
// Helpers

/// `tests/data/params/<file>`: the reference parameter files kept in the repository.
fn data_params(file: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/params/")).join(file)
}

fn sweeps_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../sweeps"))
}

fn plan(text: &str) -> Plan {
    plan_from_str(text, "t.toml", Path::new(".")).unwrap_or_else(|e| panic!("{e}\n---\n{text}"))
}

/// A sweep must fail with a message containing `expected`.
fn check(input: &str, expected: &str) {
    let base = data_params("default.json");
    let base = base.parent().unwrap();
    match plan_from_str(input, "t.toml", base) {
        Ok(_) => panic!("accepted, expected an error containing {expected:?}:\n{input}"),
        Err(e) => {
            let s = e.to_string();
            assert!(s.contains(expected), "got:      {s}\nexpected: {expected}\ninput:\n{input}");
            assert!(e.key().is_some() || matches!(e, PlanError::Syntax { .. }), "no key: {s}");
        }
    }
}

/// A parameter text must fail with a message containing `expected`.
fn check_params(input: &str, format: Format, expected: &str) {
    let origin = match format {
        Format::Toml => "p.toml",
        Format::Json => "p.json",
    };
    match params_from_str(input, format, origin) {
        Ok(_) => panic!("accepted, expected an error containing {expected:?}:\n{input}"),
        Err(e) => {
            let s = e.to_string();
            assert!(s.contains(expected), "got:      {s}\nexpected: {expected}\ninput:\n{input}");
        }
    }
}

const G: &str = "name = \"x\"\n[grid]\n";

fn rel(a: f64, b: f64) -> f64 {
    if b == 0.0 {
        a.abs()
    } else {
        ((a - b) / b).abs()
    }
}

fn assert_params_close(p: &Params, d: &Params, tol: f64) {
    let s = |p: &Params| {
        let mut v = vec![
            p.alpha_deg,
            p.delta_deg,
            p.mu1,
            p.mu2,
            p.kappa_y1,
            p.zeta_y1,
            p.kappa_z1,
            p.zeta_z1,
            p.kappa_y2,
            p.zeta_y2,
            p.kappa_z2,
            p.zeta_z2,
            p.kappa_x2,
            p.zeta_x2,
            p.zeta_m,
            p.f1m,
            p.f1v_amp,
            p.f1v_phase,
            p.b,
            p.poly_range,
        ];
        v.extend(p.eps);
        v.extend(p.theta_k);
        v.extend(&p.e_bar);
        v.extend(&p.theta_e);
        v
    };
    let (a, b) = (s(p), s(d));
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(rel(*x, *y) <= tol, "value {i}: {x} vs {y}");
    }
    assert_eq!(p.backlash, d.backlash);
    assert_eq!(p.rot_coupling, d.rot_coupling);
    match (p.poly_coeffs, d.poly_coeffs) {
        (Some(x), Some(y)) => {
            for i in 0..4 {
                assert!(rel(x[i], y[i]) <= tol.max(1e-9), "poly {i}: {} vs {}", x[i], y[i]);
            }
        }
        (None, None) => {}
        other => panic!("poly_coeffs differ: {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Bad sweep files: each names the key, and the line.

#[test]
fn bad_sweeps_name_key_and_line() {
    let cases: &[(&str, &str)] = &[
        // structure and names
        ("nmae = \"x\"\n", "t.toml:1: nmae: unknown key `nmae` (did you mean `name`?)"),
        ("[grid]\nomega = [1.0]\n", "name: is required"),
        ("name = \"a b\"\n[grid]\nomega = [1.0]\n", "t.toml:1: name: must be 1 to 128 characters"),
        ("name = \"..\"\n[grid]\nomega = [1.0]\n", "t.toml:1: name: must be"),
        ("name = 3\n", "t.toml:1: name: expected a string, got an integer"),
        ("name = \"x\"\n", "grid: is required"),
        ("name = \"x\"\ngrid = 3\n", "t.toml:2: grid: expected a table, got an integer"),
        ("name = \"x\"\n[grid\nomega = [1.0]\n", "t.toml:2: invalid TOML"),
        ("name = \"x\"\nname = \"y\"\n", "t.toml:2: invalid TOML"),
        // grid
        ("name = \"x\"\n[grid]\nomgea = [1.0]\n", "t.toml:3: grid.omgea: unknown key `omgea` (did you mean `omega`?)"),
        ("name = \"x\"\n[grid]\ndirection = \"up\"\n", "t.toml:2: grid.omega: is required"),
        ("name = \"x\"\n[grid]\nomega = { start = 0.5, stop = 2.5, count = 0 }\n", "t.toml:3: grid.omega.count: must be >= 1, got 0"),
        ("name = \"x\"\n[grid]\nomega = { start = 0.5, stop = 2.5, count = 10.0 }\n", "t.toml:3: grid.omega.count: expected an integer, got the float 10"),
        ("name = \"x\"\n[grid]\nomega = { start = 0.5, stop = 2.5 }\n", "t.toml:3: grid.omega.count: is required"),
        ("name = \"x\"\n[grid]\nomega = { start = 0.5, stop = 2.5, count = 3, step = 1 }\n", "t.toml:3: grid.omega.step: unknown key `step` (did you mean `stop`?)"),
        ("name = \"x\"\n[grid]\nomega = [1.0, 0.0]\n", "t.toml:3: grid.omega[1]: must be > 0, got 0"),
        ("name = \"x\"\n[grid]\nomega = [\n  1.0,\n  -2.0,\n]\n", "t.toml:5: grid.omega[1]: must be > 0, got -2"),
        ("name = \"x\"\n[grid]\nomega = { start = -1.0, stop = 2.0, count = 3 }\n", "t.toml:3: grid.omega.start: must be > 0, got -1"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\nbacklash = [-0.5]\n", "t.toml:4: grid.backlash[0]: must be >= 0, got -0.5"),
        ("name = \"x\"\n[grid]\nomega = { start = 2.5, stop = 0.5, count = 3 }\n", "t.toml:3: grid.omega.start: start (2.5) must be <= stop (0.5)"),
        ("name = \"x\"\n[grid]\nomega = { start = 1.0, stop = 1.0, count = 3 }\n", "t.toml:3: grid.omega.count: start == stop (1) gives one value, but count = 3"),
        ("name = \"x\"\n[grid]\nomega = [1.0, 2.0, 1.0]\n", "t.toml:3: grid.omega: duplicate value 1"),
        ("name = \"x\"\n[grid]\nomega = [{ start = 1.0, stop = 2.0, count = 11 }, 1.5]\n", "grid.omega: duplicate value 1.5 (`grid.omega[0][5]` and `grid.omega[1]`)"),
        ("name = \"x\"\n[grid]\nomega = { start = 1.0, stop = 1.0000000000001, count = 3 }\n", "grid.omega: duplicate value"),
        ("name = \"x\"\n[grid]\nomega = []\n", "t.toml:3: grid.omega: the list is empty"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\nbacklash = { start = 0.0, stop = 2.0, count = 3, spacing = \"log\" }\n", "t.toml:4: grid.backlash.start: log spacing needs start > 0, got 0"),
        ("name = \"x\"\n[grid]\nomega = { start = 1.0, stop = 2.0, count = 3, spacing = \"geometric\" }\n", "t.toml:3: grid.omega.spacing: expected \"linear\" or \"log\", got \"geometric\""),
        ("name = \"x\"\n[grid]\nomega = [nan]\n", "t.toml:3: grid.omega[0]: must be a finite number, got NaN"),
        ("name = \"x\"\n[grid]\nomega = { start = 1.0, stop = inf, count = 3 }\n", "t.toml:3: grid.omega.stop: must be a finite number, got inf"),
        ("name = \"x\"\n[grid]\nomega = 1979-05-27\n", "t.toml:3: grid.omega: expected a list of values or { start, stop, count }, got a date-time"),
        ("name = \"x\"\n[grid]\nomega = [\"1.0\"]\n", "t.toml:3: grid.omega[0]: expected a number, got a string"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\ndirection = \"upward\"\n", "t.toml:4: grid.direction: expected \"independent\", \"up\", \"down\" or \"both\", got \"upward\""),
        ("name = \"x\"\n[grid]\nomega = { start = 0.5, stop = 2.5, count = 5000000 }\nbacklash = [1.0, 2.0, 3.0]\n", "grid.omega: the grid has 15000000 jobs"),
        // solver
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nmethod = \"euler\"\n", "t.toml:5: solver.method: expected \"gear\", \"dp5\", \"rk4\", \"rk6\", \"rk8\" or \"affine\", got \"euler\""),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[model]\nbacklash = \"poly7\"\n[solver]\nmethod = \"affine\"\n", "t.toml:7: solver.method: \"affine\" propagates the exact dead zone only (it is piecewise linear), but the model's backlash = \"poly7\"; use backlash = \"deadzone\" or another method"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nrtol = 0.0\n", "t.toml:5: solver.rtol: must be in (0, 1), got 0"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\natol = -1e-9\n", "t.toml:5: solver.atol: must be > 0, got -0.000000001"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nsteps_per_period = 2\n", "t.toml:5: solver.steps_per_period: must be >= 4, got 2"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nmax_steps = 0\n", "t.toml:5: solver.max_steps: must be >= 1, got 0"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nsteps = 100\n", "t.toml:5: solver.steps: unknown key `steps` (did you mean `steps_per_period`?)"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nmax_step = 0.0\n", "t.toml:5: solver.max_step: must be in [1e-4, 10], got 0"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nmax_step = nan\n", "t.toml:5: solver.max_step: must be a finite number, got NaN"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nsteps_per_period = 128\nmax_step = 0.05\n", "t.toml:6: solver.max_step: rk4 takes either steps_per_period (fixed) or max_step (steps per period from ω_h), not both"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[solver]\nmethod = \"rk8\"\nsteps_per_period = 16\nmax_step = 0.4\n", "t.toml:7: solver.max_step: rk8 takes either steps_per_period (fixed) or max_step (steps per period from ω_h), not both"),
        // analysis
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[analysis]\nrecord_periods = 4\n", "t.toml:5: analysis.record_periods: must be >= 8, got 4"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[analysis]\ntransient_periods = -1\n", "t.toml:5: analysis.transient_periods: must be >= 0, got -1"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[analysis]\ntransient_periods = 100000000\n", "t.toml:5: analysis.transient_periods: must be <= 10000000"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[analysis]\ntransient = 100\n", "t.toml:5: analysis.transient: unknown key `transient` (did you mean `transient_periods`?)"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[analysis]\nrecord_periods = 16\nmax_period = 32\n", "t.toml:6: analysis.max_period: must be <= record_periods / 2 = 8"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[analysis]\nlyapunov = \"yes\"\n", "t.toml:5: analysis.lyapunov: expected true or false, got a string"),
        // output
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[output]\nstates = [\"lambda\"]\n", "t.toml:5: output.states[0]: unknown state `lambda` (did you mean `lam`?)"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[output]\nstates = [\"lam\", \"dy3\"]\n", "t.toml:5: output.states[1]: unknown state `dy3`"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[output]\nstates = [\"lam\", \"lam\"]\n", "t.toml:5: output.states[1]: state `lam` is listed twice"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[output]\nstates = []\n", "t.toml:5: output.states: the list is empty"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[output]\nstates = \"some\"\n", "t.toml:5: output.states: expected \"all\" or a list"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[output]\ndir = \"\"\n", "t.toml:5: output.dir: must not be empty"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[output]\npath = \"a\"\n", "t.toml:5: output.path: unknown key `path`"),
        // plan
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[plan]\nchunk_size = 0\n", "t.toml:5: plan.chunk_size: must be >= 1, got 0"),
        ("name = \"x\"\n[grid]\nomega = [1.0]\n[plan]\nwarmup = -2\n", "t.toml:5: plan.warmup: must be >= 0, got -2"),
        // model
        ("name = \"x\"\n[model]\nkapa_y1 = 1.0\n[grid]\nomega = [1.0]\n", "t.toml:3: model.kapa_y1: unknown key `kapa_y1` (did you mean `kappa_y1`?)"),
        ("name = \"x\"\n[model]\nmu1 = -1.0\n[grid]\nomega = [1.0]\n", "t.toml:3: model.mu1: must be > 0, got -1"),
        ("name = \"x\"\n[model]\nzeta_m = nan\n[grid]\nomega = [1.0]\n", "t.toml:3: model.zeta_m: must be a finite number, got NaN"),
        ("name = \"x\"\n[model]\nb = -1\n[grid]\nomega = [1.0]\n", "t.toml:3: model.b: must be >= 0, got -1"),
        ("name = \"x\"\n[model]\neps = [0.1, 0.1]\n[grid]\nomega = [1.0]\n", "t.toml:3: model.eps: must have 5 values, got 2"),
        ("name = \"x\"\n[model]\neps = [0.5, 0.5, 0.1, 0.0, 0.0]\n[grid]\nomega = [1.0]\n", "t.toml:3: model.eps: the sum of the stiffness harmonics must be < 1"),
        ("name = \"x\"\n[model]\ntheta_k = [0.0, 0.0, 0.0, 0.0, inf]\n[grid]\nomega = [1.0]\n", "t.toml:3: model.theta_k[4]: must be a finite number, got inf"),
        ("name = \"x\"\n[model]\ne_bar = [0.1]\n[grid]\nomega = [1.0]\n", "t.toml:3: model.e_bar: `e_bar` (1 values) and `theta_e` (2 values) must have the same length"),
        ("name = \"x\"\n[model]\nbacklash = \"dead\"\n[grid]\nomega = [1.0]\n", "t.toml:3: model.backlash: expected \"deadzone\" or \"poly7\", got \"dead\""),
        ("name = \"x\"\n[model]\nrot_coupling = 1\n[grid]\nomega = [1.0]\n", "t.toml:3: model.rot_coupling: expected a string, got an integer"),
        ("name = \"x\"\n[model]\npoly_coeffs = [1.0, 2.0]\n[grid]\nomega = [1.0]\n", "t.toml:3: model.poly_coeffs: must have 4 values, got 2"),
        ("name = \"x\"\n[model]\nkm = 2e8\n[grid]\nomega = [1.0]\n", "t.toml:3: model.km: is a physical parameter: put it in the `model.physical` table"),
        ("name = \"x\"\n[model]\nmu1 = 0.2\n[model.physical]\nkm = 2e8\n[grid]\nomega = [1.0]\n", "t.toml:3: model.mu1: cannot be combined with the physical set `model.physical` (line 4)"),
        ("name = \"x\"\n[model.physical]\nI1 = -1.0\n[grid]\nomega = [1.0]\n", "t.toml:3: model.physical.I1: must be > 0, got -1"),
        ("name = \"x\"\n[model.physical]\ni1 = 1.0\n[grid]\nomega = [1.0]\n", "t.toml:3: model.physical.i1: unknown key `i1` (did you mean `I1`?)"),
        ("name = \"x\"\n[model.physical]\nmu1 = 1.0\n[grid]\nomega = [1.0]\n", "t.toml:3: model.physical.mu1: unknown key `mu1`"),
        ("name = \"x\"\n[model.physical]\nAk = [2e8, 0, 0, 0, 0]\n[grid]\nomega = [1.0]\n", "model.physical.eps: the sum of the stiffness harmonics must be < 1 (mesh stiffness stays positive), got 1 (derived from the physical set)"),
        ("name = \"x\"\n[model]\nparams = \"default.json\"\n[model.physical]\nkm = 2e8\n[grid]\nomega = [1.0]\n", "t.toml:4: model.physical: cannot be combined with `model.params` (line 3)"),
        ("name = \"x\"\n[model]\nparams = \"does-not-exist.json\"\n[grid]\nomega = [1.0]\n", "t.toml:3: model.params: cannot read"),
        ("name = \"x\"\n[model]\nparams = \"default.yaml\"\n[grid]\nomega = [1.0]\n", "t.toml:3: model.params: "),
        ("name = \"x\"\n[model]\nparams = 3\n[grid]\nomega = [1.0]\n", "t.toml:3: model.params: expected a string, got an integer"),
        ("name = \"x\"\nmodel = [1]\n[grid]\nomega = [1.0]\n", "t.toml:2: model: expected a table, got a list"),
    ];
    assert!(cases.len() >= 25);
    for (input, expected) in cases {
        check(input, expected);
    }
}

#[test]
fn bad_param_files_name_the_key() {
    use Format::{Json, Toml};
    let cases: &[(&str, Format, &str)] = &[
        (
            "kapa_y1 = 1.0\n",
            Toml,
            "p.toml:1: kapa_y1: unknown key `kapa_y1` (did you mean `kappa_y1`?)",
        ),
        ("mu2 = 0.1\nmu1 = nan\n", Toml, "p.toml:2: mu1: must be a finite number, got NaN"),
        ("kappa_x2 = -inf\n", Toml, "p.toml:1: kappa_x2: must be a finite number, got -inf"),
        ("alpha_deg = 95.0\n", Toml, "p.toml:1: alpha_deg: must be in (0, 90) degrees, got 95"),
        ("eps = \"x\"\n", Toml, "p.toml:1: eps: expected a list, got a string"),
        ("[physical]\nAk = [0.1]\n", Toml, "p.toml:2: physical.Ak: must have 5 values, got 1"),
        ("[physical]\nkm = 2e8\n[other]\n", Toml, "p.toml:3: other: unknown key `other`"),
        (
            "b = 1.0\n[physical]\nkm = 2e8\n",
            Toml,
            "p.toml:1: b: cannot be combined with the physical set `physical` (line 2)",
        ),
        ("{\"mu1\": \"a\"}", Json, "p.json: mu1: expected a number, got a string"),
        (
            "{\"km\": 2e8, \"mu1\": 0.2}",
            Json,
            "p.json: mu1: is dimensionless but this set is physical (it has `km`)",
        ),
        (
            "{\"physical\": {\"km\": 2e8}, \"zeta_m\": 0.05}",
            Json,
            "p.json: zeta_m: cannot be combined with the physical set",
        ),
        (
            "{\"physical\": {\"kmm\": 2e8}}",
            Json,
            "p.json: physical.kmm: unknown key `kmm` (did you mean `km`?)",
        ),
        ("{\"physical\": 3}", Json, "p.json: physical: expected a table, got an integer"),
        ("{\"poly_coeffs\": [1, 2, 3]}", Json, "p.json: poly_coeffs: must have 4 values, got 3"),
        (
            "{\"poly_coeffs\": \"auto\"}",
            Json,
            "p.json: poly_coeffs: expected [a1, a3, a5, a7] or \"fit\"",
        ),
        (
            "{\"rot_coupling\": \"energy\"}",
            Json,
            "p.json: rot_coupling: expected \"paper\" or \"consistent\", got \"energy\"",
        ),
        (
            "{\"e_bar\": [1, 2, 3]}",
            Json,
            "p.json: e_bar: `e_bar` (3 values) and `theta_e` (2 values) must have the same length",
        ),
        ("{\"M1\": 0}", Json, "p.json: M1: must be > 0, got 0"),
        ("{\"mu1\": 0.2,\n \"mu2\": }", Json, "p.json:2: invalid JSON"),
        ("[1, 2]", Json, "p.json: expected a JSON object at the top, got a list"),
        ("{\"f1v_amp\": true}", Json, "p.json: f1v_amp: expected a number, got a boolean"),
    ];
    for (input, format, expected) in cases {
        check_params(input, *format, expected);
    }
}

#[test]
fn load_params_needs_a_known_extension() {
    let e = load_params(Path::new("params.yaml")).unwrap_err().to_string();
    assert!(e.contains("must end in .toml or .json"), "{e}");
    let e = load_params(Path::new("/nonexistent/params.toml")).unwrap_err().to_string();
    assert!(e.contains("cannot read"), "{e}");
}

#[test]
fn error_inside_a_named_params_file_points_into_that_file() {
    let dir = std::env::temp_dir().join(format!("facegear-planner-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.toml"), "# a comment\nzeta_m = 0.05\nkappa_zz = 1.0\n").unwrap();
    std::fs::write(dir.join("good.toml"), "zeta_m = 0.07\nb = 1.25\n").unwrap();
    let sweep = "name = \"x\"\n[model]\nparams = \"bad.toml\"\n[grid]\nomega = [1.0]\n";
    let e = plan_from_str(sweep, "t.toml", &dir).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("bad.toml:3: kappa_zz: unknown key"), "{s}");
    // A good file, with an override on top and the grid's default backlash from the file.
    let sweep =
        "name = \"x\"\n[model]\nparams = \"good.toml\"\nzeta_y1 = 0.03\n[grid]\nomega = [1.0]\n";
    let p = plan_from_str(sweep, "t.toml", &dir).unwrap();
    assert_eq!(p.params.zeta_m, 0.07);
    assert_eq!(p.params.zeta_y1, 0.03);
    assert_eq!(p.grid.backlashes, vec![1.25]);
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------
// Parameter files that must load.

#[test]
fn reference_default_json_is_the_default() {
    let p = load_params(&data_params("default.json")).unwrap();
    assert_eq!(p, Params::default());
}

#[test]
fn reference_dimensional_json_maps_onto_the_default() {
    let p = load_params(&data_params("dimensional.json")).unwrap();
    assert_params_close(&p, &Params::default(), 1e-12);
}

#[test]
fn physical_set_round_trip() {
    // Nested JSON form of dimensional.json = its flat form.
    let flat_text = std::fs::read_to_string(data_params("dimensional.json")).unwrap();
    let flat = params_from_str(&flat_text, Format::Json, "d.json").unwrap();
    let nested =
        params_from_str(&format!("{{\"physical\": {flat_text}}}"), Format::Json, "n.json").unwrap();
    assert_eq!(flat, nested);
    // A TOML [physical] table with one key equals PhysicalParams::default() with that key.
    let p = params_from_str(
        "[physical]\nkm = 4e8\ncy1 = 3000.0\nAe = [1e-6]\ntheta_e = [0.5]\n",
        Format::Toml,
        "p.toml",
    )
    .unwrap();
    let d = PhysicalParams::default();
    let phys = PhysicalParams {
        km: 4e8,
        c_support: [3000.0, d.c_support[1], d.c_support[2], d.c_support[3], d.c_support[4]],
        ae: vec![1e-6],
        theta_e: vec![0.5],
        ..d.clone()
    };
    assert_eq!(p, phys.to_dimensionless().unwrap());
    // An empty [physical] table is the physical default, which maps onto the default.
    let p = params_from_str("[physical]\n", Format::Toml, "p.toml").unwrap();
    assert_params_close(&p, &Params::default(), 1e-12);
    // The load keys may accompany a physical set.
    let p = params_from_str("f1v_amp = 0.1\n[physical]\n", Format::Toml, "p.toml").unwrap();
    assert_eq!(p.f1v_amp, 0.1);
    // In a sweep: [model.physical] resolves to the same set.
    let sweep =
        "name = \"x\"\n[model.physical]\nkm = 4e8\ncy1 = 3000.0\nAe = [1e-6]\ntheta_e = [0.5]\n[grid]\nomega = [1.0]\n";
    assert_eq!(plan(sweep).params, phys.to_dimensionless().unwrap());
}

#[test]
fn dimensionless_keys_apply_on_the_default() {
    let p = params_from_str(
        "b = 0\nbacklash = \"poly7\"\nrot_coupling = \"consistent\"\npoly_coeffs = \"fit\"\ne_bar = []\ntheta_e = []\nf1v_amp = 0.2\nf1v_phase = 1.0\n",
        Format::Toml,
        "p.toml",
    )
    .unwrap();
    let d = Params {
        b: 0.0,
        backlash: facegear_core::BacklashModel::Poly7,
        rot_coupling: facegear_core::RotCoupling::Consistent,
        poly_coeffs: None,
        e_bar: Vec::new(),
        theta_e: Vec::new(),
        f1v_amp: 0.2,
        f1v_phase: 1.0,
        ..Params::default()
    };
    assert_eq!(p, d);
    let p = params_from_str("{\"poly_coeffs\": null, \"kappa_y1\": 1}", Format::Json, "p.json")
        .unwrap();
    assert_eq!(p.poly_coeffs, None);
    assert_eq!(p.kappa_y1, 1.0);
    assert_eq!(params_from_str("", Format::Toml, "p.toml").unwrap(), Params::default());
}

#[test]
fn model_params_file_relative_to_the_sweep() {
    let dir = data_params("default.json").parent().unwrap().to_path_buf();
    let sweep =
        "name = \"x\"\n[model]\nparams = \"dimensional.json\"\nb = 1.5\n[grid]\nomega = [1.0]\n";
    let p = plan_from_str(sweep, "t.toml", &dir).unwrap();
    assert_eq!(p.params.b, 1.5);
    assert_eq!(p.grid.backlashes, vec![1.5]);
    assert!(rel(p.params.kappa_y1, Params::default().kappa_y1) < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// The shipped sweep files.

#[test]
fn all_shipped_sweeps_parse() {
    let names = [
        "default",
        "paper-regimes",
        "omega-backlash-map",
        "hysteresis",
        "overnight",
        "bench",
        "damping",
        "load",
        "frequency-response",
    ];
    for name in names {
        let path = sweeps_dir().join(format!("{name}.toml"));
        let p = plan_from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.name, name);
        assert_eq!(p.output.dir, PathBuf::from(format!("results/{name}")));
        assert!(p.unit_count() > 0);
        let est = p.estimate();
        println!(
            "{name}: {} jobs, {} units, {} warm-ups, {:.3e} periods (~{:.2} h on 2 cores at 15 ms/800 periods), {} points rows, ~{:.2} GB; fingerprint {}",
            est.jobs,
            est.units,
            est.warmup_runs,
            est.periods_total as f64,
            est.periods_total as f64 * 0.015 / 800.0 / 2.0 / 3600.0,
            est.points_rows,
            est.output_bytes_estimate as f64 / 1e9,
            p.fingerprint
        );
        println!("  {}", p.describe_units());
    }
}

#[test]
fn shipped_sweeps_have_their_shapes() {
    let load = |n: &str| plan_from_file(&sweeps_dir().join(format!("{n}.toml"))).unwrap();
    let d = load("default");
    assert_eq!(d.job_count(), 401);
    assert_eq!(d.grid.direction, DirectionMode::Up);
    assert_eq!(d.grid.backlashes, vec![Params::default().b]);
    assert_eq!((d.solver.method, d.solver.steps_per_period), (Method::Rk4, 256));
    let r = load("paper-regimes");
    assert_eq!(r.grid.omegas, vec![1.03, 1.22, 1.95, 2.05]);
    assert_eq!((r.analysis.transient_periods, r.analysis.record_periods), (1000, 256));
    assert_eq!(r.output.states, (0..12).collect::<Vec<_>>());
    let m = load("omega-backlash-map");
    assert_eq!((m.grid.omegas.len(), m.grid.backlashes.len()), (81, 15));
    let h = load("hysteresis");
    assert_eq!(h.grid.omegas.len(), 502);
    assert_eq!(h.unit_count(), 2, "one unit per chain");
    let b = load("bench");
    assert_eq!(b.job_count(), 1600);
    assert_eq!(b.analysis.transient_periods + b.analysis.record_periods, 800);
    assert_eq!(b.estimate().periods_total, 1600 * 800);
    let o = load("overnight");
    assert_eq!(o.grid.direction, DirectionMode::Both);
}

#[test]
fn default_sweep_is_the_file() {
    let text = std::fs::read_to_string(sweeps_dir().join("default.toml")).unwrap();
    assert_eq!(DEFAULT_SWEEP, text);
    let p = default_plan().unwrap();
    assert_eq!(p.origin, DEFAULT_ORIGIN);
    assert_eq!(
        p.fingerprint,
        plan_from_file(&sweeps_dir().join("default.toml")).unwrap().fingerprint
    );
}

// ---------------------------------------------------------------------------------------------
// Purity, ids, units, shards.

const BASE: &str = r#"name = "pure"
[grid]
omega = { start = 1.0, stop = 2.0, count = 21 }
backlash = [1.0, 2.0]
direction = "both"
[analysis]
transient_periods = 100
record_periods = 32
"#;

#[test]
fn plan_is_a_pure_function_of_the_text() {
    let a = plan(BASE);
    let b = plan(BASE);
    assert_eq!(a.fingerprint, b.fingerprint);
    assert_eq!(a.fingerprint.len(), 16);
    assert!(a.fingerprint.chars().all(|c| c.is_ascii_hexdigit()));
    assert!(a.jobs().eq(b.jobs()));
    assert!(a.units().eq(b.units()));
    // Comments, blank lines, key order, the origin, the name and the output dir change no row.
    let commented = format!(
        "# a comment\n\n{}\n# trailing\n",
        BASE.replace("count = 21 }", "count = 21 }   # step 0.05")
    );
    assert_eq!(plan(&commented).fingerprint, a.fingerprint);
    let reordered = "[analysis]\nrecord_periods = 32\ntransient_periods = 100\n[grid]\ndirection = \"both\"\nbacklash = [2.0, 1.0]\nomega = { count = 21, stop = 2.0, start = 1.0 }\n";
    assert_eq!(plan(&format!("name = \"pure\"\n{reordered}")).fingerprint, a.fingerprint);
    assert_eq!(plan(&BASE.replace("\"pure\"", "\"other\"")).fingerprint, a.fingerprint);
    assert_eq!(plan(&format!("{BASE}[output]\ndir = \"elsewhere\"\n")).fingerprint, a.fingerprint);
    let other_origin = plan_from_str(BASE, "elsewhere/z.toml", Path::new("/tmp")).unwrap();
    assert_eq!(other_origin.fingerprint, a.fingerprint);
    // Anything that changes rows changes it.
    for changed in [
        BASE.replace("stop = 2.0", "stop = 2.05"),
        BASE.replace("[1.0, 2.0]", "[1.0, 2.5]"),
        BASE.replace("\"both\"", "\"up\""),
        BASE.replace("record_periods = 32", "record_periods = 33"),
        format!("{BASE}[model]\nzeta_m = 0.0542936472457623\n"),
        format!("{BASE}[solver]\nsteps_per_period = 255\n"),
        format!("{BASE}[solver]\nmax_step = 0.05\n"),
        format!("{BASE}[solver]\nmethod = \"rk8\"\n"),
        format!("{BASE}[solver]\nmethod = \"rk6\"\n"),
        format!("{BASE}[output]\nstates = [\"lam\"]\n"),
        format!("{BASE}[plan]\nsegment_length = 7\n"),
    ] {
        assert_ne!(plan(&changed).fingerprint, a.fingerprint, "{changed}");
    }
}

#[test]
fn job_ids_are_stable_and_ordered() {
    let p = plan(BASE);
    let (nw, nb) = (21usize, 2usize);
    assert_eq!(p.job_count(), (nw * nb * 2) as u64);
    assert_eq!(p.jobs().count(), nw * nb * 2);
    assert_eq!(p.job(p.job_count()), None);
    for (i, j) in p.jobs().enumerate() {
        assert_eq!(j.job_id, i as u64);
        let (d, rest) = (i / (nw * nb), i % (nw * nb));
        let (bi, wi) = (rest / nw, rest % nw);
        assert_eq!(j.direction, if d == 0 { Direction::Up } else { Direction::Down });
        assert_eq!(j.backlash, p.grid.backlashes[bi]);
        assert_eq!(j.omega, p.grid.omegas[wi]);
        assert_eq!(p.job(j.job_id), Some(j));
    }
    // Every job is in exactly one unit, with the unit's direction and backlash.
    let mut seen = vec![0u32; p.job_count() as usize];
    for u in p.units() {
        assert_eq!(p.unit_len(u.unit_id), Some(u.jobs.len() as u64));
        for &id in &u.jobs {
            seen[id as usize] += 1;
            assert_eq!(p.job(id).unwrap().direction, u.direction);
            assert_eq!(p.job(id).unwrap().backlash, u.backlash);
        }
    }
    assert_eq!(p.unit(p.unit_count()), None);
    assert_eq!(p.unit_len(p.unit_count()), None);
    assert!(seen.iter().all(|&c| c == 1));
    // Independent: id = backlash index * nw + omega index, chunks within one backlash.
    let q = plan(&BASE.replace("\"both\"", "\"independent\""));
    assert_eq!(q.job_count(), (nw * nb) as u64);
    let j = q.job((nw + 3) as u64).unwrap();
    assert_eq!(j.omega, q.grid.omegas[3]);
    assert_eq!(j.backlash, 2.0);
    assert_eq!(q.unit_count(), 2 * 3); // 21 jobs per backlash in chunks of 8: 8, 8, 5
    assert!(q.units().all(|u| !u.warm_start && u.warmup_omegas.is_empty()));
    assert_eq!(q.unit(2).unwrap().jobs, (16..21).collect::<Vec<u64>>());
    assert_eq!(q.unit(3).unwrap().jobs, (21..29).collect::<Vec<u64>>());
}

#[test]
fn chain_segments_and_warmups() {
    let text = "name = \"c\"\n[grid]\nomega = { start = 1.0, stop = 2.1, count = 23 }\ndirection = \"both\"\n[plan]\nsegment_length = 10\nwarmup = 3\n";
    let p = plan(text);
    let w = |i: usize| p.grid.omegas[i];
    assert_eq!(p.unit_count(), 6);
    let units: Vec<WorkUnit> = p.units().collect();
    // Up: 0..10, 10..20 (warm-up 7, 8, 9), 20..23 (warm-up 17, 18, 19).
    assert_eq!(units[0].jobs, (0..10).collect::<Vec<u64>>());
    assert!(units[0].warmup_omegas.is_empty());
    assert_eq!(units[1].jobs, (10..20).collect::<Vec<u64>>());
    assert_eq!(units[1].warmup_omegas, vec![w(7), w(8), w(9)]);
    assert_eq!(units[2].jobs, vec![20, 21, 22]);
    assert_eq!(units[2].warmup_omegas, vec![w(17), w(18), w(19)]);
    // Down (ids 23..46, omega index = id - 23), run in decreasing omega.
    assert_eq!(units[3].jobs, (13..23).rev().map(|i| 23 + i).collect::<Vec<u64>>());
    assert!(units[3].warmup_omegas.is_empty());
    assert_eq!(units[4].jobs, (3..13).rev().map(|i| 23 + i).collect::<Vec<u64>>());
    assert_eq!(units[4].warmup_omegas, vec![w(15), w(14), w(13)]);
    assert_eq!(units[5].jobs, vec![23 + 2, 23 + 1, 23]);
    assert_eq!(units[5].warmup_omegas, vec![w(5), w(4), w(3)]);
    for u in &units {
        assert!(u.warm_start);
        let om: Vec<f64> = u.jobs.iter().map(|&id| p.job(id).unwrap().omega).collect();
        let ordered =
            om.windows(2)
                .all(|x| if u.direction == Direction::Up { x[0] < x[1] } else { x[0] > x[1] });
        assert!(ordered, "unit {} runs out of order", u.unit_id);
        assert_eq!(u.unit_id as usize, units.iter().position(|v| v == u).unwrap());
    }
    // A warm-up longer than what precedes the segment takes what there is.
    let p = plan(&text.replace("warmup = 3", "warmup = 15"));
    assert_eq!(p.unit(1).unwrap().warmup_omegas.len(), 10);
    assert_eq!(p.estimate().warmup_runs, 2 * (10 + 15));
    let p = plan(&text.replace("warmup = 3", "warmup = 0"));
    assert!(p.units().all(|u| u.warmup_omegas.is_empty()));
    assert!(p.describe_units().contains("segments of up to 10 jobs"));
    let e = p.estimate();
    assert_eq!(e.warmup_runs, 0);
}

#[test]
fn shards_are_disjoint_and_cover_all_units() {
    let p = plan(BASE);
    for n in 1..=9u32 {
        let mut seen = vec![0u32; p.unit_count() as usize];
        for k in 0..n {
            let s = p.shard(k, n).unwrap();
            assert_eq!(s, p.shard(k, n).unwrap());
            assert!(s.windows(2).all(|w| w[0] < w[1]));
            for id in s {
                assert_eq!(id % u64::from(n), u64::from(k));
                seen[id as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "n = {n}");
    }
    let e = p.shard(3, 3).unwrap_err().to_string();
    assert!(e.contains("--shard"), "{e}");
    assert!(p.shard(0, 0).is_err());
    assert!(p.shard(500, 1000).unwrap().is_empty());
}

#[test]
fn segments_locate_chain_units_and_chains_are_sharded_whole() {
    let p = plan(&format!("{BASE}[plan]\nsegment_length = 5\n"));
    // 21 ω in segments of 5: 5 per line; 2 b × 2 directions: 4 lines.
    assert_eq!(p.unit_count(), 20);
    assert_eq!(p.shard_pieces(), 4);
    for u in p.units() {
        let s = p.segment(u.unit_id).unwrap();
        assert_eq!((s.line, s.index, s.count), (u.unit_id / 5, u.unit_id % 5, 5));
        assert_eq!(s.unit_of(s.index), u.unit_id);
        match s.predecessor() {
            None => assert!(u.warmup_omegas.is_empty()),
            Some(prev) => {
                let prev = p.unit(prev).unwrap();
                assert_eq!((prev.direction, prev.backlash), (u.direction, u.backlash));
                // The predecessor's last job is the segment's last warm-up run.
                assert_eq!(u.warmup_jobs.last(), prev.jobs.last());
            }
        }
    }
    // Every segment of a chain is in its predecessor's shard; the shards cover every unit once.
    for n in 1..=5u32 {
        let mut seen = vec![0u32; p.unit_count() as usize];
        for k in 0..n {
            for id in p.shard(k, n).unwrap() {
                let s = p.segment(id).unwrap();
                assert_eq!(s.line % u64::from(n), u64::from(k));
                if let Some(prev) = s.predecessor() {
                    assert!(p.shard(k, n).unwrap().contains(&prev));
                }
                seen[id as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "n = {n}");
    }
    let indep = plan(&BASE.replace("\"both\"", "\"independent\""));
    assert!(indep.units().all(|u| indep.segment(u.unit_id).is_none()));
    assert_eq!(indep.shard_pieces(), indep.unit_count());
    assert!(indep.shard(1, 3).unwrap().iter().all(|id| id % 3 == 1));
    // The segment length changes no row: one segment or another of the same length, the same
    // fingerprint; another segmentation has other units, hence another fingerprint.
    let unbroken = plan(BASE);
    assert_eq!(unbroken.unit_count(), 4);
    assert_eq!(
        unbroken.fingerprint,
        plan(&format!("{BASE}[plan]\nsegment_length = 21\n")).fingerprint
    );
    assert_ne!(p.fingerprint, unbroken.fingerprint);
}

#[test]
fn log_spacing_and_mixed_axes() {
    let p =
        plan(&format!("{G}omega = {{ start = 0.1, stop = 10.0, count = 3, spacing = \"log\" }}\n"));
    assert_eq!(p.grid.omegas.len(), 3);
    assert_eq!(p.grid.omegas[0], 0.1);
    assert!((p.grid.omegas[1] - 1.0).abs() < 1e-15);
    assert_eq!(p.grid.omegas[2], 10.0);
    // Lists are sorted; ranges and numbers mix; a one-value range is its start.
    let p = plan(&format!("{G}omega = [2.0, {{ start = 1.0, stop = 1.5, count = 2 }}, 0.5]\nbacklash = {{ start = 0.0, stop = 3.0, count = 1 }}\n"));
    assert_eq!(p.grid.omegas, vec![0.5, 1.0, 1.5, 2.0]);
    assert_eq!(p.grid.backlashes, vec![0.0]);
    // Integers are numbers; backlash 0 (linear mesh) is allowed.
    let p = plan(&format!("{G}omega = [1, 2]\nbacklash = [0]\n"));
    assert_eq!(p.grid.omegas, vec![1.0, 2.0]);
}

#[test]
fn defaults_are_the_contracts() {
    let p = plan(&format!("{G}omega = [1.0]\n"));
    assert_eq!(p.solver, SolverSettings::default());
    assert_eq!(p.solver.method, Method::Rk4);
    assert_eq!(
        (p.solver.steps_per_period, p.solver.rtol, p.solver.atol, p.solver.max_steps),
        (256, 1e-9, 1e-11, 50_000_000)
    );
    assert_eq!(p.analysis, AnalysisSettings::default());
    assert_eq!(
        (p.analysis.transient_periods, p.analysis.record_periods, p.analysis.samples_per_period),
        (1000, 256, 64)
    );
    assert_eq!((p.analysis.max_period, p.analysis.lyapunov), (32, true));
    assert_eq!(p.output.dir, PathBuf::from("results/x"));
    assert_eq!(p.output.state_names, vec!["lam", "dlam"]);
    assert_eq!(p.output.states, vec![5, 11]);
    assert_eq!(p.grid.direction, DirectionMode::Independent);
    assert_eq!(p.grid.backlashes, vec![Params::default().b]);
    assert_eq!(p.params, Params::default());
    assert_eq!(p.layout, UnitSettings::default());
    let p = plan(&format!(
        "{G}omega = [1.0]\n[output]\nstates = [\"dlam\", \"y1\"]\n[solver]\nmethod = \"gear\"\n"
    ));
    assert_eq!(p.output.states, vec![11, 0]);
    assert_eq!(p.solver.method, Method::Gear);
}

#[test]
fn estimate_counts_everything() {
    let p = plan(BASE);
    let e = p.estimate();
    assert_eq!(e.jobs, 84);
    assert_eq!(e.units, p.unit_count());
    // 21 omega per chain in segments of 50: one segment, no warm-ups.
    assert_eq!(e.warmup_runs, 0);
    assert_eq!(e.periods_total, 84 * 132);
    assert_eq!(e.points_rows, 84 * 32);
    let raw_points = e.points_rows * (32 + 16);
    assert!(e.output_bytes_estimate as f64 > 0.6 * raw_points as f64);
    let big = plan(&BASE.replace("count = 21", "count = 201"));
    let eb = big.estimate();
    assert!(eb.warmup_runs > 0);
    assert_eq!(eb.periods_total, (eb.jobs + eb.warmup_runs) * 132);
    assert!(eb.output_bytes_estimate > e.output_bytes_estimate);
}

// ---------------------------------------------------------------------------------------------
// Fingerprints: fixed values, so that datasets already written keep resuming.

/// Sweeps and their fingerprints. The canonical text of the jobs and units must not change;
/// the values changed once, on purpose, when `analysis.max_transient_periods` (settled
/// transients: it changes rows, so datasets written before must not be resumed) entered it.
// The four chains with a handover (BASE, "u", "d", "c") changed once, deliberately, for issue 13:
// every chain now rounds the state it hands from job to job to 2^-32 and segments verify their
// joins to the bit (a segment that misses the chain's state is re-run from it), so their rows
// changed and datasets written before must not be resumed. Independent jobs ("i") and chains
// of one job ("s") are unchanged.
const FINGERPRINTS: [(&str, &str); 6] = [
    (BASE, "0e7770cee5b50ca6"),
    (
        "name = \"i\"\n[grid]\nomega = { start = 1.0, stop = 2.0, count = 21 }\nbacklash = [1.0, 2.0, 3.5]\n[plan]\nchunk_size = 5\n",
        "f4040c2d136a6e33",
    ),
    (
        "name = \"u\"\n[grid]\nomega = { start = 1.0, stop = 2.1, count = 23 }\nbacklash = [0.5, 1.5]\ndirection = \"up\"\n[plan]\nsegment_length = 10\nwarmup = 3\n",
        "00df96dd338979f3",
    ),
    (
        "name = \"d\"\n[grid]\nomega = { start = 0.5, stop = 3.0, count = 37 }\ndirection = \"down\"\n[plan]\nsegment_length = 8\nwarmup = 12\n",
        "0726f0d416384455",
    ),
    (
        "name = \"c\"\n[grid]\nomega = { start = 1.0, stop = 2.1, count = 23 }\nbacklash = [1.0, 2.0]\ndirection = \"both\"\n[plan]\nsegment_length = 10\nwarmup = 3\n",
        "a932f41e49bb7fe4",
    ),
    (
        "name = \"s\"\n[grid]\nomega = [1.5]\ndirection = \"both\"\n[solver]\nmax_step = 0.01\n[plan]\nsegment_length = 1\nwarmup = 0\n",
        "c35b607745aa2638",
    ),
];

#[test]
fn fingerprints_are_those_of_datasets_already_written() {
    let mut wrong = Vec::new();
    for (text, expected) in FINGERPRINTS {
        let p = plan(text);
        if p.fingerprint != *expected {
            wrong.push(format!("{:?} => {} (table: {expected})", text, p.fingerprint));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The job and unit lists as the planner built them before they were computed on demand.
fn materialised(grid: &GridSummary, layout: &UnitSettings) -> (Vec<Job>, Vec<WorkUnit>) {
    let nw = grid.omegas.len();
    let nb = grid.backlashes.len();
    let mut jobs = Vec::new();
    for &direction in grid.direction.directions() {
        for &backlash in &grid.backlashes {
            for &omega in &grid.omegas {
                jobs.push(Job {
                    job_id: jobs.len() as u64,
                    omega,
                    backlash,
                    direction,
                    columns: [0.0; MAX_AXIS_COLUMNS],
                });
            }
        }
    }
    let mut units = Vec::new();
    let mut push =
        |jobs: Vec<u64>, warmup_omegas: Vec<f64>, backlash: f64, direction: Direction| {
            let warm_start = direction != Direction::Independent;
            let first = jobs.first().copied().unwrap_or(0);
            let nw = nw as u64;
            let line = first / nw * nw;
            // The warm-up jobs are the chain positions before the segment's first job.
            let warmup_jobs = (1..=warmup_omegas.len() as u64)
                .rev()
                .map(|k| match direction {
                    Direction::Down => first + k,
                    _ => first - k,
                })
                .inspect(|&j| assert!(j >= line && j < line + nw))
                .collect();
            units.push(WorkUnit {
                unit_id: units.len() as u64,
                jobs,
                warmup_omegas,
                warmup_jobs,
                backlash,
                direction,
                warm_start,
            });
        };
    for (di, &direction) in grid.direction.directions().iter().enumerate() {
        for (bi, &backlash) in grid.backlashes.iter().enumerate() {
            let first = ((di * nb + bi) * nw) as u64;
            let order: Vec<usize> = match direction {
                Direction::Down => (0..nw).rev().collect(),
                _ => (0..nw).collect(),
            };
            if direction == Direction::Independent {
                for chunk in order.chunks(layout.chunk_size as usize) {
                    push(
                        chunk.iter().map(|&w| first + w as u64).collect(),
                        Vec::new(),
                        backlash,
                        direction,
                    );
                }
            } else {
                let seg = layout.segment_length as usize;
                for s in (0..nw).step_by(seg) {
                    let ids =
                        order[s..(s + seg).min(nw)].iter().map(|&w| first + w as u64).collect();
                    let warm = order[s.saturating_sub(layout.warmup as usize)..s]
                        .iter()
                        .map(|&w| grid.omegas[w])
                        .collect();
                    push(ids, warm, backlash, direction);
                }
            }
        }
    }
    (jobs, units)
}

#[test]
fn on_demand_jobs_and_units_are_the_materialised_ones() {
    let mut texts: Vec<String> = FINGERPRINTS.iter().map(|(t, _)| t.to_string()).collect();
    for (count, chunk, seg, warm, dir) in [
        (1, 1, 1, 0, "up"),
        (7, 3, 2, 5, "down"),
        (64, 8, 50, 8, "both"),
        (50, 50, 50, 49, "both"),
        (9, 10, 4, 4, "independent"),
    ] {
        texts.push(format!(
            "name = \"g\"\n[grid]\nomega = {{ start = 1.0, stop = 2.0, count = {count} }}\nbacklash = [0.5, 1.0, 2.0]\ndirection = \"{dir}\"\n[plan]\nchunk_size = {chunk}\nsegment_length = {seg}\nwarmup = {warm}\n"
        ));
    }
    for text in &texts {
        let p = plan(text);
        let (jobs, units) = materialised(&p.grid, &p.layout);
        assert_eq!(p.jobs().collect::<Vec<_>>(), jobs, "{text}");
        assert_eq!(p.units().collect::<Vec<_>>(), units, "{text}");
        let e = p.estimate();
        assert_eq!((e.jobs, e.units), (jobs.len() as u64, units.len() as u64));
        assert_eq!(
            e.warmup_runs,
            units.iter().map(|u| u.warmup_omegas.len() as u64).sum::<u64>(),
            "{text}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Parameter axes, chains along any axis, physical speed.

#[test]
fn bad_axes_are_named() {
    let cases: &[(&str, &str)] = &[
        (
            "omega = [1.0]\nzeta_mm = [0.05]\n",
            "t.toml:4: grid.zeta_mm: unknown key `zeta_mm` (did you mean `zeta_m`?)",
        ),
        (
            "omega = [1.0]\neps = [0.1, 0.2]\n",
            "t.toml:4: grid.eps: cannot be a grid axis: a list of 5 harmonics; sweep `eps_scale`",
        ),
        ("omega = [1.0]\ne_bar = [0.1]\n", "grid.e_bar: cannot be a grid axis"),
        ("omega = [1.0]\nb = [0.1]\n", "grid.b: cannot be a grid axis: swept as `backlash`"),
        ("omega = [1.0]\nrot_coupling = [1.0]\n", "grid.rot_coupling: cannot be a grid axis"),
        ("omega = [1.0]\ntheta_k = [1.0]\n", "grid.theta_k: cannot be a grid axis"),
        ("omega = [1.0]\nzeta_m = []\n", "grid.zeta_m: the list is empty"),
        (
            "omega = [1.0]\nzeta_m = { start = 0.1, stop = 0.2, count = 0 }\n",
            "grid.zeta_m.count: must be >= 1",
        ),
        (
            "omega = [1.0]\nzeta_m = { start = 0.2, stop = 0.1, count = 3 }\n",
            "grid.zeta_m.start: start (0.2) must be <= stop (0.1)",
        ),
        (
            "omega = [1.0]\nzeta_m = [-0.1]\n",
            "grid.zeta_m: the value -0.1 gives invalid parameters",
        ),
        (
            "omega = [1.0]\nmu1 = { start = 0.0, stop = 1.0, count = 3 }\n",
            "grid.mu1: the value 0 gives invalid parameters",
        ),
        ("omega = [1.0]\neps_scale = [-1.0]\n", "grid.eps_scale[0]: must be >= 0"),
        (
            "omega = [1.0]\nzeta_m = \"x\"\n",
            "grid.zeta_m: expected a list of values or { start, stop, count }",
        ),
        ("omega = [1.0]\nzeta_m = [0.1, 0.1]\n", "grid.zeta_m: duplicate value 0.1"),
        (
            "omega = [1.0]\nzeta_m = [0.1]\nchain = \"f1m\"\n",
            "grid.chain: `f1m` is not an axis of this grid; the axes are omega, backlash, zeta_m",
        ),
        (
            "omega = [1.0]\nzeta_m = [0.1]\nf1m = [0.1]\nmu1 = [0.1]\nmu2 = [0.1]\n",
            "grid.mu2: at most 3 parameter axes",
        ),
        (
            "omega = [1.0, 2.0]\nbacklash = [1.0, 2.0]\nzeta_m = [0.1, 0.2]\nf1m = [0.1, 0.2]\n",
            "t.toml:6: grid.f1m: at most three axes may have more than one value; this grid sweeps 4: omega, backlash, zeta_m, f1m",
        ),
        ("rpm = [1000.0]\n", "grid.rpm: needs a physical parameter set"),
        (
            "omega = [1.0]\nrpm = [1000.0]\n",
            "grid.rpm: gives ω_h as a physical speed: give `omega` or it, not both",
        ),
        ("zeta_m = [0.1]\n", "grid.omega: is required"),
        (
            "omega = [1.0]\nzeta_m = { start = 0.0, stop = 0.1, count = 3, spacing = \"log\" }\n",
            "log spacing needs start > 0",
        ),
    ];
    for (grid, expected) in cases {
        check(&format!("{G}{grid}"), expected);
    }
}

#[test]
fn parameter_axis_chain_layout() {
    let p = plan(&format!(
        "{G}omega = [1.2, 1.5]\nzeta_m = {{ start = 0.02, stop = 0.1, count = 5 }}\nchain = \"zeta_m\"\ndirection = \"both\"\n[plan]\nsegment_length = 3\nwarmup = 1\n"
    ));
    assert_eq!(p.grid.column_names(), vec!["zeta_m"]);
    assert_eq!(p.grid.chain_key(), "zeta_m");
    // 2 directions x 2 omega x 5 zeta_m; lines along zeta_m.
    assert_eq!(p.job_count(), 20);
    let jobs: Vec<Job> = p.jobs().collect();
    assert_eq!(jobs[0].omega, 1.2);
    assert_eq!(jobs[4].omega, 1.2);
    assert_eq!(jobs[5].omega, 1.5);
    assert_eq!(jobs[1].columns[0], 0.04);
    assert_eq!(jobs[10].direction, Direction::Down);
    // Units: 2 per line; the down line runs zeta_m decreasing with one warm-up before piece 2.
    assert_eq!(p.unit_count(), 8);
    let u = p.unit(5).unwrap();
    assert_eq!(u.direction, Direction::Down);
    assert_eq!(u.jobs, vec![11, 10]);
    assert_eq!(u.warmup_jobs, vec![12]);
    assert_eq!(u.warmup_omegas, vec![1.2]);
    let u = p.unit(1).unwrap();
    assert_eq!((u.jobs.clone(), u.warmup_jobs.clone()), (vec![3, 4], vec![2]));
    // Every job's parameters carry its zeta_m.
    let mut q = p.params.clone();
    p.grid.apply(&mut q, &jobs[3]);
    assert_eq!(q.zeta_m, 0.08);
    assert!(p.describe_units().contains("increasing zeta_m"), "{}", p.describe_units());
}

#[test]
fn scale_axes_and_three_dimensions() {
    let p = plan(&format!(
        "{G}omega = [1.0, 2.0]\nbacklash = [1.0, 2.0, 3.0]\neps_scale = [0.0, 1.0]\ne_scale = [2.0]\n"
    ));
    assert_eq!(p.job_count(), 12);
    assert_eq!(p.grid.column_names(), vec!["eps_scale", "e_scale"]);
    let mut seen = std::collections::BTreeSet::new();
    for j in p.jobs() {
        let key = (j.omega.to_bits(), j.backlash.to_bits(), j.columns[0].to_bits());
        assert!(seen.insert(key), "job {j:?} repeats an operating point");
        let mut q = p.params.clone();
        p.grid.apply(&mut q, &j);
        let d = Params::default();
        assert_eq!(q.eps[0], d.eps[0] * j.columns[0]);
        assert_eq!(q.e_bar[0], d.e_bar[0] * 2.0);
    }
    assert_eq!(seen.len(), 12);
}

#[test]
fn axes_enter_the_fingerprint() {
    let base = format!("{G}omega = [1.0, 2.0]\n");
    let a = plan(&base).fingerprint;
    let with = |extra: &str| plan(&format!("{base}{extra}")).fingerprint;
    let z1 = with("zeta_m = [0.05]\n");
    let z2 = with("zeta_m = [0.06]\n");
    assert_ne!(a, z1);
    assert_ne!(z1, z2);
    assert_ne!(
        with("zeta_m = [0.05, 0.06]\ndirection = \"up\"\n"),
        with("zeta_m = [0.05, 0.06]\ndirection = \"up\"\nchain = \"zeta_m\"\n")
    );
    assert_ne!(with("eps_scale = [1.0]\n"), with("e_scale = [1.0]\n"));
}

#[test]
fn physical_speed_converts_to_omega() {
    let phys = std::fs::read_to_string(data_params("dimensional.json")).unwrap();
    let phys: serde_json::Value = serde_json::from_str(&phys).unwrap();
    let mut text = String::from("name = \"x\"\n[model.physical]\n");
    for (k, v) in phys.as_object().unwrap() {
        if k.starts_with('_') {
            continue;
        }
        text.push_str(&format!("{k} = {v}\n"));
    }
    let p = plan(&format!("{text}[grid]\nrpm = [1000.0, 2000.0]\ndirection = \"up\"\n"));
    let ph = PhysicalParams::default();
    let expected = 1000.0 / 60.0 * ph.z1 * 2.0 * std::f64::consts::PI / ph.omega_n();
    assert!(rel(p.grid.omegas[0], expected) < 1e-14, "{} vs {expected}", p.grid.omegas[0]);
    assert_eq!(p.grid.column_names(), vec!["rpm"]);
    assert_eq!(p.job(1).unwrap().columns[0], 2000.0);
    assert_eq!(p.grid.chain_key(), "rpm");
    let m = plan(&format!("{text}[grid]\nmesh_hz = [2000.0]\n"));
    assert!(rel(m.grid.omegas[0], 2000.0 * 2.0 * std::f64::consts::PI / ph.omega_n()) < 1e-14);
}

// ---------------------------------------------------------------------------------------------
// `[analysis] locate`, `locate_tol` (issue 15).

#[test]
fn locate_keys_default_and_validate() {
    let grid = "name = \"x\"\n[grid]\nomega = { start = 1.0, stop = 1.2, count = 21 }\n";
    let p = plan(grid);
    assert!(p.analysis.locate);
    assert_eq!(p.analysis.locate_tol, 1e-6);
    let p = plan(&format!("{grid}[analysis]\nlocate = false\nlocate_tol = 1e-4\n"));
    assert!(!p.analysis.locate);
    assert_eq!(p.analysis.locate_tol, 1e-4);
    for (tol, expected) in [
        ("0.0", "t.toml:6: analysis.locate_tol: must be > 0, got 0"),
        ("-1e-6", "t.toml:6: analysis.locate_tol: must be > 0, got -0.000001"),
        ("0.01", "t.toml:6: analysis.locate_tol: must be below the grid step (1.000e-2 on omega), got 0.01"),
        ("\"small\"", "t.toml:6: analysis.locate_tol: expected a number"),
    ] {
        check(&format!("{grid}[analysis]\nlocate = true\nlocate_tol = {tol}\n"), expected);
    }
    // The step of a 2-D grid is the smaller of the two.
    let two = "name = \"x\"\n[grid]\nomega = [1.0, 2.0]\nbacklash = [1.0, 1.001]\n";
    check(&format!("{two}[analysis]\nlocate_tol = 0.002\n"), "on backlash");
    // Off, the tolerance is not held to the step.
    plan(&format!("{grid}[analysis]\nlocate = false\nlocate_tol = 0.5\n"));
    check(&format!("{grid}[analysis]\nlocate = 1\n"), "analysis.locate");
    // Defaults keep the fingerprint of plans written before the keys; other values change it.
    let on = plan(&format!("{grid}[analysis]\nlocate = true\nlocate_tol = 1e-6\n"));
    assert_eq!(on.fingerprint, plan(grid).fingerprint);
    let tol = plan(&format!("{grid}[analysis]\nlocate_tol = 1e-7\n"));
    assert_ne!(tol.fingerprint, plan(grid).fingerprint);
}
