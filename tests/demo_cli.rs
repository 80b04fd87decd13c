//! `foxhunt demo`, the first command a new user runs: a whole simulated hunt through the built binary,
//! the flight stack included (a simulated copter over loopback MAVLink, a virtual transmitter).

use std::process::Command;

fn demo(args: &[&str], out: &std::path::Path) -> (Option<i32>, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
        .arg("demo")
        .args(["--dash", "off"])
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

/// `--format json`'s summary: stdout is that one object and nothing else.
fn summary(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("stdout is not one JSON object ({e}):\n{stdout}"))
}

#[test]
fn product_demo_flies_the_whole_stack_and_localizes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nested/demo.png");
    let (code, stdout, stderr) = demo(&["--format", "json"], &out);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    // The hunt's lines go to stderr in JSON mode.
    assert!(stderr.contains("product preset: soft sensor") && stderr.contains(" dB "), "{stderr}");
    // Over MAVLink to the simulated copter, commanding in GUIDED.
    assert!(
        stderr.contains("vehicle: ArduPilot") && stderr.contains("GUIDED: foxhunt is commanding"),
        "{stderr}"
    );
    let s = summary(&stdout);
    assert_eq!(s["verdict"], "located", "{s}");
    assert_eq!((s["seed"].as_u64(), s["preset"].as_str()), (Some(3), Some("product")), "{s}");
    let time_s = s["time_s"].as_f64().unwrap();
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(time_s > 1.0 && time_s < 2000.0 && ticks > 0, "{s}");
    // The default seed's transmitter is found within two cells of the truth, and the error is the
    // distance between the estimate and the target it reports.
    let error_m = s["error_m"].as_f64().unwrap();
    assert!(error_m < 10.0, "{s}");
    let (e, t) = (&s["estimate"], &s["target"]);
    let dn = e["north_m"].as_f64().unwrap() - t["north_m"].as_f64().unwrap();
    let de = e["east_m"].as_f64().unwrap() - t["east_m"].as_f64().unwrap();
    assert!((dn.hypot(de) - error_m).abs() < 1e-9, "{s}");
    assert!(e["radius95_m"].as_f64().unwrap() > 0.0 && e["max_norm"].as_f64().unwrap() >= 0.5, "{s}");
    assert_eq!(s["picture"].as_str().map(std::path::PathBuf::from), Some(out.clone()));
    assert_png(&out);
    let geojson = std::fs::read_to_string(s["estimate_geojson"].as_str().unwrap()).unwrap();
    assert!(geojson.contains("\"verdict\": \"located\""), "{geojson}");
}

#[test]
fn paper_demo_runs_the_fov_bit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let (code, stdout, stderr) = demo(&["--preset", "paper", "--seed", "5"], &out);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    // Text mode: the hunt as it goes, on stdout.
    assert!(stdout.contains("paper preset: fov sensor") && stdout.contains("z=1"), "{stdout}");
    line(&stdout, "located after");
    assert_png(&out);
}

/// A transmitter 40 m outside the area, 10 m inside the 50 m ring, beyond the fence (20 m): the demo
/// runs in real time, so the hunt's path depends on the machine's load, and each of three honest ends
/// happens. Beyond reach (the belief piles on the grid's border): "not found", no claim. Followed from
/// the fence until a ring square reaches the threshold: "found outside", and the claim holds the
/// transmitter within its 95% radius (CI's loaded run, 150 s). Still unsure at `--max-time-s`: capped,
/// no claim. Never "located": the area does not hold it.
#[test]
fn a_transmitter_outside_the_area_is_never_located_inside_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let args = ["--target-ne-m", "100,240", "--max-time-s", "100", "--format", "json"];
    let (code, stdout, stderr) = demo(&args, &out);
    let s = summary(&stdout);
    assert_eq!((s["target"]["north_m"].as_f64(), s["target"]["east_m"].as_f64()), (Some(100.0), Some(240.0)));
    assert!(s["located"].as_array().unwrap().is_empty(), "{s}");
    match (code, s["verdict"].as_str(), s["claimed"].as_bool()) {
        // Exit code 3: outside.
        (Some(3), Some("outside"), Some(false)) => {
            assert!(line(&stderr, "not found after").contains("no location claimed"), "{stderr}");
        }
        (Some(3), Some("outside"), Some(true)) => {
            line(&stderr, "found outside the search area after");
            let (error_m, r95_m) =
                (s["error_m"].as_f64().unwrap(), s["estimate"]["radius95_m"].as_f64().unwrap());
            assert!(error_m <= r95_m && s["estimate"]["east_m"].as_f64().unwrap() > 200.0, "{s}");
        }
        // Exit code 2: capped.
        (Some(2), Some("capped"), Some(false)) => {
            assert!(line(&stderr, "not localized within 100 s").contains("not a claim"), "{stderr}");
        }
        other => panic!("{other:?}: {s}\n{stderr}"),
    }
    assert_png(&out);
}

/// Issue 10's demo items and the targets a demo cannot hunt: exit code 1 (2 for the argument
/// parser), a message naming the problem, no panic, and nothing flown or drawn.
#[test]
fn two_transmitters_on_one_frequency_are_looked_for_and_mapped() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    // The field setting when two are expected: always look for a second, for up to 80 s.
    let args =
        ["--target-ne-m", "40,50", "--second-target-ne-m", "150,140", "--second-source-threshold", "0"];
    let (code, stdout, stderr) =
        demo(&[&args[..], &["--second-source-look-s", "80", "--format", "json"]].concat(), &out);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(stderr.contains("the readings do not fit one transmitter"), "{stderr}");
    let s = summary(&stdout);
    assert_eq!(s["verdict"], "located", "{s}");
    let targets = [(40.0, 50.0), (150.0, 140.0)];
    let located: Vec<(f64, f64)> = s["located"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["north_m"].as_f64().unwrap(), p["east_m"].as_f64().unwrap()))
        .collect();
    // The first is always located; the second in about three hunts in four with an 80 s look (the
    // demo runs in real time, so a loaded machine flies another hunt). Each within 15 m of its own
    // transmitter (the hunt does not know which is which).
    let off = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
    match located[..] {
        [first, second] => {
            let worst = |p: usize| off(first, targets[p]).max(off(second, targets[1 - p]));
            assert!(worst(0).min(worst(1)) < 15.0, "{located:?} against {targets:?}");
        }
        [first] => assert!(off(first, targets[0]).min(off(first, targets[1])) < 15.0, "{located:?}"),
        _ => panic!("no location: {s}\n{stderr}"),
    }
    let second_found = located.len() == 2;
    // The journal's end holds both (the first's belief and the second's), and the map draws both.
    let journal = std::fs::read_to_string(dir.path().join("journal.jsonl")).unwrap();
    let end: serde_json::Value =
        serde_json::from_str(journal.lines().find(|l| l.contains("\"record\":\"end\"")).unwrap()).unwrap();
    assert_eq!(end["second"]["located"], second_found, "{end}");
    // From the second-source event on, each tick carries the first's estimate beside its own belief.
    let ticks: Vec<serde_json::Value> = journal
        .lines()
        .filter(|l| l.contains("\"record\":\"tick\""))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let peeled = ticks
        .iter()
        .position(|t| t["filter"]["first"].is_object())
        .expect("a tick with the first's estimate");
    assert!(
        peeled > 0 && ticks[peeled..].iter().all(|t| t["filter"]["first"] == end["belief"]),
        "{}",
        ticks[peeled]
    );
    assert!(ticks.iter().all(|t| t["filter"]["noise"]["hypotheses"].as_u64().is_some()), "{}", ticks[0]);
    let geojson = std::fs::read_to_string(dir.path().join("estimate.geojson")).unwrap();
    let second_name = if second_found {
        "second transmitter estimate"
    } else {
        "second transmitter: most probable cell (not a claim)"
    };
    for name in ["first transmitter estimate", second_name] {
        assert!(geojson.contains(&format!("\"name\": \"{name}\"")), "{name}: {geojson}");
    }
    // The truth of both, for `analyze` and the live map.
    let header: serde_json::Value = serde_json::from_str(journal.lines().next().unwrap()).unwrap();
    let second_north_m = header["truth"]["second_tx_ne"]["north_m"].as_f64().unwrap_or(f64::NAN);
    assert!((second_north_m - 150.0).abs() < 0.01, "{}", header["truth"]);
    assert_png(&out);
}

#[test]
fn bad_inputs_are_clear_errors_before_the_flight() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let folder = dir.path().join("a-folder");
    std::fs::create_dir(&folder).unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let under_file = file.join("demo.png");
    let p = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let table: Vec<(&str, Vec<String>, i32, &str)> = vec![
        ("-", vec!["--target-ne-m".into(), "100".into()], 1, "--target-ne-m"),
        (
            "-",
            vec!["--preset".into(), "paper".into(), "--target-ne-m".into(), "100,260".into()],
            1,
            "--target-ne-m",
        ),
        // 16: not a number is not a place.
        ("16", vec!["--target-ne-m".into(), "NaN,5".into()], 1, "N,E must be finite"),
        ("16", vec!["--target-ne-m".into(), "5,inf".into()], 1, "N,E must be finite"),
        // 17: a picture path that cannot be written, refused before the flight.
        ("17", vec!["--out".into(), p(&folder)], 1, "is a folder"),
        ("17", vec!["--out".into(), p(&dir.path().join("demo.jpg"))], 1, "ending in .png"),
        ("17", vec!["--out".into(), p(&dir.path().join("demo"))], 1, "ending in .png"),
        ("17", vec!["--out".into(), "/proc/x/demo.png".into()], 1, "--out /proc/x"),
        ("17", vec!["--out".into(), p(&under_file)], 1, "exists and is not a folder"),
        // 18 and 10 through the demo's own settings.
        ("18", vec!["--area-m".into(), "1e30".into()], 1, "area-m"),
        ("10", vec!["--rate-hz".into(), "1e-9".into(), "--max-time-s".into(), "0.5".into()], 1, "max-time-s"),
        ("-", vec!["--format".into(), "xml".into()], 2, "--format"),
        ("-", vec!["--second-target-ne-m".into(), "NaN,5".into()], 1, "--second-target-ne-m"),
    ];
    for (item, args, expected, problem) in &table {
        let started = std::time::Instant::now();
        let mut all: Vec<&str> = args.iter().map(String::as_str).collect();
        if !args.iter().any(|a| a == "--out") {
            all.extend(["--out", out.to_str().unwrap()]);
        }
        let output = Command::new(env!("CARGO_BIN_EXE_foxhunt")).arg("demo").args(&all).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(*expected), "item {item} {args:?}: {stderr}");
        assert!(stderr.contains(problem), "item {item} {args:?}: should name {problem:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "item {item} {args:?}: {stderr}");
        assert!(!stderr.contains("ImageError"), "item {item} {args:?}: {stderr}");
        // Refused before the simulated copter starts (a flight takes half a minute).
        assert!(started.elapsed().as_secs() < 10, "item {item} {args:?} took {:?}", started.elapsed());
    }
    assert!(!out.exists(), "a refused demo draws nothing");
}

#[test]
fn a_claim_radius_says_how_much_lies_within_it() {
    // Issue 15's verdict for a walker: "90% within 10 m", here on the demo's still transmitter.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let flags = ["--seed", "4", "--motion-sd-mps", "1.5", "--claim-radius-m", "10", "--threshold", "0.9"];
    let (code, stdout, stderr) = demo(&flags, &out);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    let located = line(&stdout, "located after");
    let within: f64 = located
        .rsplit(", ")
        .next()
        .and_then(|s| s.strip_suffix(" within 10 m"))
        .and_then(|m| m.parse().ok())
        .unwrap_or_else(|| panic!("no \"… within 10 m\" in {located:?}"));
    assert!((0.9..=1.0).contains(&within), "{located}");
}
