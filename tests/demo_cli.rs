//! `foxhunt demo`, the first command a new user runs: a whole simulated hunt through the built binary,
//! the flight stack included (a simulated copter over loopback MAVLink, a virtual transmitter).

use std::process::Command;

fn demo(args: &[&str], out: &std::path::Path) -> (Option<i32>, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
        .arg("demo")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs the binary");
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (output.status.code(), text(&output.stdout), text(&output.stderr))
}

/// The PNG signature and a plausible size for a 760 × 800 picture.
fn assert_png(path: &std::path::Path) {
    let bytes = std::fs::read(path).expect("the picture was written");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000, "{} bytes", bytes.len());
}

/// The line that starts with `prefix`.
fn line<'a>(stdout: &'a str, prefix: &str) -> &'a str {
    stdout
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no line {prefix:?} in\n{stdout}"))
}

#[test]
fn product_demo_flies_the_whole_stack_and_localizes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nested/demo.png");
    let (code, stdout, stderr) = demo(&[], &out);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains("product preset: soft sensor") && stdout.contains(" dB "), "{stdout}");
    // Over MAVLink to the simulated copter, commanding in GUIDED.
    assert!(
        stdout.contains("vehicle: ArduPilot") && stdout.contains("GUIDED: foxhunt is commanding"),
        "{stdout}"
    );
    assert!(line(&stdout, "located after").contains("± "), "{stdout}");
    // The default seed's transmitter is found within two cells of the truth.
    let error = line(&stdout, "error ");
    let error_m: f64 = error.split(' ').nth(1).unwrap().parse().unwrap();
    assert!(error_m < 10.0, "{error}");
    assert_png(&out);
    let geojson = std::fs::read_to_string(dir.path().join("nested/estimate.geojson")).unwrap();
    assert!(geojson.contains("\"verdict\": \"located\""), "{geojson}");
}

#[test]
fn paper_demo_runs_the_fov_bit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let (code, stdout, stderr) = demo(&["--preset", "paper", "--seed", "5"], &out);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains("paper preset: fov sensor") && stdout.contains("z=1"), "{stdout}");
    line(&stdout, "located after");
    assert_png(&out);
}

#[test]
fn a_transmitter_outside_the_area_is_not_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let (code, stdout, stderr) = demo(&["--target-ne-m", "100,240"], &out);
    // Exit code 3: not found, and no location claimed.
    assert_eq!(code, Some(3), "{stdout}\n{stderr}");
    assert!(line(&stdout, "not found after").contains("no location claimed"), "{stdout}");
    assert_png(&out);
}

#[test]
fn bad_targets_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    for args in [vec!["--target-ne-m", "100"], vec!["--preset", "paper", "--target-ne-m", "100,260"]] {
        let (code, _, stderr) = demo(&args, &out);
        assert!(
            code == Some(1) && stderr.contains("--target-ne-m") && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
    assert!(!out.exists(), "a refused demo draws nothing");
}
