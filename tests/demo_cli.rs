//! `foxhunt demo`, the first command a new user runs: a whole simulated hunt through the built binary.

use std::process::Command;

fn demo(args: &[&str], out: &std::path::Path) -> (bool, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
        .arg("demo")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs the binary");
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (output.status.success(), text(&output.stdout), text(&output.stderr))
}

/// The PNG signature and a plausible size for a 760 × 800 picture.
fn assert_png(path: &std::path::Path) {
    let bytes = std::fs::read(path).expect("the picture was written");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000, "{} bytes", bytes.len());
}

#[test]
fn product_demo_localizes_with_the_soft_sensor_and_draws_the_hunt() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nested/demo.png");
    let (ok, stdout, stderr) = demo(&[], &out);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("product preset") && stdout.contains(" dB "), "{stdout}");
    let last = stdout.lines().rev().nth(1).unwrap();
    assert!(last.starts_with("localized after"), "{last}");
    // The default seed's transmitter is found within a cell of the truth.
    let error_m: f64 = last.split("error ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(error_m < 7.1, "{last}");
    assert_png(&out);
}

#[test]
fn paper_demo_runs_the_fov_bit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let (ok, stdout, stderr) = demo(&["--preset", "paper", "--seed", "5"], &out);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("paper preset") && stdout.contains("z=1"), "{stdout}");
    assert!(stdout.lines().rev().nth(1).unwrap().starts_with("localized after"), "{stdout}");
    assert_png(&out);
}

#[test]
fn a_transmitter_outside_the_area_is_not_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let (ok, stdout, stderr) = demo(&["--target-ne-m", "100,240"], &out);
    assert!(ok, "{stderr}");
    let last = stdout.lines().rev().nth(1).unwrap();
    assert!(last.starts_with("not found after"), "{last}");
    assert_png(&out);
}

#[test]
fn bad_targets_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    for args in [vec!["--target-ne-m", "100"], vec!["--preset", "paper", "--target-ne-m", "100,260"]] {
        let (ok, _, stderr) = demo(&args, &out);
        assert!(
            !ok && stderr.contains("--target-ne-m") && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
    assert!(!out.exists(), "a refused demo draws nothing");
}
