//! `foxhunt bench`, what a user runs on their own board before a field day, through the built binary:
//! the JSON's shape, figures that are numbers and agree with each other, the text naming each figure,
//! and bad options refused by name. Nothing here asserts how fast anything is: that is the machine's.

use std::process::Command;

fn bench(args: &[&str]) -> (Option<i32>, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
        .arg("bench")
        .args(args)
        .output()
        .expect("runs the binary");
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (output.status.code(), text(&output.stdout), text(&output.stderr))
}

/// `bench --format json` with `args`: stdout is one JSON object and nothing else.
fn bench_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["--format", "json"];
    all.extend_from_slice(args);
    let (code, stdout, stderr) = bench(&all);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("stdout is not one JSON object ({e}):\n{stdout}"))
}

/// The number at `path` (keys separated by dots), finite and > 0.
fn positive(v: &serde_json::Value, path: &str) -> f64 {
    let x = path.split('.').fold(v, |v, key| &v[key]).as_f64().unwrap_or_else(|| panic!("{path} in {v}"));
    assert!(x.is_finite() && x > 0.0, "{path} = {x}");
    x
}

#[test]
fn json_holds_every_figure_the_config_and_the_machine() {
    let s = bench_json(&["--seconds", "1"]);
    assert_eq!(s["foxhunt_version"], env!("CARGO_PKG_VERSION"), "{s}");
    assert_eq!(s["machine"]["arch"], std::env::consts::ARCH, "{s}");
    assert_eq!(s["machine"]["threads_used"], 1, "{s}");
    assert!(s["machine"]["cores"].as_u64().is_some_and(|c| c >= 1), "{s}");
    // The product preset, as `fly` defaults to: its 200 m area and 50 m ring in 5 m cells, 56 actions.
    let c = &s["config"];
    assert_eq!(
        (c["preset"].as_str(), c["sensor"].as_str(), c["planner"].as_str()),
        (Some("product"), Some("soft"), Some("greedy")),
        "{s}"
    );
    assert_eq!(
        (c["area_m"].as_f64(), c["cell_m"].as_f64(), c["rate_hz"].as_f64()),
        (Some(200.0), Some(5.0), Some(1.0))
    );
    assert_eq!(
        (c["cells"].as_u64(), c["subcells"].as_u64(), c["actions"].as_u64()),
        (Some(3600), Some(4), Some(56))
    );
    for path in [
        "budget_s",
        "elapsed_s",
        "tick.median_ms",
        "tick.p99_ms",
        "tick.ticks",
        "tick.hunts",
        "tick.setup_ms",
        "radio.sample_rate_hz",
        "radio.fft_size",
        "radio.window_s",
        "radio.band_khz",
        "radio.windows",
        "radio.real_time_factor",
        "radio.load",
        "headroom.max_rate_hz",
        "headroom.load_at_rate",
    ] {
        positive(&s, path);
    }
    assert!(positive(&s, "tick.p99_ms") >= positive(&s, "tick.median_ms"), "{s}");
    // `observe`'s radio defaults, and `fly`'s window: the hunt's period.
    let r = &s["radio"];
    assert_eq!(
        (r["sample_rate_hz"].as_f64(), r["fft_size"].as_u64(), r["window"].as_str()),
        (Some(2.4e6), Some(1024), Some("hann"))
    );
    assert_eq!((r["window_s"].as_f64(), r["band_khz"].as_f64()), (Some(1.0), Some(50.0)));
    assert_eq!(s["headroom"]["target_load"], 0.5, "{s}");
    assert_eq!(s["headroom"]["radio_alone_exceeds"], false, "{s}");
}

#[test]
fn the_rate_and_loads_follow_from_the_printed_figures() {
    let s = bench_json(&["--preset", "paper", "--seconds", "0.5", "--rate-hz", "2"]);
    let p99_s = positive(&s, "tick.p99_ms") / 1e3;
    let rtf = positive(&s, "radio.real_time_factor");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    // Per second at rate r: r · p99 for the hunt loop, 1 / RTF for the radio; at most half the core.
    let r_max = positive(&s, "headroom.max_rate_hz");
    assert!(close(r_max, (0.5 - 1.0 / rtf) / p99_s), "{s}");
    assert!(close(positive(&s, "radio.load"), 1.0 / rtf), "{s}");
    let load = positive(&s, "headroom.load_at_rate");
    assert!(close(load, 2.0 * p99_s + 1.0 / rtf), "{s}");
    assert_eq!(s["headroom"]["rate_fits"], load <= 0.5, "{s}");
    assert_eq!(s["headroom"]["rate_fits"], 2.0 <= r_max, "{s}");
    assert_eq!(s["config"]["rate_hz"], 2.0, "{s}");
    // The paper's FOV hunt, and its period is the radio's window.
    assert_eq!(
        (s["config"]["preset"].as_str(), s["config"]["sensor"].as_str()),
        (Some("paper"), Some("fov"))
    );
    assert_eq!(s["radio"]["window_s"], 0.5, "{s}");
}

#[test]
fn text_names_each_figure() {
    let (code, stdout, stderr) = bench(&["--preset", "paper", "--seconds", "0.5"]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    for expect in [
        "foxhunt bench",
        std::env::consts::ARCH,
        "one thread",
        "paper preset, fov sensor, greedy planner, 200 m area in 5 m cells (1600 cells), 24 actions, 1 Hz",
        "tick time (Hunt::step",
        "median",
        "p99",
        "radio real-time factor",
        "1024-point hann FFT",
        "max measurement rate with 50% headroom",
        "configured rate 1 Hz",
        "fits",
    ] {
        assert!(stdout.contains(expect), "no {expect:?} in\n{stdout}");
    }
}

#[test]
fn a_short_budget_still_measures_and_says_it_is_short() {
    // A tick or more and two radio windows whatever the budget. A product tick over a square
    // kilometre (774,400 fine cells) takes far longer than 10 µs, so 1 ms holds fewer than the 100
    // ticks a firm p99 wants, and the text says so.
    let s = bench_json(&["--seconds", "0.05"]);
    assert!(s["tick"]["ticks"].as_u64().is_some_and(|n| n >= 1), "{s}");
    assert!(s["radio"]["windows"].as_u64().is_some_and(|n| n >= 2), "{s}");
    assert_eq!(s["tick"]["enough_ticks"], s["tick"]["ticks"].as_u64().unwrap() >= 100, "{s}");
    let (code, stdout, stderr) = bench(&["--seconds", "0.001", "--area-m", "1000"]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains("fewer than 100") && stdout.contains("--seconds"), "{stdout}");
}

#[test]
fn every_sensor_and_the_two_step_planner_run() {
    // The rotate-for-bearing sensor moves by `MeasureAt`, the others by `Move`.
    for args in [
        &["--sensor", "rfb"][..],
        &["--sensor", "ib"],
        &["--sensor", "fov-calibrated"],
        &["--preset", "paper", "--planner", "two-step"],
        &["--preset", "paper", "--planner", "random"],
    ] {
        let mut all = args.to_vec();
        all.extend(["--seconds", "0.2", "--area-m", "100"]);
        let s = bench_json(&all);
        positive(&s, "tick.p99_ms");
        positive(&s, "headroom.max_rate_hz");
    }
}

#[test]
fn a_config_file_is_read_as_fly_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foxhunt.toml");
    std::fs::write(&path, "preset = \"paper\"\n[hunt]\narea_m = 100\nrate_hz = 4\n").unwrap();
    let path = path.to_str().unwrap();
    let s = bench_json(&["--config", path, "--seconds", "0.2"]);
    let c = &s["config"];
    assert_eq!(
        (c["preset"].as_str(), c["sensor"].as_str(), c["area_m"].as_f64()),
        (Some("paper"), Some("fov"), Some(100.0))
    );
    assert_eq!((c["rate_hz"].as_f64(), c["cells"].as_u64()), (Some(4.0), Some(400)));
    // Flags over the file.
    let s = bench_json(&["--config", path, "--seconds", "0.2", "--cell-m", "10"]);
    assert_eq!(s["config"]["cells"], 100, "{s}");
}

#[test]
fn bad_options_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let bad_toml = dir.path().join("bad.toml");
    std::fs::write(&bad_toml, "[hunt]\narea_mm = 3\n").unwrap();
    let bad_toml = bad_toml.to_str().unwrap();
    let missing = dir.path().join("missing.toml");
    let missing = missing.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--seconds", "0"], "--seconds"),
        (&["--seconds", "NaN"], "--seconds"),
        (&["--seconds", "inf"], "--seconds"),
        (&["--seconds", "61"], "--seconds"),
        (&["--seconds=-1"], "--seconds"),
        (&["--area-m", "NaN"], "area-m"),
        (&["--area-m", "0"], "area-m"),
        (&["--area-m", "1e300"], "area-m"),
        (&["--rate-hz", "0"], "rate-hz"),
        (&["--rate-hz", "1,2"], "rate-hz"),
        (&["--subcells", "99"], "subcells"),
        (&["--sample-rate-hz", "0"], "--sample-rate-hz"),
        (&["--sample-rate-hz", "NaN"], "--sample-rate-hz"),
        (&["--sample-rate-hz", "1e300"], "--sample-rate-hz"),
        (&["--fft-size", "7"], "--fft-size"),
        (&["--fft-size", "0"], "--fft-size"),
        (&["--fft-size", "99999999999"], "--fft-size"),
        (&["--window", "kaiser"], "--window"),
        (&["--window-s", "0"], "--window-s"),
        (&["--window-s", "NaN"], "--window-s"),
        (&["--window-s", "1e300"], "--window-s"),
        // 59 s at 2.4 MS/s is more signal a window than the bench synthesises (3.5 s).
        (&["--window-s", "59"], "--window-s"),
        (&["--window-s", "0.0001"], "--fft-size"),
        (&["--band-khz", "0"], "--band-khz"),
        (&["--band-khz", "NaN"], "--band-khz"),
        (&["--band-khz", "1e300"], "--band-khz"),
        (&["--format", "xml"], "--format"),
        (&["--config", bad_toml], "area_mm"),
        (&["--config", missing], "missing.toml"),
    ];
    for (args, expect) in cases {
        let (code, stdout, stderr) = bench(args);
        assert!(matches!(code, Some(1 | 2)), "{args:?}: exit {code:?}\n{stdout}\n{stderr}");
        assert!(stderr.contains(expect), "{args:?}: no {expect:?} in\n{stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(stdout.is_empty(), "{args:?}: {stdout}");
    }
}
