//! `foxhunt fly` end to end, through the built binary: whole hunts with a virtual transmitter against
//! an independent MAVLink peer (pymavlink playing an ArduCopter in GUIDED, in MAVLink 1 and 2, with
//! a pilot takeover and a telemetry cut on its schedule) and against `foxhunt sim-vehicle`; the
//! merged configuration; and bad settings.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use foxhunt_core::Ne;
use foxhunt_vehicle::{LatLon, LocalFrame};
use serde_json::Value;

#[path = "../crates/vehicle/tests/support/mod.rs"]
mod support;

use support::python;

const HOME: LatLon = LatLon { lat_deg: 37.4275, lon_deg: -122.1697 };
/// The virtual transmitter, metres north and east of where the hunt starts (the area's centre).
const TX_FROM_CENTRE: Ne = Ne::new(55.0, -45.0);

#[path = "support/peer.rs"]
mod peer;
use peer::Peer;

fn foxhunt() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foxhunt"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn fake_ardupilot(python: &Path, mavlink: u8, schedule: &str) -> (Peer, u16) {
    fake_autopilot(python, &["--mavlink", &mavlink.to_string(), "--schedule", schedule])
}

/// The pymavlink autopilot (`fake_ardupilot.py`) at HOME, with `args`; and the port it listens on.
fn fake_autopilot(python: &Path, args: &[&str]) -> (Peer, u16) {
    let mut command = Command::new(python);
    command
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/vehicle/tests/py/fake_ardupilot.py"))
        .args(["--connect", "udpin:127.0.0.1:0", "--duration", "150"])
        .args(["--home", &format!("{},{}", HOME.lat_deg, HOME.lon_deg)])
        .args(args);
    let mut peer = Peer::spawn(command, Stdio::inherit());
    let ready: Value = serde_json::from_str(&peer.wait_for("\"ready\"")).expect("JSON");
    let port = ready["port"].as_u64().expect("the fake's port") as u16;
    (peer, port)
}

/// The transmitter's position for `--radio`.
fn tx_lat_lon() -> LatLon {
    LocalFrame::new(HOME, Ne::default()).to_lat_lon(TX_FROM_CENTRE)
}

/// Runs a whole hunt with a virtual transmitter; returns the output and the run folder.
fn fly(mavlink: &str, extra: &[&str], dir: &Path) -> Output {
    let tx = tx_lat_lon();
    foxhunt()
        .args(["fly", "--mavlink", mavlink, "--radio", &format!("sim:tx={tx}")])
        .args(["--on-done", "exit", "--dash", "127.0.0.1:0", "--journal"])
        .arg(dir)
        .args(extra)
        .output()
        .expect("runs foxhunt fly")
}

/// The estimate the run wrote, and its distance from the virtual transmitter.
fn estimate_error_m(dir: &Path) -> (Value, f64) {
    let doc: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("estimate.geojson")).expect("estimate.geojson"),
    )
    .expect("GeoJSON");
    let point = &doc["features"][0];
    assert_eq!(point["geometry"]["type"], "Point");
    let c = &point["geometry"]["coordinates"];
    let estimate = LatLon { lat_deg: c[1].as_f64().unwrap(), lon_deg: c[0].as_f64().unwrap() };
    let frame = LocalFrame::new(HOME, Ne::default());
    (point["properties"]["details"].clone(), frame.to_ne(estimate).distance_m(TX_FROM_CENTRE))
}

fn ms_histogram(title: &str, values_s: &[f64]) {
    println!("{title}: n = {}", values_s.len());
    for lo in (0..600).step_by(100) {
        let n = values_s.iter().filter(|&&v| v * 1e3 >= lo as f64 && v * 1e3 < (lo + 100) as f64).count();
        println!("  {lo:>4}-{:<4} ms {n:>4} {}", lo + 100, "#".repeat(n));
    }
}

/// One hunt against the pymavlink ArduCopter: a pilot takeover (LOITER at 6 s, GUIDED again at 9 s)
/// and a 3 s telemetry cut at 13 s on the way, then the hunt must still localize within 10 m.
fn hunt_against_pymavlink(mavlink: u8) {
    let Some(python) = python() else { return };
    let (mut peer, port) = fake_ardupilot(&python, mavlink, "6:mode=LOITER,9:mode=GUIDED,13:cut=3");
    let dir = tempfile::tempdir().unwrap();
    let out = fly(&format!("udpout:127.0.0.1:{port}"), &["--max-time-s", "120"], dir.path());
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "exit {:?}\n{stdout}\n{stderr}", out.status.code());
    assert!(stdout.contains(&format!("MAVLink {mavlink}")), "{stdout}");
    assert!(stdout.contains("pilot took over (LOITER)") && stdout.contains("resumed commanding"), "{stdout}");
    assert!(stdout.contains("position telemetry lost"), "{stdout}");
    let (details, error_m) = estimate_error_m(dir.path());
    assert_eq!(details["verdict"], "located", "{stdout}");
    assert!(error_m < 10.0, "estimate {error_m:.1} m from the transmitter\n{stdout}");
    // The journal has the story: every tick, the takeover and the telemetry loss, and the end.
    let journal = foxhunt_journal::Journal::read(dir.path()).expect("the flight's journal");
    let kinds: Vec<&str> = journal.events().map(|e| e.kind.as_str()).collect();
    for kind in ["pilot_took_over", "resumed_commanding", "telemetry_lost", "holding"] {
        assert!(kinds.contains(&kind), "no {kind} event in {kinds:?}");
    }
    assert_eq!(journal.end().map(|e| e.end.as_str()), Some("located"));
    assert!(journal.ticks().count() > 10 && journal.ticks().all(|t| t.lat_deg.is_some()));

    let lines: Vec<Value> = peer.drain().iter().filter_map(|l| serde_json::from_str(l).ok()).collect();
    let of = |ev: &'static str| lines.iter().filter(move |v| v["ev"] == ev);
    let t = |v: &Value| v["t"].as_f64().unwrap();
    let setpoints: Vec<&Value> = of("setpoint").collect();
    assert!(setpoints.len() > 100, "{} setpoints", setpoints.len());
    let stx = if mavlink == 1 { 0xfe } else { 0xfd };
    for s in &setpoints {
        assert_eq!(
            (s["frame"].as_u64(), s["stx"].as_u64(), s["vz"].as_f64()),
            (Some(1), Some(stx), Some(0.0))
        );
        let speed = s["vx"].as_f64().unwrap().hypot(s["vy"].as_f64().unwrap());
        assert!(speed <= 5.0 + 1e-3, "{s}");
    }
    // The takeover: nothing after the LOITER heartbeat's 0.5 s, until GUIDED.
    let modes: Vec<(f64, String)> =
        of("mode").map(|m| (t(m), m["mode"].as_str().unwrap().to_string())).collect();
    let loiter = modes.iter().find(|m| m.1 == "LOITER").expect("LOITER").0;
    let guided = modes.iter().find(|m| m.1 == "GUIDED" && m.0 > loiter).expect("GUIDED again").0;
    let in_loiter: Vec<f64> = setpoints.iter().map(|s| t(s)).filter(|&x| x > loiter && x < guided).collect();
    let takeover_s = in_loiter.iter().fold(0.0, |a: f64, &x| a.max(x - loiter));
    assert!(takeover_s <= 0.5, "setpoints {takeover_s:.3} s into LOITER");
    // The cut: the last setpoint within 1.2 s of the last fix sent.
    let cut = of("cut").next().expect("the cut happened");
    let (t_cut, last_fix) = (t(cut), cut["last_fix_t"].as_f64().unwrap());
    let t_back = t(of("cut_end").next().expect("the cut ended"));
    let last = setpoints.iter().map(|s| t(s)).filter(|&x| x > t_cut && x < t_back).fold(last_fix, f64::max);
    assert!(last - last_fix <= 1.2, "setpoints went on {:.3} s after the last fix", last - last_fix);
    // The rate while commanding, and the histogram of the gaps, for the notes.
    let times: Vec<f64> = setpoints.iter().map(|s| t(s)).filter(|&x| x > t_back + 1.0).collect();
    let gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let rate_hz = gaps.len() as f64 / (times[times.len() - 1] - times[0]);
    println!("MAVLink {mavlink}: located {error_m:.1} m from the transmitter; setpoints {rate_hz:.2} Hz");
    println!("takeover {takeover_s:.3} s; last setpoint {:.3} s after the last fix", last - last_fix);
    ms_histogram("setpoint interval", &gaps);
    assert!(rate_hz >= 5.0, "{rate_hz} Hz");
}

#[test]
fn hunt_against_pymavlink_ardupilot_mavlink2() {
    hunt_against_pymavlink(2);
}

#[test]
fn hunt_against_pymavlink_ardupilot_mavlink1() {
    hunt_against_pymavlink(1);
}

#[test]
fn hunt_against_pymavlink_px4_in_offboard() {
    let Some(python) = python() else { return };
    // The pilot hands over (POSCTL → OFFBOARD) after 3 s: PX4 accepts only while setpoints stream.
    let (_peer, port) = fake_autopilot(
        &python,
        &["--autopilot", "px4", "--start-mode", "POSCTL", "--schedule", "3:mode=OFFBOARD"],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = fly(&format!("udpout:127.0.0.1:{port}"), &["--max-time-s", "120"], dir.path());
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    assert!(
        stdout.contains("vehicle: Px4") && stdout.contains("OFFBOARD: foxhunt is commanding"),
        "{stdout}"
    );
    let (details, error_m) = estimate_error_m(dir.path());
    assert_eq!(details["verdict"], "located");
    assert!(error_m < 10.0, "estimate {error_m:.1} m from the transmitter\n{stdout}");
}

/// A service started at boot (`--wait-for-mode`): nothing of the hunt happens until the pilot hands
/// over, so its clock starts then. The fake ArduCopter sits in LOITER for 3 s, then GUIDED; the hunt,
/// capped at 3 s, must have every tick in GUIDED.
#[test]
fn wait_for_mode_begins_the_hunt_only_in_guided() {
    let Some(python) = python() else { return };
    let (_peer, port) = fake_autopilot(&python, &["--start-mode", "LOITER", "--schedule", "3:mode=GUIDED"]);
    let dir = tempfile::tempdir().unwrap();
    let out = fly(&format!("udpout:127.0.0.1:{port}"), &["--wait-for-mode", "--max-time-s", "3"], dir.path());
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(2), "capped\n{stdout}\n{}", text(&out.stderr));
    let waiting = stdout.find("waiting for the pilot to select GUIDED").expect("says it waits");
    let begins = stdout.find("GUIDED selected: the hunt begins").expect("says when the hunt begins");
    assert!(waiting < begins, "{stdout}");
    let journal = foxhunt_journal::Journal::read(dir.path()).unwrap();
    let modes: Vec<_> = journal.ticks().map(|t| t.mode.clone()).collect();
    assert!(!modes.is_empty() && modes.iter().all(|m| m.as_deref() == Some("GUIDED")), "{modes:?}");
}

#[test]
fn hunt_against_the_built_in_sim_vehicle_in_wind() {
    let mut command = foxhunt();
    command.args(["sim-vehicle", "--listen", "udpin:127.0.0.1:0", "--airborne-m", "10"]).args([
        "--home",
        &format!("{},{}", HOME.lat_deg, HOME.lon_deg),
        "--wind-mps",
        "4",
        "--gps-sd-m",
        "0.5",
    ]);
    let mut copter = Peer::spawn(command, Stdio::inherit());
    let line = copter.wait_for("connect with");
    let address = line.split("connect with ").nth(1).and_then(|s| s.split(';').next()).expect("an address");
    let dir = tempfile::tempdir().unwrap();
    let out = fly(address, &["--max-time-s", "120"], dir.path());
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    let (details, error_m) = estimate_error_m(dir.path());
    assert_eq!(details["verdict"], "located");
    assert!(error_m < 10.0, "estimate {error_m:.1} m from the transmitter\n{stdout}");
    assert!(stdout.contains("MAVLink 2"), "the sim copter mirrors our version: {stdout}");
    copter.drain();
}

#[test]
fn print_config_is_a_config_file_that_reads_back() {
    let first = foxhunt()
        .args([
            "fly",
            "--mavlink",
            "udpin:0.0.0.0:14550",
            "--radio",
            "sim:tx=37.43,-122.17",
            "--area-m",
            "400",
        ])
        .args(["--fence-margin-m", "30", "--print-config"])
        .output()
        .unwrap();
    assert!(first.status.success(), "{}", text(&first.stderr));
    let toml_text = text(&first.stdout);
    let doc: toml::Table = toml::from_str(&toml_text).expect("TOML");
    assert_eq!(doc["hunt"]["area_m"].as_float(), Some(400.0));
    assert_eq!(doc["hunt"]["sensor"].as_str(), Some("soft"));
    // The planner keeps inside the hard fence with the guard's 2 s horizon to spare: 30 − 5 × (2 − 1).
    assert_eq!(doc["hunt"]["geofence_margin_m"].as_float(), Some(25.0));
    assert_eq!(doc["fly"]["fence_margin_m"].as_float(), Some(30.0));
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("foxhunt.toml");
    std::fs::write(&file, &toml_text).unwrap();
    let again = foxhunt().args(["fly", "--print-config", "--config"]).arg(&file).output().unwrap();
    assert!(again.status.success(), "{}", text(&again.stderr));
    assert_eq!(text(&again.stdout), toml_text);
}

#[test]
fn bad_settings_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let bad_file = dir.path().join("bad.toml");
    std::fs::write(&bad_file, "[fly]\nfence_margin = 3\n").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--radio".into(), "sim:tx=1,2".into()], "--mavlink"),
        (vec!["--mavlink".into(), "udpin:0.0.0.0:14550".into()], "radio"),
        (vec!["--mavlink".into(), "bogus:1".into(), "--radio".into(), "sim:tx=1,2".into()], "bogus"),
        (
            vec!["--mavlink".into(), "udpin:0.0.0.0:1".into(), "--radio".into(), "sim:tx=95,2".into()],
            "--radio tx",
        ),
        (
            vec![
                "--mavlink".into(),
                "udpin:0.0.0.0:1".into(),
                "--radio".into(),
                "sim:tx=1,2".into(),
                "--sensor".into(),
                "ib".into(),
            ],
            "--sensor ib",
        ),
        (vec!["--config".into(), bad_file.display().to_string()], "fence_margin"),
    ];
    // The live map: beyond loopback only with a token, a sound token, an address, a real basemap; all
    // refused at start-up, before the vehicle is contacted.
    let ok = ["--mavlink", "udpin:0.0.0.0:1", "--radio", "sim:tx=1,2"].map(String::from).to_vec();
    let with = |extra: &[&str]| [ok.clone(), extra.iter().map(|s| s.to_string()).collect()].concat();
    let mut cases = cases;
    cases.extend([
        (with(&["--dash", "0.0.0.0:8080"]), "needs a token"),
        (with(&["--dash", "0.0.0.0:8080", "--dash-token", "short"]), "--dash-token"),
        (with(&["--dash", "localhost"]), "--dash localhost"),
        (with(&["--basemap", "/nonexistent/field.mbtiles"]), "no such file"),
    ]);
    for (args, expect) in cases {
        let out = foxhunt().arg("fly").args(&args).arg("--print-config").output().unwrap();
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expect) && !stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    // A vehicle that never answers: a clear timeout naming the address.
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let address = format!("udpout:127.0.0.1:{}", silent.local_addr().unwrap().port());
    let out = fly(&address, &["--wait-s", "1"], dir.path());
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains(&address), "{stderr}");
}

#[test]
fn max_time_ends_an_unfinished_hunt_with_exit_code_2() {
    let Some(python) = python() else { return };
    let (_peer, port) = fake_ardupilot(&python, 2, "");
    let dir = tempfile::tempdir().unwrap();
    let out = fly(&format!("udpout:127.0.0.1:{port}"), &["--max-time-s", "4"], dir.path());
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(2), "{stdout}\n{}", text(&out.stderr));
    assert!(stdout.contains("not localized within") && stdout.contains("not a claim"), "{stdout}");
    let (details, _) = estimate_error_m(dir.path());
    assert_eq!((details["verdict"].as_str(), details["located"].as_bool()), (Some("capped"), Some(false)));
}

#[test]
fn sigterm_mid_hunt_sends_zero_velocity_then_lets_go() {
    let Some(python) = python() else { return };
    let (mut peer, port) = fake_ardupilot(&python, 2, "");
    let dir = tempfile::tempdir().unwrap();
    let tx = tx_lat_lon();
    let mut command = foxhunt();
    command
        .args(["fly", "--mavlink", &format!("udpout:127.0.0.1:{port}"), "--radio", &format!("sim:tx={tx}")])
        .args(["--dash", "127.0.0.1:0", "--journal"])
        .arg(dir.path());
    let mut flying = Peer::spawn(command, Stdio::inherit());
    // A few decisions in: it is moving.
    flying.wait_for("foxhunt is commanding");
    flying.wait_for(" d=");
    flying.wait_for(" d=");
    let pid = flying.child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let status = flying.child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{:?}", flying.drain());
    assert!(flying.drain().iter().any(|l| l.contains("interrupted")));
    // What the aircraft saw: moving setpoints, then only zero velocity (the 1 s shutdown hold), then
    // nothing: the process is gone. Read the fake's log until the hold has arrived.
    let deadline = Instant::now() + Duration::from_secs(5);
    let (speeds, zeros) = loop {
        let lines: Vec<Value> = peer.drain().iter().filter_map(|l| serde_json::from_str(l).ok()).collect();
        let speeds: Vec<f64> = lines
            .iter()
            .filter(|v| v["ev"] == "setpoint")
            .map(|s| s["vx"].as_f64().unwrap().hypot(s["vy"].as_f64().unwrap()))
            .collect();
        let last_moving = speeds.iter().rposition(|&v| v > 0.0).expect("it was moving");
        let zeros = speeds.len() - last_moving - 1;
        if zeros >= 5 || Instant::now() > deadline {
            break (speeds, zeros);
        }
        peer.next_line(Duration::from_millis(200));
    };
    assert!((5..=15).contains(&zeros), "{zeros} zero-velocity setpoints after the last move ({speeds:?})");
}

#[test]
fn a_radio_that_ends_stops_the_hunt_with_its_estimate_written() {
    let Some(python) = python() else { return };
    let (_peer, port) = fake_ardupilot(&python, 2, "");
    let dir = tempfile::tempdir().unwrap();
    // Two recordings of 2.5 s of receiver noise and no transmitter (cu8, one LSB of dither), paced
    // like dongles: then they end.
    let rate_hz = 48_000;
    let mut state = 1u32;
    let silence: Vec<u8> = (0..2 * rate_hz * 5 / 2)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            127 + (state >> 31) as u8
        })
        .collect();
    let (front, rear) = (dir.path().join("front.cu8"), dir.path().join("rear.cu8"));
    std::fs::write(&front, &silence).unwrap();
    std::fs::write(&rear, &silence).unwrap();
    let source = |p: &Path| format!("file:{}?rate_hz={rate_hz}&realtime=1", p.display());
    let out = foxhunt()
        .args(["fly", "--mavlink", &format!("udpout:127.0.0.1:{port}")])
        .args([
            "--front",
            &source(&front),
            "--rear",
            &source(&rear),
            "--on-done",
            "exit",
            "--dash",
            "127.0.0.1:0",
        ])
        .arg("--journal")
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(4), "{stdout}\n{}", text(&out.stderr));
    assert!(stdout.contains("radio channel failed") && stdout.contains("not a claim"), "{stdout}");
    // Noise is never an observation.
    assert!(stdout.contains("below SNR margin") && !stdout.contains(" d="), "{stdout}");
    let (details, _) = estimate_error_m(dir.path());
    assert_eq!(details["verdict"], "radio-failed");
}
