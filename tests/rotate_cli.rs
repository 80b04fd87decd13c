//! `foxhunt rotate` end to end, through the built binary: a calibration flight against `foxhunt
//! sim-vehicle` with a virtual transmitter whose antennas and channel offset are known, fitted back by
//! calibrate; a pilot takeover in the middle of the turn against the pymavlink ArduCopter; SIGTERM in
//! the middle of the turn; and the refusals (too close, too far for the SNR, not hovering, settings
//! that cannot give a rotation).

use std::path::Path;
use std::process::{Command, Output, Stdio};

use foxhunt_core::Ne;
use foxhunt_core::antenna::AntennaModel;
use foxhunt_vehicle::{LatLon, LocalFrame};
use serde_json::Value;

#[path = "../crates/vehicle/tests/support/mod.rs"]
mod support;

const HOME: LatLon = LatLon { lat_deg: 37.4275, lon_deg: -122.1697 };
/// Where the injected channel offset puts the virtual antennas' front − rear: far from the default
/// model's −0.15 dB, so that a fit that ignored the data would be caught.
const TRUE_OFFSET_DB: f64 = 2.5;

#[path = "support/peer.rs"]
mod peer;
use peer::Peer;

fn foxhunt() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foxhunt"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The point `north_m`, `east_m` from HOME.
fn from_home(north_m: f64, east_m: f64) -> LatLon {
    LocalFrame::new(HOME, Ne::default()).to_lat_lon(Ne::new(north_m, east_m))
}

/// `foxhunt sim-vehicle` hovering at HOME in GUIDED, and the address to fly it with.
fn sim_vehicle() -> (Peer, String) {
    let mut command = foxhunt();
    command
        .args(["sim-vehicle", "--listen", "udpin:127.0.0.1:0", "--airborne-m", "10", "--home"])
        .arg(HOME.to_string());
    let mut copter = Peer::spawn(command, Stdio::piped());
    let line = copter.wait_for("connect with");
    let address = line.split("connect with ").nth(1).and_then(|s| s.split(';').next()).expect("an address");
    (copter, address.to_string())
}

/// The virtual antennas' truth: the default model's pattern with the injected channel offset.
fn truth_model(dir: &Path) -> (AntennaModel, std::path::PathBuf) {
    let model = AntennaModel { offset_db: TRUE_OFFSET_DB, ..foxhunt_core::antenna::default_model() };
    let path = dir.join("truth.toml");
    std::fs::write(&path, model.to_toml_string()).unwrap();
    (model, path)
}

fn rotate(mavlink: &str, radio: &str, extra: &[&str], out: &Path) -> Command {
    let mut command = foxhunt();
    command.args(["rotate", "--mavlink", mavlink, "--radio", radio]).args(extra).arg("--out").arg(out);
    command
}

#[test]
fn a_rotation_recovers_the_virtual_antennas_pattern_and_offset() {
    let (_copter, address) = sim_vehicle();
    let dir = tempfile::tempdir().unwrap();
    let (truth, truth_path) = truth_model(dir.path());
    // 60 m north-east of the hover; fading of 0.5 dB per window, so the fit has a σ to estimate.
    let tx = from_home(45.0, 40.0);
    let out_dir = dir.path().join("run");
    let mut command = rotate(
        &address,
        &format!("sim:tx={tx}&sd_db=0.5"),
        &["--sim-antenna-model", &truth_path.display().to_string()],
        &out_dir,
    );
    // Fast: 45 deg/s with 0.1 s windows is 80 samples a turn; 6 s still are 60 windows, 30 ticks.
    command.args(["--yaw-rate-deg-s", "45", "--window-s", "0.1", "--still-s", "6", "--tick-s", "0.2"]);
    let out: Output = command.output().expect("runs foxhunt rotate");
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "exit {:?}\n{stdout}\n{stderr}", out.status.code());
    println!("{stdout}");
    assert!(stdout.contains("GUIDED: foxhunt is commanding") && stdout.contains("turned 7"), "{stdout}");

    // The fitted model against the virtual antennas'.
    let model_text = std::fs::read_to_string(out_dir.join("antenna-model.toml")).unwrap();
    let fitted = AntennaModel::from_toml_str(&model_text).unwrap();
    let errors = [
        ("offset", fitted.offset_db - truth.offset_db, 0.5),
        ("m(0°)", fitted.mean_db(0.0) - truth.mean_db(0.0), 1.0),
        ("m(180°)", fitted.mean_db(180.0) - truth.mean_db(180.0), 1.0),
    ];
    for (what, error_db, limit_db) in errors {
        println!("{what}: fitted − true = {error_db:+.3} dB");
        assert!(error_db.abs() < limit_db, "{what} off by {error_db:+.2} dB\n{stdout}");
    }
    assert!(out_dir.join("polar.png").metadata().unwrap().len() > 10_000);

    // The noise: every window's fading is drawn independently, so the lag-1 autocorrelation is about 0
    // (sd 1/√60 = 0.13); a figure that forgot to remove the mean (d ≈ 10 dB, sd 0.5) would be near 1.
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("rotation.json")).unwrap()).unwrap();
    let still = &report["still"];
    assert_eq!((still["windows"].as_u64(), still["windows_per_tick"].as_u64()), (Some(60), Some(2)));
    let per_window = still["per_window"]["lag1_autocorrelation"].as_f64().unwrap();
    let per_tick = still["per_tick"]["lag1_autocorrelation"].as_f64().unwrap();
    println!("lag-1 autocorrelation: {per_window:+.3} per window, {per_tick:+.3} per tick");
    assert!(per_window.abs() < 0.5 && per_tick.abs() <= 1.0, "{still}");
    let sd_db = still["per_window"]["sd_db"].as_f64().unwrap();
    assert!((sd_db - 0.5).abs() < 0.2, "the fading's 0.5 dB: {sd_db}");
    // The model file carries the figure too, as a comment every reader skips.
    assert!(model_text.contains(&format!("lag-1 autocorrelation {per_tick:+.3}")), "{model_text}");
    assert!(stdout.contains(&format!("noise lag-1 autocorrelation {per_tick:+.2}")), "{stdout}");

    // The CSV reads back through `foxhunt calibrate` itself, paired at the same instants.
    let csv = out_dir.join("rotation.csv");
    let again = foxhunt().arg("calibrate").arg(&csv).args(["--format", "json"]).output().unwrap();
    assert!(again.status.success(), "{}", text(&again.stderr));
    let fit: Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(fit["rotations"][0]["pairing"], "same_instants");
    assert_eq!(fit["rotations"][0]["pairs"].as_u64(), report["samples"].as_u64());
    assert!((fit["model"]["offset_db"].as_f64().unwrap() - fitted.offset_db).abs() < 1e-9);
}

#[test]
fn a_pilot_takeover_mid_turn_stops_the_commands_and_ends_the_rotation() {
    let Some(python) = support::python() else { return };
    let mut command = Command::new(&python);
    command
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/vehicle/tests/py/fake_ardupilot.py"))
        .args(["--connect", "udpin:127.0.0.1:0", "--duration", "120", "--home"])
        .arg(format!("{},{}", HOME.lat_deg, HOME.lon_deg));
    let mut copter = Peer::spawn(command, Stdio::piped());
    let ready: Value = serde_json::from_str(&copter.wait_for("\"ready\"")).unwrap();
    let port = ready["port"].as_u64().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let tx = from_home(50.0, 0.0);
    let mut command = rotate(&format!("udpout:127.0.0.1:{port}"), &format!("sim:tx={tx}"), &[], dir.path());
    command.args(["--yaw-rate-deg-s", "30", "--window-s", "0.1", "--still-s", "1.6", "--tick-s", "0.2"]);
    let mut flying = Peer::spawn(command, Stdio::piped());
    flying.wait_for("turning 2 turns");
    flying.wait_for("90°");
    // The pilot's ground station switches to LOITER (custom mode 5), as the pilot's mode switch would.
    let switch = Command::new(&python)
        .env("MAVLINK20", "1")
        .args([
            "-c",
            "import sys\nfrom pymavlink import mavutil\n\
             c = mavutil.mavlink_connection('udpout:127.0.0.1:' + sys.argv[1], source_system=255, \
             source_component=190)\n\
             c.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, \
             mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5, 0, 0, 0, 0, 0)\n",
            &port.to_string(),
        ])
        .status()
        .unwrap();
    assert!(switch.success());
    let (status, stdout, stderr) = flying.finish();
    assert_eq!(status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(stdout.contains("pilot took over (LOITER): foxhunt stopped commanding"), "{stdout}");
    assert!(
        stderr.contains("the pilot took over (LOITER)") && stderr.contains("into the 720° turn"),
        "{stderr}"
    );
    assert!(!dir.path().join("rotation.csv").exists(), "a broken turn is not a rotation");

    // What the aircraft received: the turn (zero velocity, 30 deg/s), and after the switch nothing
    // but what was already on its way: no zero-velocity hold, no more turning.
    let log: Vec<Value> = copter.drain().iter().filter_map(|l| serde_json::from_str(l).ok()).collect();
    let switched = log.iter().find(|v| v["ev"] == "mode" && v["mode"] == "LOITER").expect("LOITER");
    let t_switch = switched["t"].as_f64().unwrap();
    let setpoints: Vec<&Value> = log.iter().filter(|v| v["ev"] == "setpoint").collect();
    let turn_rad_s = 30f64.to_radians();
    let turning = |s: &Value| (s["yaw_rate"].as_f64().unwrap() - turn_rad_s).abs() < 1e-4;
    let before = setpoints.iter().filter(|s| s["t"].as_f64().unwrap() < t_switch && turning(s)).count();
    assert!(before > 20, "{before} turn setpoints before the switch");
    let after: Vec<&&Value> = setpoints.iter().filter(|s| s["t"].as_f64().unwrap() > t_switch).collect();
    for s in &after {
        assert!(turning(s) && s["vx"] == 0.0 && s["vy"] == 0.0, "after the switch: {s}");
    }
    // Under a second of them (the next heartbeat carries the mode), never the seconds a turn has left.
    assert!(after.len() < 30, "{} setpoints after the switch", after.len());
}

/// A pymavlink ArduCopter in GUIDED that flies north at 2 m/s whatever it is told: position and
/// attitude at 10 Hz, a heartbeat a second.
const DRIFTING_COPTER: &str = "\
import math, os, sys, time
from pymavlink import mavutil
m = mavutil.mavlink
c = mavutil.mavlink_connection('udpin:127.0.0.1:0', source_system=1, source_component=1)
print('{\"ready\": %d}' % c.port.getsockname()[1], flush=True)
lat0, lon0 = (float(v) for v in sys.argv[1].split(','))
start, next_hb, next_fix = time.monotonic(), 0.0, 0.0
while time.monotonic() - start < 60:
    t = time.monotonic() - start
    while c.recv_msg() is not None:
        pass
    if t >= next_hb:
        c.mav.heartbeat_send(m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_ARDUPILOTMEGA,
                             m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_SAFETY_ARMED, 4,
                             m.MAV_STATE_ACTIVE)
        next_hb += 1.0
    if t >= next_fix:
        lat = lat0 + math.degrees(2.0 * t / 6378137.0)
        c.mav.global_position_int_send(int(t * 1000), int(lat * 1e7), int(lon0 * 1e7), 40000, 10000,
                                       200, 0, 0, 0)
        c.mav.attitude_send(int(t * 1000), 0, 0, 0, 0, 0, 0)
        next_fix += 0.1
    time.sleep(0.01)
";

#[test]
fn an_aircraft_that_is_not_hovering_is_refused_before_it_turns() {
    let Some(python) = support::python() else { return };
    let mut command = Command::new(&python);
    command
        .env("MAVLINK20", "1")
        .args(["-c", DRIFTING_COPTER])
        .arg(format!("{},{}", HOME.lat_deg, HOME.lon_deg));
    let mut copter = Peer::spawn(command, Stdio::piped());
    let ready: Value = serde_json::from_str(&copter.wait_for("\"ready\"")).unwrap();
    let port = ready["ready"].as_u64().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let tx = from_home(0.0, 60.0);
    let out = rotate(&format!("udpout:127.0.0.1:{port}"), &format!("sim:tx={tx}"), &[], dir.path())
        .output()
        .unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(stderr.contains("not hovering: the aircraft moved at 2.0 m/s"), "{stderr}");
    assert!(!stdout.contains("holding still") && !stdout.contains("turning"), "{stdout}");
}

#[test]
fn sigterm_mid_turn_sends_zero_velocity_then_lets_go_and_writes_nothing() {
    let (_copter, address) = sim_vehicle();
    let dir = tempfile::tempdir().unwrap();
    let tx = from_home(0.0, 60.0);
    let mut command = rotate(&address, &format!("sim:tx={tx}"), &[], dir.path());
    command.args(["--yaw-rate-deg-s", "30", "--window-s", "0.1", "--still-s", "1.6", "--tick-s", "0.2"]);
    let mut flying = Peer::spawn(command, Stdio::piped());
    flying.wait_for("90°");
    let pid = flying.child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let (status, stdout, stderr) = flying.finish();
    assert_eq!(status.code(), Some(130), "{stdout}\n{stderr}");
    assert!(stdout.contains("interrupted: zero velocity, then foxhunt lets go"), "{stdout}");
    assert!(stdout.contains("shutting down: zero velocity, then silence"), "{stdout}");
    assert!(stdout.contains("rotation interrupted: nothing written"), "{stdout}");
    assert!(!dir.path().join("rotation.csv").exists());
}

#[test]
fn too_close_or_too_faint_is_refused_and_bad_settings_before_anything_flies() {
    // Settings: refused before the vehicle is contacted (this address answers nothing).
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let nowhere = format!("udpout:127.0.0.1:{}", silent.local_addr().unwrap().port());
    let dir = tempfile::tempdir().unwrap();
    let sim = "sim:tx=37.428,-122.169";
    let cases: [(&[&str], &str); 8] = [
        (&["--yaw-rate-deg-s", "60", "--window-s", "1"], "6.0 windows a turn, fewer than the 12"),
        (&["--turns", "0.5"], "--turns 0.5"),
        (&["--yaw-rate-deg-s", "0"], "--yaw-rate-deg-s 0"),
        (&["--tick-s", "0.3"], "--tick-s 0.3: expected a whole number of --window-s 0.25"),
        (&["--still-s", "3"], "at least 8 ticks"),
        (&["--inflate-to-mu", "0.7"], "--inflate-to-mu 0.7"),
        (&["--tx", "95,0"], "--tx"),
        (&["--sim-antenna-model", "/nonexistent/model.toml"], "--sim-antenna-model /nonexistent"),
    ];
    for (extra, expect) in cases {
        let out = rotate(&nowhere, sim, extra, &dir.path().join("run")).output().unwrap();
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{extra:?}: {stderr}");
        assert!(stderr.contains(expect) && !stderr.contains("panicked"), "{extra:?}: {stderr}");
    }
    let out = foxhunt()
        .args(["rotate", "--mavlink", &nowhere, "--front", "sim:front", "--rear", "sim:rear"])
        .arg("--out")
        .arg(dir.path().join("run"))
        .output()
        .unwrap();
    assert!(text(&out.stderr).contains("--tx LAT,LON"), "{}", text(&out.stderr));

    let (_copter, address) = sim_vehicle();
    // 10 m away: refused at the first fix, before foxhunt commands anything.
    let near = from_home(6.0, 8.0);
    let out = rotate(&address, &format!("sim:tx={near}"), &[], &dir.path().join("near")).output().unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("10.0 m from the transmitter") && stderr.contains("closer than 20 m"),
        "{stderr}"
    );
    assert!(!stdout.contains("foxhunt is commanding"), "{stdout}");
    // A transmitter 40 dB under the noise: the still part hears nothing and the turn never starts.
    let faint = from_home(60.0, 0.0);
    let out = rotate(
        &address,
        &format!("sim:tx={faint}&snr_db=-40"),
        &["--window-s", "0.1", "--still-s", "1.6", "--tick-s", "0.2"],
        &dir.path().join("faint"),
    )
    .output()
    .unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("in only 0 of 16 still windows") && stderr.contains("too far for the SNR"),
        "{stderr}"
    );
    assert!(!stdout.contains("turning"), "{stdout}");
}
