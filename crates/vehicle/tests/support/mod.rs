//! What the test suites that talk to a real MAVLink peer share: finding the Python with pymavlink.
//! Used by `crates/vehicle/tests` (`mod support;`) and by the root package's `tests/fly_cli.rs`
//! (through `#[path]`), so there is one rule for a missing peer.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The interpreter with pymavlink: $FOXHUNT_PYTHON (scripts/test.sh sets it), else the workspace's
/// `.venv`. Missing: a failure under CI=true, a note and a skip (`None`) otherwise.
pub fn python() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .find(|d| d.join("Cargo.lock").exists())
        .expect("the workspace root holds Cargo.lock");
    let candidate = std::env::var_os("FOXHUNT_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    let works = Command::new(&candidate)
        .args(["-c", "import pymavlink"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if works {
        return Some(candidate);
    }
    let note = format!("pymavlink not available at {} (scripts/test.sh creates .venv)", candidate.display());
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{note}");
    eprintln!("skipping: {note}");
    None
}
