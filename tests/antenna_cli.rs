//! `foxhunt moxon` and `foxhunt calibrate` end to end, through the built binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use foxhunt_core::antenna::AntennaModel;

fn foxhunt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foxhunt")).args(args).output().expect("run foxhunt")
}

fn paper_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/antenna/data/paper").join(name)
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn moxon_json_matches_the_paper_and_writes_a_nec_deck() {
    let dir = tempfile::tempdir().unwrap();
    let nec = dir.path().join("m.nec");
    let output = foxhunt(&[
        "moxon",
        "--freq-mhz",
        "432.7",
        "--awg",
        "14",
        "--format",
        "json",
        "--nec",
        nec.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    for (key, paper_cm) in [("a_cm", 24.88), ("b_cm", 3.26), ("c_cm", 1.20), ("d_cm", 4.79)] {
        let got = json[key].as_f64().unwrap();
        assert!((got - paper_cm).abs() < 0.1, "{key}: {got}");
    }
    assert_eq!(json["awg"], 14);
    let deck = std::fs::read_to_string(&nec).unwrap();
    assert!(deck.starts_with("CM ") && deck.trim_end().ends_with("EN"), "{deck}");
}

#[test]
fn moxon_bad_inputs_name_the_option() {
    for (args, expected) in [
        (vec!["--freq-mhz", "0", "--wire-mm", "1.6"], "--freq-mhz"),
        (vec!["--freq-mhz", "-5", "--wire-mm", "1.6"], "--freq-mhz"),
        (vec!["--freq-mhz", "432", "--wire-mm", "1.6", "--awg", "14"], "--awg"),
        (vec!["--freq-mhz", "432"], "--wire-mm"),
        (vec!["--freq-mhz", "432", "--wire-mm", "500"], "--wire-mm"),
        (vec!["--freq-mhz", "432", "--awg", "99"], "--awg"),
    ] {
        let output = foxhunt(&[&["moxon"], args.as_slice()].concat());
        assert!(!output.status.success(), "{args:?} accepted");
        assert!(stderr(&output).contains(expected), "{args:?}: {}", stderr(&output));
    }
}

#[test]
fn calibrate_writes_model_and_plot_and_reports_cones() {
    let dir = tempfile::tempdir().unwrap();
    let model_path = dir.path().join("model.toml");
    let plot_path = dir.path().join("polar.png");
    let rotation = paper_file("rotation_uv5r_432MHz.csv");
    let output = foxhunt(&[
        "calibrate",
        rotation.to_str().unwrap(),
        "--out",
        model_path.to_str().unwrap(),
        "--plot",
        plot_path.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let alpha_deg = json["cones_observed"]["alpha_deg"].as_f64().unwrap();
    assert!((110.0..=140.0).contains(&alpha_deg), "{alpha_deg}");
    assert_eq!(json["rotations"][0]["pairing"], "same_instants");
    let model = AntennaModel::from_toml_str(&std::fs::read_to_string(&model_path).unwrap()).unwrap();
    assert_eq!(json["model"]["sigma_db"].as_f64().unwrap(), model.sigma_db);
    let png = std::fs::read(&plot_path).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000, "{} bytes", png.len());
}

#[test]
fn calibrate_rejects_a_malformed_file_naming_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(paper_file("rotation_uv5r_432MHz.csv")).unwrap();
    let broken = text.replacen("front,6.4882886636204695,15.142", "front,6.4882886636204695,n/a", 1);
    assert_ne!(broken, text);
    let path = dir.path().join("broken.csv");
    std::fs::write(&path, broken).unwrap();
    let output = foxhunt(&["calibrate", path.to_str().unwrap()]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(message.contains("broken.csv:4: column `strength`") && message.contains("`n/a`"), "{message}");
    let output = foxhunt(&["calibrate", dir.path().join("missing.csv").to_str().unwrap()]);
    assert!(!output.status.success() && stderr(&output).contains("missing.csv"), "{}", stderr(&output));
}
