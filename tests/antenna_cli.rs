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

/// A rotation CSV with `n` readings per antenna, the k-th at `bearing(k)`.
fn rotation_csv(
    n: usize,
    bearing: impl Fn(usize) -> f64,
    front: impl Fn(usize) -> f64,
    rear: impl Fn(usize) -> f64,
) -> String {
    let mut text = String::from("antenna,relative_bearing_deg,strength\n");
    for k in 0..n {
        text.push_str(&format!("front,{},{}\nrear,{},{}\n", bearing(k), front(k), bearing(k), rear(k)));
    }
    text
}

/// A front antenna's reading k of 36 around the turn: a cardioid-like curve plus a deterministic wobble
/// of up to ±0.6 dB, the noise every measured rotation has.
fn front_reading(k: usize) -> f64 {
    -40.0 + 10.0 * (k as f64 * 10.0).to_radians().cos() + ((k * 7919) % 13) as f64 * 0.1 - 0.6
}

/// A bad input: the command, and what its message must say.
struct Refusal {
    what: &'static str,
    args: Vec<String>,
    says: Vec<&'static str>,
}

/// Runs each refusal in `dir`: exit code 1, a message naming the problem, no panic, no results printed.
fn assert_refused(dir: &Path, refusals: &[Refusal]) {
    for refusal in refusals {
        let output = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
            .args(&refusal.args)
            .current_dir(dir)
            .output()
            .expect("run foxhunt");
        let message = stderr(&output);
        assert_eq!(output.status.code(), Some(1), "{}: {:?}\n{message}", refusal.what, refusal.args);
        for needle in &refusal.says {
            assert!(message.contains(needle), "{}: {message:?} does not say {needle:?}", refusal.what);
        }
        assert!(!message.contains("panicked"), "{}: {message}", refusal.what);
        assert!(
            output.stdout.is_empty(),
            "{}: printed {}",
            refusal.what,
            String::from_utf8_lossy(&output.stdout)
        );
    }
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|a| a.to_string()).collect()
}

/// Issue 10, item 6: a rotation that cannot give a model is refused; no model with σ = 0 is written.
#[test]
fn calibrate_refuses_degenerate_rotations() {
    let dir = tempfile::tempdir().unwrap();
    let every_10_deg = |k: usize| k as f64 * 10.0;
    let files = [
        ("same.csv", rotation_csv(36, every_10_deg, front_reading, front_reading)),
        ("shifted.csv", rotation_csv(36, every_10_deg, front_reading, |k| front_reading(k) - 3.0)),
        ("constant.csv", rotation_csv(36, every_10_deg, |_| -50.0, |_| -50.0)),
        ("few.csv", rotation_csv(5, |k| k as f64 * 72.0, front_reading, |k| -front_reading(k))),
        ("one_bearing.csv", rotation_csv(36, |_| 45.0, front_reading, |k| -front_reading(k))),
        (
            "noise_free.csv",
            rotation_csv(
                36,
                every_10_deg,
                |k| 6.0 * (k as f64 * 10.0).to_radians().cos(),
                |k| -6.0 * (k as f64 * 10.0).to_radians().cos(),
            ),
        ),
    ];
    for (name, text) in &files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    let model = dir.path().join("model.toml");
    let calibrate = |file: &str, extra: &[&str]| -> Vec<String> {
        let mut args = strings(&["calibrate", file, "--out", model.to_str().unwrap()]);
        args.extend(strings(extra));
        args
    };
    assert_refused(
        dir.path(),
        &[
            Refusal {
                what: "front == rear",
                args: calibrate("same.csv", &[]),
                says: vec![
                    "same.csv",
                    "front − rear is +0.000 dB at every bearing",
                    "nothing tells front from rear",
                ],
            },
            Refusal {
                what: "front == rear with σ inflation",
                args: calibrate("same.csv", &["--inflate-to-mu", "0.07"]),
                says: vec!["same.csv", "front − rear is +0.000 dB at every bearing"],
            },
            Refusal {
                what: "front == rear + 3 dB",
                args: calibrate("shifted.csv", &[]),
                says: vec!["shifted.csv", "front − rear is +3.000 dB at every bearing"],
            },
            Refusal {
                what: "constant readings",
                args: calibrate("constant.csv", &[]),
                says: vec!["constant.csv", "the two antennas read alike"],
            },
            Refusal {
                what: "too few samples",
                args: calibrate("few.csv", &[]),
                says: vec!["few.csv", "the front antenna has 5 samples; a rotation needs at least 12"],
            },
            Refusal {
                what: "no bearing spread",
                args: calibrate("one_bearing.csv", &[]),
                says: vec!["one_bearing.csv", "leave a 360.0° gap after 45.0°", "a full turn"],
            },
            Refusal {
                what: "zero residual",
                args: calibrate("noise_free.csv", &[]),
                says: vec!["residual σ of", "no noise to estimate σ from"],
            },
        ],
    );
    assert!(!model.exists(), "a refused rotation wrote {}", model.display());
}

/// Issue 10, item 9: every spelling of every gauge, and the spellings that are not gauges.
#[test]
fn moxon_awg_spellings() {
    for (spelling, gauge, diameter_mm) in [
        ("0000", -3, 11.684),
        ("4/0", -3, 11.684),
        ("-3", -3, 11.684),
        ("000", -2, 10.405),
        ("3/0", -2, 10.405),
        ("00", -1, 9.266),
        ("2/0", -1, 9.266),
        ("0", 0, 8.251),
        ("1/0", 0, 8.251),
        ("1", 1, 7.348),
        ("14", 14, 1.628),
        ("40", 40, 0.0799),
    ] {
        let output = foxhunt(&["moxon", "--freq-mhz", "100", "--format", "json", "--awg", spelling]);
        assert!(output.status.success(), "--awg {spelling}: {}", stderr(&output));
        let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        assert_eq!(json["awg"], gauge, "--awg {spelling}");
        let got_mm = json["wire_diameter_mm"].as_f64().unwrap();
        assert!((got_mm - diameter_mm).abs() < 5e-4, "--awg {spelling}: {got_mm} mm");
    }
    let dir = tempfile::tempdir().unwrap();
    let refusals: Vec<Refusal> = ["00000", "014", "01", "5/0", "0/0", "+14", "41", "-4", "1.5", ""]
        .into_iter()
        .map(|bad| Refusal {
            what: "bad --awg",
            args: strings(&["moxon", "--freq-mhz", "100", &format!("--awg={bad}")]),
            says: vec!["--awg", "1/0", "without leading zeros"],
        })
        .collect();
    assert_refused(dir.path(), &refusals);
}

/// Issue 10, item 11: an antenna model that would give a non-finite or meaningless m(b) is refused where
/// it enters, by `demo` and `observe`, naming the field and what it expects.
#[test]
fn bad_antenna_models_are_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let models = [
        ("lengths.toml", "sigma_db = 2.0\noffset_db = 0\ncos_db = [0.0, 10.0, 1.0]\nsin_db = [0.0, 1.0]\n"),
        ("huge.toml", "sigma_db = 2.0\noffset_db = 0\ncos_db = [0.0, 1e308]\nsin_db = [0.0, 0.0]\n"),
        ("sum.toml", "sigma_db = 2.0\noffset_db = 0\ncos_db = [0.0, 150.0]\nsin_db = [0.0, 150.0]\n"),
        ("inf.toml", "sigma_db = 2.0\noffset_db = 0\ncos_db = [0.0, 10.0]\nsin_db = [0.0, -inf]\n"),
        ("sigma.toml", "sigma_db = 0.0\noffset_db = 0\ncos_db = [0.0, 10.0]\nsin_db = [0.0, 0.0]\n"),
        ("offset.toml", "sigma_db = 2.0\noffset_db = nan\ncos_db = [0.0, 10.0]\nsin_db = [0.0, 0.0]\n"),
    ];
    for (name, text) in models {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    let expected = [
        ("lengths.toml", vec!["`sin_db`", "as many coefficients as cos_db (3), got 2"]),
        ("huge.toml", vec!["`cos_db[1]`", "within ±200 dB, got 1e308"]),
        ("sum.toml", vec!["`cos_db/sin_db`", "sum to at most 200 dB", "300.0"]),
        ("inf.toml", vec!["`sin_db[1]`", "got -inf"]),
        ("sigma.toml", vec!["`sigma_db`", "from 0.01 to 100 dB, got 0.0"]),
        ("offset.toml", vec!["`offset_db`", "got NaN"]),
    ];
    let sim = "sim:front?rate_hz=240e3";
    let mut refusals = Vec::new();
    for (name, says) in expected {
        let mut says_demo = says.clone();
        says_demo.push(name);
        refusals.push(Refusal {
            what: "demo --antenna-model",
            args: strings(&["demo", "--antenna-model", name]),
            says: says_demo,
        });
        let mut says_observe = says;
        says_observe.extend(["--antenna-model", name]);
        refusals.push(Refusal {
            what: "observe --antenna-model",
            args: strings(&[
                "observe",
                "--front",
                sim,
                "--rear",
                &sim.replace("front", "rear"),
                "--max-windows",
                "1",
                "--antenna-model",
                name,
            ]),
            says: says_observe,
        });
    }
    assert_refused(dir.path(), &refusals);
}

/// Issue 10, item 17: output paths are checked before the work starts.
#[test]
fn output_paths_are_checked_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let rotation = paper_file("rotation_uv5r_432MHz.csv");
    let rotation = rotation.to_str().unwrap();
    std::fs::create_dir(dir.path().join("figure.png")).unwrap();
    let calibrate = |option: &str, path: &str| strings(&["calibrate", rotation, option, path]);
    assert_refused(
        dir.path(),
        &[
            Refusal {
                what: "--plot without .png",
                args: calibrate("--plot", "polar.jpg"),
                says: vec!["--plot polar.jpg", "ending in .png"],
            },
            Refusal {
                what: "--plot without extension",
                args: calibrate("--plot", "polar"),
                says: vec!["--plot polar", "ending in .png"],
            },
            Refusal {
                what: "--plot a folder",
                args: calibrate("--plot", "figure.png"),
                says: vec!["--plot figure.png", "is a folder"],
            },
            Refusal {
                what: "--plot under a file",
                args: calibrate("--plot", &format!("{rotation}/p.png")),
                says: vec!["--plot", "exists and is not a folder"],
            },
            Refusal {
                what: "--plot unwritable",
                args: calibrate("--plot", "/proc/polar.png"),
                says: vec!["--plot /proc/polar.png", "cannot write"],
            },
            Refusal {
                what: "--out a folder",
                args: calibrate("--out", "."),
                says: vec!["--out .", "is a folder"],
            },
            Refusal {
                what: "--out unwritable",
                args: calibrate("--out", "/proc/model.toml"),
                says: vec!["--out /proc/model.toml", "cannot write"],
            },
            Refusal {
                what: "--nec a folder",
                args: strings(&["moxon", "--freq-mhz", "432.7", "--awg", "14", "--nec", "figure.png"]),
                says: vec!["--nec figure.png", "is a folder"],
            },
        ],
    );
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["figure.png"], "the checks left files behind");
    // A missing folder is made, as for every command's outputs.
    let plot = dir.path().join("new/polar.png");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_foxhunt"))
        .args(["calibrate", rotation, "--plot"])
        .arg(&plot)
        .output()
        .unwrap();
    assert!(out.status.success() && plot.exists(), "{}", String::from_utf8_lossy(&out.stderr));
}
