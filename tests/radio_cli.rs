//! The radio commands end to end: `observe` on simulated antennas, over rtl_tcp through two
//! `rtltcp-serve` processes, `spectrum` finding the emitter, and clear errors for bad input.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

fn foxhunt() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foxhunt"))
}

fn records(output: &std::process::Output) -> Vec<serde_json::Value> {
    assert!(output.status.success(), "stderr: {}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8(output.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l:?}: {e}")))
        .collect()
}

/// Fast captures: 240 kS/s, 128-point FFT.
const FAST: &str = "rate_hz=240e3";

#[test]
fn observe_says_front_or_rear_for_simulated_antennas() {
    for (bearing, z) in [(20, 1), (200, 0)] {
        let scenario = format!("{FAST}&bearing_deg={bearing}&snr_db=15&pulse_ms=20");
        let output = foxhunt()
            .args(["observe", "--fft-size", "128", "--max-windows", "3"])
            .args(["--front", &format!("sim:front?{scenario}"), "--rear", &format!("sim:rear?{scenario}")])
            .output()
            .unwrap();
        let records = records(&output);
        assert_eq!(records.len(), 3);
        for r in &records {
            assert_eq!(r["z"], z, "bearing {bearing}: {r}");
            assert!(r["snr_db"].as_f64().unwrap() > 6.0, "{r}");
            assert!(r["reason"].is_null());
        }
        assert_eq!(records[2]["t_s"], 2.0);
    }
}

#[test]
fn observe_reports_no_observation_without_a_transmitter_and_writes_csv() {
    let output = foxhunt()
        .args(["observe", "--fft-size", "128", "--max-windows", "2", "--format", "csv"])
        .args(["--front", &format!("sim:front?{FAST}&tx=0"), "--rear", &format!("sim:rear?{FAST}&tx=0")])
        .output()
        .unwrap();
    assert!(output.status.success());
    let text = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t_s,front_db,rear_db,diff_db,snr_db,z,reason,out_of_band_db,out_of_band_mhz");
    assert_eq!(lines.len(), 3);
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    for row in reader.records() {
        let row = row.unwrap();
        assert_eq!(row.len(), 9, "{row:?}");
        assert_eq!(&row[5], "", "no z for noise: {row:?}");
        assert!(row[6].starts_with("below SNR margin"), "{row:?}");
        assert_eq!((&row[7], &row[8]), ("", ""), "nothing out of the channel: {row:?}");
    }
}

#[test]
fn observe_subtracts_the_antenna_models_channel_offset_once() {
    // The rear dongle reads 9 dB low; the transmitter is 100° off the nose, where the rear antenna is
    // about 3 dB louder. Raw, the front looks louder; with the calibrated offset (+9 dB, front minus
    // rear) the record says rear, and diff_db = front_db - rear_db - offset, but for the noise floors'
    // correction (`observer::corrected_db`: about 0.05 dB at these SNRs).
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.toml");
    std::fs::write(&model, "sigma_db = 2.0\noffset_db = 9.0\ncos_db = [0.0, 10.0]\nsin_db = [0.0, 0.0]\n")
        .unwrap();
    let scenario = format!("{FAST}&bearing_deg=100&snr_db=25");
    let observe = |extra: &[&str]| {
        let output = foxhunt()
            .args(["observe", "--fft-size", "128", "--max-windows", "2"])
            .args(["--front", &format!("sim:front?{scenario}")])
            .args(["--rear", &format!("sim:rear?{scenario}&gain_db=-9")])
            .args(extra)
            .output()
            .unwrap();
        records(&output)
    };
    let check = |records: &[serde_json::Value], offset_db: f64, z: u8| {
        assert_eq!(records.len(), 2);
        for r in records {
            let (front, rear, diff) = (
                r["front_db"].as_f64().unwrap(),
                r["rear_db"].as_f64().unwrap(),
                r["diff_db"].as_f64().unwrap(),
            );
            assert!((diff - (front - rear - offset_db)).abs() < 0.1, "offset {offset_db}: {r}");
            assert_eq!(r["z"], z, "offset {offset_db}: {r}");
        }
    };
    check(&observe(&["--channel-offset-db", "0"]), 0.0, 1);
    let calibrated = observe(&["--antenna-model", model.to_str().unwrap()]);
    check(&calibrated, 9.0, 0);
    // The shipped model's offset (the paper's dongles, -0.15 dB) is the default.
    let shipped = foxhunt_core::antenna::default_model().offset_db;
    check(&observe(&[]), shipped, 1);
    // The override wins over the file.
    check(&observe(&["--antenna-model", model.to_str().unwrap(), "--channel-offset-db", "-1.5"]), -1.5, 1);
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    for (args, expected) in [
        (vec!["observe", "--front", "sim:left", "--rear", "sim:rear"], "sim:front or sim:rear"),
        (vec!["observe", "--front", "usb:1", "--rear", "sim:rear"], "unknown scheme"),
        (vec!["observe", "--front", "file:/nonexistent.cu8", "--rear", "sim:rear"], "/nonexistent.cu8"),
        (vec!["observe", "--front", "sim:front", "--rear", "sim:rear", "--window-s", "0"], "--window-s"),
        (vec!["observe", "--front", "sim:front", "--rear", "sim:rear?freq_mhz=100"], "differ in freq_mhz"),
        (
            vec![
                "observe",
                "--front",
                "sim:front",
                "--rear",
                "sim:rear",
                "--antenna-model",
                "/nonexistent.toml",
            ],
            "/nonexistent.toml",
        ),
        (vec!["spectrum", "--source", "sim:front", "--from-mhz", "5", "--to-mhz", "1"], "from < to"),
        (vec!["rtltcp-serve", "--source", "sim:front?gain=3", "--listen", "127.0.0.1:0"], "unknown option"),
    ] {
        let output = foxhunt().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[test]
fn spectrum_writes_rtl_power_csv_and_finds_the_emitter() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, png) = (dir.path().join("survey.csv"), dir.path().join("survey.png"));
    let output = foxhunt()
        .args(["spectrum", "--source", "sim:front?rate_hz=1e6&tx_mhz=782.0&snr_db=25", "--from-mhz", "779"])
        .args(["--to-mhz", "785", "--sweeps", "3", "--dwell-s", "0.02"])
        .args(["--csv", csv.to_str().unwrap(), "--png", png.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    // The strongest emitter, listed first, is the simulated phone uplink at 782 MHz.
    let first = stdout.lines().find(|l| l.contains("MHz") && l.contains("over floor")).unwrap();
    let mhz: f64 = first.split_whitespace().next().unwrap().parse().unwrap();
    assert!((mhz - 782.0).abs() < 0.002, "{first}");
    // 6 MHz in 0.8 MHz hops: 8 lines per sweep, rtl_power's columns.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 3 * 8);
    let first_line: Vec<&str> = text.lines().next().unwrap().split(", ").collect();
    assert_eq!(first_line[0].len(), 10, "date");
    assert_eq!(first_line[1].len(), 8, "time");
    let (low, high, step): (f64, f64, f64) =
        (first_line[2].parse().unwrap(), first_line[3].parse().unwrap(), first_line[4].parse().unwrap());
    assert!((low - 779e6).abs() < step && high > low);
    assert_eq!(first_line.len() - 6, ((high - low) / step).round() as usize, "one dB value per bin");
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
}

/// Starts `rtltcp-serve` on port 0 and returns the process and its address.
fn serve(source: &str) -> (Child, String) {
    let mut child = foxhunt()
        .args(["rtltcp-serve", "--once", "--listen", "127.0.0.1:0", "--source", source])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.as_mut().unwrap()).read_line(&mut line).unwrap();
    let addr =
        line.trim().strip_prefix("rtl_tcp listening on ").unwrap_or_else(|| panic!("{line:?}")).to_string();
    (child, addr)
}

#[test]
fn observe_over_rtl_tcp_from_two_servers() {
    let scenario = format!("{FAST}&bearing_deg=-30&snr_db=15&duration_s=1.5");
    let (mut front_server, front_addr) = serve(&format!("sim:front?{scenario}"));
    let (mut rear_server, rear_addr) = serve(&format!("sim:rear?{scenario}"));
    // The client tunes both servers to the sim's default centre (60 kHz above the carrier at 240 kS/s).
    let tuning = "?rate_hz=240e3&freq_mhz=432.76&gain_db=20";
    let output = foxhunt()
        .args(["observe", "--fft-size", "128", "--window-s", "0.5", "--max-windows", "2"])
        .args([
            "--front",
            &format!("rtltcp:{front_addr}{tuning}"),
            "--rear",
            &format!("rtltcp:{rear_addr}{tuning}"),
        ])
        .output()
        .unwrap();
    let records = records(&output);
    assert_eq!(records.len(), 2);
    assert!(records.iter().all(|r| r["z"] == 1), "{records:?}");
    front_server.wait().unwrap();
    rear_server.wait().unwrap();
}

#[test]
fn observe_reports_a_dead_rtl_tcp_peer_and_fails() {
    // The servers' source ends after 0.6 s, so the peers hang up during the second 0.5 s window.
    let scenario = format!("{FAST}&bearing_deg=10&snr_db=15&duration_s=0.6");
    let (mut front_server, front_addr) = serve(&format!("sim:front?{scenario}"));
    let (mut rear_server, rear_addr) = serve(&format!("sim:rear?{scenario}"));
    let tuning = "?rate_hz=240e3&freq_mhz=432.76";
    let output = foxhunt()
        .args(["observe", "--fft-size", "128", "--window-s", "0.5", "--max-windows", "5"])
        .args([
            "--front",
            &format!("rtltcp:{front_addr}{tuning}"),
            "--rear",
            &format!("rtltcp:{rear_addr}{tuning}"),
        ])
        .output()
        .unwrap();
    assert!(!output.status.success(), "a dead peer must fail observe");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("stream ended") && !stderr.contains("panicked"), "{stderr}");
    let text = String::from_utf8(output.stdout).unwrap();
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert!(last["z"].is_null() && last["reason"].as_str().unwrap().contains("channel failed"), "{last}");
    assert_eq!(text.lines().next().map(|l| l.contains("\"z\":1")), Some(true), "{text}");
    front_server.wait().unwrap();
    rear_server.wait().unwrap();
}

/// Interleaved cf32 bytes of `samples`.
fn cf32(samples: impl Iterator<Item = (f32, f32)>) -> Vec<u8> {
    samples.flat_map(|(i, q)| [i.to_le_bytes(), q.to_le_bytes()]).flatten().collect()
}

/// A recording of noise plus tones `(cycles per sample, amplitude)`, 48 kS/s.
fn tones(seed: u64, n: usize, tones: &[(f32, f32)]) -> Vec<u8> {
    use rand::{Rng, SeedableRng, rngs::SmallRng};
    let mut rng = SmallRng::seed_from_u64(seed);
    cf32((0..n).map(|i| {
        let mut s = (rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5);
        s = (s.0 * 0.01, s.1 * 0.01);
        for &(cycles, amplitude) in tones {
            let phase = 2.0 * std::f32::consts::PI * cycles * i as f32;
            s = (s.0 + amplitude * phase.cos(), s.1 + amplitude * phase.sin());
        }
        s
    }))
}

/// The issue-10 radio items, each the binary run on the bad input: the exit code, a message naming the
/// problem, never a panic. (Item numbers are the issue's.)
#[test]
fn issue_10_bad_input_table() {
    use rand::{RngCore, SeedableRng, rngs::SmallRng};
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).display().to_string();
    // 1: a SigMF rate of 1e300.
    std::fs::write(
        path("huge.sigmf-meta"),
        r#"{"global":{"core:datatype":"cu8","core:sample_rate":1e300},"captures":[{"core:frequency":1e8}]}"#,
    )
    .unwrap();
    std::fs::write(path("huge.sigmf-data"), [0u8; 4096]).unwrap();
    let huge = format!("file:{}", path("huge.sigmf-meta"));
    // 4: random bytes read as cf32; 8: an empty file and one shorter than a window.
    let mut random = vec![0u8; 48_000 * 8 / 10];
    SmallRng::seed_from_u64(10).fill_bytes(&mut random);
    std::fs::write(path("random.cf32"), &random).unwrap();
    let random = format!("file:{}?rate_hz=48e3", path("random.cf32"));
    std::fs::write(path("empty.cu8"), []).unwrap();
    std::fs::write(path("short.cu8"), [128u8; 2 * 1000]).unwrap();
    let (empty, short) =
        (format!("file:{}", path("empty.cu8")), format!("file:{}?rate_hz=48e3", path("short.cu8")));
    std::fs::create_dir(path("folder.png")).unwrap();
    let (png_folder, csv, random_csv) = (path("folder.png"), path("survey.csv"), path("random.csv"));
    let observe = |front: &str, rear: &str| -> Vec<String> {
        ["observe", "--front", front, "--rear", rear].map(str::to_string).to_vec()
    };
    let sims = |front: &str, rear: &str| observe(&format!("sim:front?{front}"), &format!("sim:rear?{rear}"));
    let with = |mut base: Vec<String>, extra: &[&str]| {
        base.extend(extra.iter().map(|s| s.to_string()));
        base
    };
    let spectrum = |source: &str, extra: &[&str]| {
        with(
            ["spectrum", "--source", source, "--from-mhz", "432", "--to-mhz", "433"]
                .map(str::to_string)
                .to_vec(),
            extra,
        )
    };
    let range = |from: &str, to: &str| {
        ["spectrum", "--source", "sim:front", "--from-mhz", from, "--to-mhz", to].map(str::to_string).to_vec()
    };
    let survey = |extra: &[&str]| with(spectrum("sim:front", &["--csv", &csv]), extra);
    let cases: Vec<(&str, Vec<String>, i32, &str)> = vec![
        ("1 observe", observe(&huge, &huge), 1, "core:sample_rate out of range"),
        ("1 spectrum", spectrum(&huge, &[]), 1, "core:sample_rate out of range"),
        (
            "4",
            [
                "spectrum",
                "--source",
                &random,
                "--from-mhz",
                "0.001",
                "--to-mhz",
                "0.02",
                "--csv",
                &random_csv,
            ]
            .map(str::to_string)
            .to_vec(),
            1,
            "samples out of range",
        ),
        ("7", with(sims("", ""), &["--max-windows", "0"]), 2, "--max-windows"),
        ("8 empty", observe(&empty, &empty), 1, "recording shorter than one window"),
        (
            "8 short",
            with(observe(&short, &short), &["--window-s", "0.5"]),
            1,
            "recording shorter than one window",
        ),
        ("13", survey(&["--min-snr-db", "NaN"]), 1, "--min-snr-db NaN"),
        ("13 inf", survey(&["--min-snr-db", "inf"]), 1, "--min-snr-db inf"),
        ("13 from", range("NaN", "433"), 1, "--from-mhz NaN"),
        ("13 to", range("432", "inf"), 1, "--to-mhz inf"),
        ("13 crop", survey(&["--crop", "NaN"]), 1, "--crop NaN"),
        ("13 dwell", survey(&["--dwell-s", "NaN"]), 1, "--dwell-s NaN"),
        ("13 freq", with(sims("", ""), &["--freq-mhz", "NaN"]), 1, "--freq-mhz NaN"),
        ("13 band", with(sims("", ""), &["--freq-mhz", "432.7", "--band-khz", "NaN"]), 1, "--band-khz NaN"),
        (
            "13 offset",
            with(sims("", ""), &["--freq-mhz", "432.7", "--tune-offset-khz", "inf"]),
            1,
            "--tune-offset-khz",
        ),
        ("13 margin", with(sims("", ""), &["--snr-margin-db", "NaN"]), 1, "--snr-margin-db NaN"),
        ("13 window", with(sims("", ""), &["--window-s", "NaN"]), 1, "--window-s NaN"),
        ("13 stall", with(sims("", ""), &["--stall-s", "inf"]), 1, "--stall-s inf"),
        ("13 channel offset", with(sims("", ""), &["--channel-offset-db", "-inf"]), 1, "--channel-offset-db"),
        ("14 seed", sims("seed=1", "seed=2"), 1, "differ in seed (1 vs 2)"),
        ("14 options", sims("snr_db=10", ""), 1, "differ in snr_db"),
        (
            "14 depth",
            sims("burst_ms=10&burst_depth_db=-5", "burst_ms=10&burst_depth_db=-5"),
            1,
            "burst_depth_db",
        ),
        ("14 seed 1.5", sims("seed=1.5", "seed=1.5"), 1, "sim option seed out of range"),
        ("14 seed -1", sims("seed=-1", "seed=-1"), 1, "sim option seed out of range"),
        ("15", sims("snr_db=1e6", "snr_db=1e6"), 1, "sim:front?snr_db=1e6: sim option snr_db out of range"),
        ("17 not png", survey(&["--png", &path("waterfall.jpg")]), 1, "ending in .png"),
        ("17 folder", survey(&["--png", &png_folder]), 1, "is a folder"),
        ("17 unwritable", survey(&["--png", "/proc/waterfall.png"]), 1, "cannot write"),
        (
            "21 band without freq",
            with(sims("", ""), &["--band-khz", "100"]),
            1,
            "--band-khz needs --freq-mhz",
        ),
        ("21 freq outside", with(observe(&short, &short), &["--freq-mhz", "100"]), 1, "outside the band"),
        (
            "same band",
            observe("sim:front?rate_hz=48e3", &format!("{short}&freq_mhz=100")),
            1,
            "must watch the same band",
        ),
    ];
    for (item, args, code, expected) in &cases {
        let output = foxhunt().args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(*code), "item {item}: {args:?}: {stderr}");
        assert!(stderr.contains(expected), "item {item}: {args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "item {item}: {args:?}: {stderr}");
    }
    assert!(
        !std::path::Path::new(&csv).exists(),
        "item 17: the bad --png was refused before the survey began"
    );
}

/// Items 3: samples of ~1e18 or random bytes read as cf32 are records with z null and the reason, and
/// a recording in range beside them is not blamed.
#[test]
fn samples_out_of_range_are_no_observation_with_the_reason() {
    use rand::{RngCore, SeedableRng, rngs::SmallRng};
    let dir = tempfile::tempdir().unwrap();
    let n = 4800;
    let good = dir.path().join("good.cf32");
    std::fs::write(&good, tones(1, n, &[(0.1, 0.1)])).unwrap();
    let huge = dir.path().join("huge.cf32");
    std::fs::write(&huge, cf32((0..n).map(|i| (1e18 * (i % 7) as f32, -1e18)))).unwrap();
    let random = dir.path().join("random.cf32");
    let mut bytes = vec![0u8; n * 8];
    SmallRng::seed_from_u64(3).fill_bytes(&mut bytes);
    std::fs::write(&random, bytes).unwrap();
    let file = |p: &std::path::Path| format!("file:{}?rate_hz=48e3", p.display());
    for (bad, rear_is_bad) in [(&huge, false), (&random, false), (&random, true)] {
        let (front, rear) = if rear_is_bad { (file(&good), file(bad)) } else { (file(bad), file(&good)) };
        for format in ["json", "csv"] {
            let output = foxhunt()
                .args([
                    "observe",
                    "--window-s",
                    "0.05",
                    "--format",
                    format,
                    "--front",
                    &front,
                    "--rear",
                    &rear,
                ])
                .output()
                .unwrap();
            assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
            let text = String::from_utf8(output.stdout).unwrap();
            let lines: Vec<&str> = text.lines().filter(|l| !l.starts_with("t_s")).collect();
            assert_eq!(lines.len(), 2, "{text}");
            let channel = if rear_is_bad { "rear channel" } else { "front channel" };
            for line in lines {
                assert!(line.contains(channel) && line.contains("out of range"), "{line}");
                assert!(!line.contains("inf") && !line.contains("NaN"), "no number that is not one: {line}");
                if format == "json" {
                    let r: serde_json::Value = serde_json::from_str(line).unwrap();
                    assert!(r["z"].is_null() && r["diff_db"].is_null() && r["snr_db"].is_null(), "{r}");
                }
            }
        }
    }
}

/// Item 21: with --freq-mhz only the channel around it counts (±25 kHz by default). Here a carrier
/// 20 dB louder, 100 kHz away and louder on the rear antenna, would decide z over the whole band; in
/// the channel the front's transmitter does, and the interferer is the records' out_of_band warning.
#[test]
fn a_named_frequency_keeps_another_transmitter_out_of_z() {
    let dir = tempfile::tempdir().unwrap();
    // 240 kS/s centred on 432.76 MHz: the transmitter at 432.7 MHz (-0.25 cycles/sample), the
    // interferer at 432.8 MHz (+1/6), 1.0 on the rear against 0.5 on the front.
    let n = 240_000 / 2;
    let (tx, other) = (-60e3 / 240e3, 40e3 / 240e3);
    std::fs::write(dir.path().join("front.cf32"), tones(1, n, &[(tx, 0.1), (other, 0.5)])).unwrap();
    std::fs::write(dir.path().join("rear.cf32"), tones(2, n, &[(tx, 0.03), (other, 1.0)])).unwrap();
    let file = |name: &str| format!("file:{}?rate_hz=240e3&freq_mhz=432.76", dir.path().join(name).display());
    let observe = |extra: &[&str]| {
        let output = foxhunt()
            .args(["observe", "--window-s", "0.25", "--channel-offset-db", "0"])
            .args(["--front", &file("front.cf32"), "--rear", &file("rear.cf32")])
            .args(extra)
            .output()
            .unwrap();
        (records(&output), String::from_utf8_lossy(&output.stderr).to_string())
    };
    let (whole, _) = observe(&[]);
    assert_eq!(whole.len(), 2);
    assert!(whole.iter().all(|r| r["z"] == 0 && r["out_of_band_db"].is_null()), "whole band: {whole:?}");
    let (channel, stderr) = observe(&["--freq-mhz", "432.7"]);
    assert_eq!(channel.len(), 2);
    for r in &channel {
        assert_eq!(r["z"], 1, "the channel's transmitter decides: {r}");
        let (db, mhz) = (r["out_of_band_db"].as_f64().unwrap(), r["out_of_band_mhz"].as_f64().unwrap());
        // The larger excess is the rear's: 1.0 against 0.03, 30.5 dB (less 0.6 dB of scalloping, the
        // interferer a third of a bin off).
        assert!((db - 30.0).abs() < 1.0 && (mhz - 432.8).abs() < 0.002, "{r}");
    }
    assert!(stderr.contains("outside") && stderr.contains("432.8"), "warned once: {stderr}");
    // --band-khz widens the channel: 250 kHz takes the interferer in again.
    let (wide, _) = observe(&["--freq-mhz", "432.7", "--band-khz", "250"]);
    assert!(wide.iter().all(|r| r["z"] == 0 && r["out_of_band_db"].is_null()), "wide: {wide:?}");
}
