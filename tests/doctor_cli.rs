//! `foxhunt doctor` end to end, through the built binary: a ready aircraft (the built-in `sim-vehicle`
//! in GUIDED, two `rtltcp-serve` peers, a freshly calibrated model) passes; then each fault, injected
//! one at a time, gives the FAIL or WARN that names it and its fix, and a FAIL exits 1: a dead link, a
//! copter not in GUIDED, a radio source unreachable, at half its rate, ending or stalled, a missing,
//! invalid, undated or old antenna model, a journal folder where nothing can be written, a tick budget
//! that cannot fit, and (from a pymavlink autopilot that sends them) no GPS fix and a clock that is off.

use std::io::Write;
use std::net::{TcpListener, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::Value;

#[path = "../crates/vehicle/tests/support/mod.rs"]
mod support;

const HOME: &str = "37.4275,-122.1697";
/// Fast radio: 240 kS/s, tuned 60 kHz beside the transmitter (inside the band at that rate).
const RATE: &str = "rate_hz=240e3";
const TUNING: [&str; 4] = ["--freq-mhz", "432.7", "--tune-offset-khz", "60"];
/// Short measurements, unless a test gives its own: enough for each check's figure, quick enough for
/// the suite.
const QUICK: [(&str, &str); 4] =
    [("--radio-s", "2"), ("--link-s", "2"), ("--bench-s", "1"), ("--wait-s", "10")];
/// Without dongles of its own a test flies a virtual transmitter, so the tick budget times the radio
/// at its light 240 kS/s.
const VIRTUAL: &str = "sim:tx=37.428,-122.169";

#[path = "support/peer.rs"]
mod peer;
use peer::Peer;

fn foxhunt() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foxhunt"))
}

/// `foxhunt sim-vehicle` on a port of its own, and the address to reach it.
fn sim_vehicle(airborne_m: &str) -> (Peer, String) {
    let mut command = foxhunt();
    command.args([
        "sim-vehicle",
        "--listen",
        "udpin:127.0.0.1:0",
        "--home",
        HOME,
        "--airborne-m",
        airborne_m,
    ]);
    let mut copter = Peer::spawn(command, Stdio::null());
    let line = copter.wait_for("connect with");
    let address = line.split("connect with ").nth(1).and_then(|s| s.split(';').next()).expect("an address");
    (copter, address.to_string())
}

/// `foxhunt rtltcp-serve` of `source` (serving one client after another), and its `rtltcp:` address
/// with the fast rate.
fn rtltcp_serve(source: &str) -> (Peer, String) {
    let mut command = foxhunt();
    command.args(["rtltcp-serve", "--listen", "127.0.0.1:0", "--source", source]);
    let mut server = Peer::spawn(command, Stdio::null());
    let line = server.wait_for("rtl_tcp listening on ");
    let peer = line.trim().trim_start_matches("rtl_tcp listening on ").to_string();
    (server, format!("rtltcp:{peer}?{RATE}"))
}

/// A model fitted now from the paper's rotation (as `foxhunt calibrate` writes it), with `extra`
/// calibrate options.
fn calibrate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let rotation =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/antenna/data/paper/rotation_uv5r_432MHz.csv");
    let model = dir.join(name);
    let out =
        foxhunt().arg("calibrate").arg(&rotation).arg("--out").arg(&model).args(extra).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    model
}

/// The doctor's report (`--format json` among `args`) and its exit code.
struct Report {
    code: Option<i32>,
    json: Value,
    stderr: String,
}

impl Report {
    fn check(&self, name: &str) -> &Value {
        let checks = self.json["checks"].as_array().expect("checks");
        checks
            .iter()
            .find(|c| c["check"] == name)
            .unwrap_or_else(|| panic!("no {name} check in {:#}", self.json))
    }

    fn status(&self, name: &str) -> &str {
        self.check(name)["status"].as_str().unwrap()
    }

    fn message(&self, name: &str) -> &str {
        self.check(name)["message"].as_str().unwrap()
    }

    fn fix(&self, name: &str) -> &str {
        self.check(name)["fix"].as_str().unwrap_or("")
    }

    /// Each check's status, in order, for a failure's message.
    fn summary(&self) -> String {
        let checks = self.json["checks"].as_array().map(Vec::as_slice).unwrap_or_default();
        checks
            .iter()
            .map(|c| format!("{} {}: {}", c["status"], c["check"], c["message"]))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// `foxhunt doctor --format json` with `args`, [`QUICK`] where they say nothing else, a journal folder
/// of its own and, without a radio, [`VIRTUAL`].
fn doctor<S: AsRef<str>>(args: &[S]) -> Report {
    let args: Vec<&str> = args.iter().map(AsRef::as_ref).collect();
    let journal = tempfile::tempdir().unwrap();
    let mut command = foxhunt();
    command.arg("doctor").args(&args).args(["--format", "json"]);
    for (flag, value) in QUICK {
        if !args.contains(&flag) {
            command.args([flag, value]);
        }
    }
    if !args.contains(&"--journal") {
        command.arg("--journal").arg(journal.path().join("runs"));
    }
    if !args.iter().any(|a| ["--front", "--rear", "--radio"].contains(a)) {
        command.args(["--radio", VIRTUAL]);
    }
    let out = command.output().expect("runs foxhunt doctor");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr)));
    Report { code: out.status.code(), json, stderr: String::from_utf8_lossy(&out.stderr).into_owned() }
}

/// The radio arguments for a front source and a healthy rear one.
fn radio(front: &str, rear: &str) -> Vec<String> {
    let mut args: Vec<String> = ["--front", front, "--rear", rear].map(String::from).to_vec();
    args.extend(TUNING.map(String::from));
    args
}

#[test]
fn a_ready_aircraft_passes_with_only_the_warnings_it_should() {
    let dir = tempfile::tempdir().unwrap();
    let model = calibrate(dir.path(), "antenna.toml", &[]);
    let (_copter, mavlink) = sim_vehicle("10");
    let (_front, front) = rtltcp_serve(&format!("sim:front?{RATE}"));
    let (_rear, rear) = rtltcp_serve(&format!("sim:rear?{RATE}"));
    let journal = dir.path().join("runs");
    let mut args = radio(&front, &rear);
    args.extend(["--mavlink", &mavlink, "--journal", journal.to_str().unwrap()].map(String::from));
    args.extend(["--antenna-model".into(), model.display().to_string()]);
    let r = doctor(&args);
    let summary = r.summary();
    assert_eq!(r.code, Some(0), "{summary}\n{}", r.stderr);
    assert_eq!(r.json["ready"], true);
    for (check, status) in [
        ("settings", "ok"),
        ("model", "ok"),
        ("journal", "ok"),
        // rtl_tcp does not tell the dongles' serials.
        ("dongles", "warn"),
        ("gain", "ok"),
        ("tuning", "ok"),
        ("link", "ok"),
        ("mode", "ok"),
        ("gps", "ok"),
        ("clock", "ok"),
    ] {
        assert_eq!(r.status(check), status, "{check}:\n{summary}");
    }
    // Figures measured against the wall clock on a shared machine: never a FAIL when all is well.
    for check in ["front", "rear", "position", "tick-budget"] {
        assert!(["ok", "warn"].contains(&r.status(check)), "{check}:\n{summary}");
    }
    assert!(
        r.message("model").contains("calibrated") && r.message("model").contains("(0 days ago)"),
        "{summary}"
    );
    assert!(r.message("dongles").contains("R820T (29 gain steps)"), "{summary}");
    assert!(r.message("mode").starts_with("GUIDED, armed"), "{summary}");
    assert_eq!(r.message("gps"), "3D fix, 12 satellites, HDOP 0.8", "{summary}");
    assert!(r.message("clock").contains("from the autopilot's GPS time"), "{summary}");
    assert!(r.check("front")["figures"]["configured_hz"] == 240e3, "{summary}");
    assert!(!journal.exists(), "the journal probe leaves nothing behind");
}

#[test]
fn a_dead_link_fails_naming_the_address_and_what_to_check() {
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
    let address = format!("udpout:127.0.0.1:{}", silent.local_addr().unwrap().port());
    let r = doctor(&["--mavlink", &address, "--wait-s", "1"]);
    assert_eq!(r.code, Some(1), "{}", r.summary());
    assert_eq!(r.status("link"), "fail");
    assert!(
        r.message("link").contains(&address) && r.message("link").contains("no autopilot heartbeat"),
        "{}",
        r.summary()
    );
    assert!(r.fix("link").contains("SERIALn_BAUD"), "{}", r.fix("link"));
    // Without a heartbeat there is no mode or position to judge; the radio was not given at all.
    assert!(r.json["checks"].as_array().unwrap().iter().all(|c| c["check"] != "mode"));
    assert_eq!(r.status("dongles"), "skip");
}

#[test]
fn a_copter_not_in_guided_is_a_warning_that_names_the_mode() {
    // Landed: disarmed in STABILIZE, as on the ground before a flight.
    let (_copter, mavlink) = sim_vehicle("0");
    let r = doctor(&["--mavlink", &mavlink]);
    assert_eq!(r.status("mode"), "warn", "{}", r.summary());
    assert!(
        r.message("mode").starts_with("STABILIZE, disarmed: fly commands only in GUIDED"),
        "{}",
        r.summary()
    );
    assert!(r.fix("mode").contains("the pilot selects GUIDED"));
    assert_eq!(r.status("link"), "ok");
    assert_eq!(r.code, Some(0), "a WARN alone does not fail: {}", r.summary());
}

/// An rtl_tcp server that greets and then sends nothing (its thread ends with the test's process).
fn mute_rtl_tcp() -> String {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let address = format!("rtltcp:{}?{RATE}", listener.local_addr().unwrap());
    std::thread::spawn(move || {
        let mut held = Vec::new();
        // The probe's connection, then the one that reads: each greeted, then left silent.
        for stream in listener.incoming().take(2) {
            let mut stream = stream.unwrap();
            stream.write_all(b"RTL0\0\0\0\x05\0\0\0\x1d").unwrap();
            held.push(stream);
        }
        // Held open until the doctor hangs up.
        for mut stream in held {
            let _ = std::io::Read::read_to_end(&mut stream, &mut Vec::new());
        }
    });
    address
}

/// `seconds` of receiver noise as cu8 at `rate_hz`.
fn recording(dir: &Path, name: &str, rate_hz: usize, seconds: f64) -> String {
    let mut state = 1u32;
    let bytes: Vec<u8> = (0..2 * (rate_hz as f64 * seconds) as usize)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            127 + (state >> 31) as u8
        })
        .collect();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    format!("file:{}?rate_hz={rate_hz}", path.display())
}

#[test]
fn radio_faults_fail_their_channel_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let (_rear_server, rear) = rtltcp_serve(&format!("sim:rear?{RATE}"));
    let rear_ok = |r: &Report| assert_ne!(r.status("rear"), "fail", "the healthy rear:\n{}", r.summary());

    // Unreachable: a port nothing listens on.
    let closed = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let r = doctor(&radio(&format!("rtltcp:{closed}?{RATE}"), &rear));
    assert_eq!((r.code, r.status("front")), (Some(1), "fail"), "{}", r.summary());
    assert!(
        r.message("front").contains(&closed.to_string()) && r.message("front").contains("connecting"),
        "{}",
        r.summary()
    );
    assert!(
        r.fix("front").contains(&format!("rtl_tcp -a 0.0.0.0 -p {}", closed.port())),
        "{}",
        r.fix("front")
    );
    assert!(r.message("dongles").contains("front no greeting"), "{}", r.summary());
    rear_ok(&r);

    // At half the rate asked for: a recording made at 120 kS/s plays at its own rate.
    let (_slow_server, slow) = rtltcp_serve(&recording(dir.path(), "slow.cu8", 120_000, 4.0));
    let r = doctor(&radio(&slow, &rear));
    assert_eq!((r.code, r.status("front")), (Some(1), "fail"), "{}", r.summary());
    let ratio = r.check("front")["figures"]["ratio"].as_f64().unwrap();
    assert!(ratio < 0.95, "{}", r.summary());
    assert!(r.message("front").contains("of the configured 240000: it cannot keep up"), "{}", r.summary());
    assert!(r.fix("front").contains("rate_hz"), "{}", r.fix("front"));
    rear_ok(&r);

    // A short recording served without looping: it ends.
    let (_short_server, short) = rtltcp_serve(&recording(dir.path(), "short.cu8", 240_000, 0.5));
    let r = doctor(&radio(&short, &rear));
    assert_eq!((r.code, r.status("front")), (Some(1), "fail"), "{}", r.summary());
    assert!(r.message("front").contains("the stream ended"), "{}", r.summary());
    assert!(r.fix("front").contains("restart rtl_tcp"), "{}", r.fix("front"));
    rear_ok(&r);

    // A peer that greets and then sends nothing: stalled.
    let mute = mute_rtl_tcp();
    let r = doctor(&radio(&mute, &rear));
    assert_eq!((r.code, r.status("front")), (Some(1), "fail"), "{}", r.summary());
    assert!(r.message("front").contains("no samples in 2 s (stalled)"), "{}", r.summary());
    rear_ok(&r);
}

#[test]
fn antenna_model_faults_name_the_file_and_the_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let old = calibrate(dir.path(), "old.toml", &["--calibrated-utc", "2025-01-01T00:00:00Z"]);
    assert!(std::fs::read_to_string(&old).unwrap().contains("calibrated_utc = \"2025-01-01T00:00:00Z\""));
    let undated = dir.path().join("undated.toml");
    let text: String = std::fs::read_to_string(&old)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("calibrated_utc"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&undated, text).unwrap();
    let invalid = dir.path().join("invalid.toml");
    std::fs::write(&invalid, "sigma_db = -1\noffset_db = 0\ncos_db = [0.0]\nsin_db = [0.0]\n").unwrap();
    let missing = dir.path().join("missing.toml");
    for (model, status, says, fix) in [
        (&missing, "fail", "missing.toml", "foxhunt calibrate ROTATION.csv --out"),
        (&invalid, "fail", "`sigma_db`", "re-fit it"),
        (&old, "fail", "more than --max-model-age-days 30", "re-calibrate"),
        (&undated, "warn", "no calibration date", "--calibrated-utc"),
    ] {
        let r = doctor(&["--antenna-model", model.to_str().unwrap(), "--bench-s", "0.3"]);
        assert_eq!(r.status("model"), status, "{}: {}", model.display(), r.summary());
        assert!(r.message("model").contains(says), "{}: {}", model.display(), r.summary());
        assert!(r.fix("model").contains(fix), "{}: {}", model.display(), r.fix("model"));
        assert_eq!(r.code, Some(if status == "fail" { 1 } else { 0 }), "{}", r.summary());
    }
    // The age limit is the team's: a year-old model passes a 1000-day limit.
    let r = doctor(&[
        "--antenna-model",
        old.to_str().unwrap(),
        "--max-model-age-days",
        "1000",
        "--bench-s",
        "0.3",
    ]);
    assert_eq!(r.status("model"), "ok", "{}", r.summary());
    // As a person reads it: the line, then the fix under it; exit 1.
    let out =
        foxhunt().args(["doctor", "--bench-s", "0.3", "--antenna-model"]).arg(&missing).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    let line = text.lines().position(|l| l.starts_with("FAIL model ")).unwrap_or_else(|| panic!("{text}"));
    assert!(text.lines().nth(line + 1).unwrap().trim_start().starts_with("fix: "), "{text}");
    assert!(text.lines().last().unwrap().contains("NOT ready to fly"), "{text}");
}

#[test]
fn a_journal_folder_where_nothing_can_be_written_fails() {
    let r = doctor(&["--journal", "/proc/foxhunt-doctor/runs", "--bench-s", "0.3"]);
    assert_eq!((r.code, r.status("journal")), (Some(1), "fail"), "{}", r.summary());
    assert!(r.message("journal").contains("cannot write there"), "{}", r.summary());
    assert!(r.fix("journal").contains("--journal DIR"), "{}", r.fix("journal"));
    // A folder this user may not write to; root may write anywhere, so there it proves nothing.
    let dir = tempfile::tempdir().unwrap();
    let locked = dir.path().join("locked");
    std::fs::create_dir(&locked).unwrap();
    std::fs::set_permissions(&locked, std::os::unix::fs::PermissionsExt::from_mode(0o500)).unwrap();
    if std::fs::write(locked.join("probe"), b"").is_ok() {
        eprintln!("skipping the 0500 folder: this user (root) writes through permissions");
        return;
    }
    let r = doctor(&["--journal", locked.join("runs").to_str().unwrap(), "--bench-s", "0.3"]);
    assert_eq!(r.status("journal"), "fail", "{}", r.summary());
}

#[test]
fn a_tick_budget_that_cannot_fit_fails_naming_the_rate_that_would() {
    // A 1 km area at 100 Hz: tens of ms a tick, a hundred a second. The virtual radio keeps the
    // radio's share small, so the ticks are what does not fit.
    let r = doctor(&[
        "--area-m",
        "1000",
        "--rate-hz",
        "100",
        "--max-time-s",
        "60",
        "--radio",
        "sim:tx=37.428,-122.169",
        "--bench-s",
        "0.5",
    ]);
    assert_eq!(r.status("settings"), "ok", "fly accepts the settings themselves: {}", r.summary());
    assert_eq!((r.code, r.status("tick-budget")), (Some(1), "fail"), "{}", r.summary());
    assert!(r.message("tick-budget").contains("100 Hz takes"), "{}", r.summary());
    assert!(r.fix("tick-budget").starts_with("--rate-hz "), "{}", r.fix("tick-budget"));
    assert_eq!(r.check("tick-budget")["figures"]["rate_fits"], false);
}

/// The pymavlink autopilot (tests/doctor_autopilot.py) with `args`, and the address to reach it.
fn pymavlink_autopilot(python: &Path, args: &[&str]) -> (Peer, String) {
    let mut command = Command::new(python);
    command.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/doctor_autopilot.py")).args(args);
    let mut peer = Peer::spawn(command, Stdio::null());
    let ready: Value = serde_json::from_str(&peer.wait_for("\"ready\"")).unwrap();
    let port = ready["port"].as_u64().unwrap();
    (peer, format!("udpout:127.0.0.1:{port}"))
}

#[test]
fn gps_fix_and_clock_come_from_the_autopilot_when_it_sends_them() {
    let Some(python) = support::python() else { return };
    let (_good, good) = pymavlink_autopilot(&python, &["--fix-type", "3", "--satellites", "12"]);
    let r = doctor(&["--mavlink", &good, "--bench-s", "0.3"]);
    assert_eq!(r.status("gps"), "ok", "{}", r.summary());
    assert_eq!(r.message("gps"), "3D fix, 12 satellites, HDOP 0.8");
    assert_eq!(r.status("clock"), "ok", "{}", r.summary());
    assert!(r.message("clock").contains("from the autopilot's GPS time"), "{}", r.summary());

    // No fix yet, and this computer's clock a minute behind the autopilot's.
    let (_bad, bad) =
        pymavlink_autopilot(&python, &["--fix-type", "1", "--satellites", "3", "--clock-offset-s", "60"]);
    let r = doctor(&["--mavlink", &bad, "--bench-s", "0.3"]);
    assert_eq!((r.code, r.status("gps")), (Some(1), "fail"), "{}", r.summary());
    assert!(r.message("gps").starts_with("no fix, 3 satellites"), "{}", r.summary());
    assert_eq!(r.status("clock"), "warn", "{}", r.summary());
    let offset = r.check("clock")["figures"]["system_minus_autopilot_s"].as_f64().unwrap();
    assert!((offset + 60.0).abs() < 1.0, "{}", r.summary());
    assert!(r.fix("clock").starts_with("sudo date -s '60 seconds'"), "{}", r.fix("clock"));
}

#[test]
fn bad_flags_are_refused_before_anything_is_checked() {
    for (flag, value) in
        [("--radio-s", "0"), ("--link-s", "61"), ("--bench-s", "nan"), ("--max-model-age-days", "0")]
    {
        let out = foxhunt().args(["doctor", flag, value]).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{flag} {value}: {stderr}");
        assert!(stderr.contains(flag) && !stderr.contains("panicked"), "{flag} {value}: {stderr}");
    }
}
