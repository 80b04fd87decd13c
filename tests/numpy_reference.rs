//! The numpy reference (`scripts/reference/fov_greedy.py`, what `scripts/bench-vs-numpy.sh` times
//! foxhunt against) is foxhunt's model of the paper's FOV-greedy row: its unit checks pass, and run on
//! the same number of trials both give the same mean time and hit rate within their standard errors,
//! in the paper's neighbourhood. The two draw from different random streams, so the agreement is
//! statistical. Speed is the bench script's business: nothing here is timed.

#[path = "../crates/vehicle/tests/support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// Trials on each side, as many as the bench script runs: about 0.4 s of standard error on each mean,
/// a few seconds of work each.
const TRIALS: &str = "400";
/// The paper's Table I, FOV greedy, s (foxhunt: 31.29 ± 0.25 at 1000 trials).
const PAPER_S: f64 = 30.8;
/// How far apart, in standard errors, two estimates of the same quantity may be: a false alarm about
/// once in 16,000 runs.
const SE_TOLERANCE: f64 = 4.0;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn reference() -> PathBuf {
    root().join("scripts/reference/fov_greedy.py")
}

/// The project venv's Python (support::python) with numpy, which scripts/requirements-test.txt
/// installs. Missing: a failure under CI=true, a note and a skip otherwise.
fn python_with_numpy() -> Option<PathBuf> {
    let python = support::python()?;
    let works = Command::new(&python).args(["-c", "import numpy"]).status().is_ok_and(|s| s.success());
    if works {
        return Some(python);
    }
    let note = format!(
        "numpy is not installed in {} (pip install -r scripts/requirements-test.txt)",
        python.display()
    );
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{note}");
    eprintln!("skipping: {note}");
    None
}

fn json_of(what: &str, out: &Output) -> Value {
    assert!(out.status.success(), "{what} failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{what}: not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

fn number(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// Binomial standard error of a rate over `n` trials.
fn rate_se(p: f64, n: f64) -> f64 {
    (p * (1.0 - p) / n).sqrt()
}

#[test]
fn the_numpy_reference_is_foxhunts_fov_greedy_model() {
    let Some(python) = python_with_numpy() else { return };
    let foxhunt = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
        .args(["sim", "table", "--preset", "paper", "--rows", "fov-greedy", "--trials", TRIALS])
        .args(["--seed", "1", "--format", "json"])
        .output()
        .expect("runs foxhunt");
    let fox = json_of("foxhunt sim table", &foxhunt)["rows"][0].clone();
    let numpy = Command::new(&python)
        .arg(reference())
        .args(["--trials", TRIALS, "--seed", "1", "--format", "json"])
        .output()
        .expect("runs the reference");
    let reference = json_of("the numpy reference", &numpy);

    let n: f64 = TRIALS.parse().unwrap();
    assert_eq!((number(&fox, "trials"), number(&reference, "trials")), (n, n));
    assert_eq!((number(&fox, "capped"), number(&reference, "capped")), (0.0, 0.0));

    let (fox_s, fox_se) = (number(&fox, "mean_s"), number(&fox, "stderr_s"));
    let (ref_s, ref_se) = (number(&reference, "mean_s"), number(&reference, "stderr_s"));
    let z = (fox_s - ref_s) / fox_se.hypot(ref_se);
    eprintln!("foxhunt {fox_s:.2} ± {fox_se:.2} s, numpy {ref_s:.2} ± {ref_se:.2} s: {z:+.1} se apart");
    assert!(z.abs() < SE_TOLERANCE, "mean times differ by {z:+.1} combined se");
    assert!(
        (ref_s - PAPER_S).abs() < SE_TOLERANCE * ref_se,
        "the reference's mean {ref_s:.2} ± {ref_se:.2} s is far from the paper's {PAPER_S} s"
    );
    // The belief's overconfidence (the truth in the most probable cell in only about a third of the
    // hunts) is a property of the model too, and the same in both.
    let (fox_hit, ref_hit) = (number(&fox, "hit_rate"), number(&reference, "hit_rate"));
    let hit_se = rate_se(fox_hit, n).hypot(rate_se(ref_hit, n));
    assert!(
        (fox_hit - ref_hit).abs() < SE_TOLERANCE * hit_se,
        "hit rates {fox_hit:.3} (foxhunt) and {ref_hit:.3} (numpy) differ by more than {SE_TOLERANCE} se"
    );
}

#[test]
fn the_references_unit_checks_pass() {
    let Some(python) = python_with_numpy() else { return };
    let out = Command::new(&python)
        .arg(root().join("scripts/reference/test_fov_greedy.py"))
        .output()
        .expect("runs the unit checks");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn the_reference_refuses_bad_options_by_name() {
    let Some(python) = python_with_numpy() else { return };
    for (args, option) in [
        (&["--trials", "-1"][..], "--trials"),
        (&["--trials", "many"][..], "--trials"),
        (&["--seed", "-3"][..], "--seed"),
        (&["--format", "xml"][..], "--format"),
    ] {
        let out = Command::new(&python).arg(reference()).args(args).output().expect("runs the reference");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(option) && !err.contains("Traceback"), "{args:?}: {err}");
    }
}
