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
    assert_eq!(lines[0], "t_s,front_db,rear_db,diff_db,snr_db,z,reason");
    assert_eq!(lines.len(), 3);
    for line in &lines[1..] {
        let fields: Vec<&str> = line.splitn(7, ',').collect();
        assert_eq!(fields[5], "", "no z for noise: {line}");
        assert!(fields[6].contains("below SNR margin"), "{line}");
    }
}

#[test]
fn observe_subtracts_the_antenna_models_channel_offset_once() {
    // The rear dongle reads 9 dB low; the transmitter is 100° off the nose, where the rear antenna is
    // about 3 dB louder. Raw, the front looks louder; with the calibrated offset (+9 dB, front minus
    // rear) the record says rear, and diff_db = front_db - rear_db - offset.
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
            assert!((diff - (front - rear - offset_db)).abs() < 0.02, "offset {offset_db}: {r}");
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
        (
            vec!["observe", "--front", "sim:front", "--rear", "sim:rear?freq_mhz=100"],
            "must watch the same band",
        ),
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
