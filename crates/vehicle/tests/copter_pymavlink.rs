//! pymavlink (an independent MAVLink implementation, and what MAVProxy is built on) flies the
//! simulated copter over UDP, in MAVLink 2 and in MAVLink 1: heartbeat, LOITER by SET_MODE, GUIDED
//! by COMMAND_LONG, velocity setpoints, LOITER again. The script is tests/py/copter_client.py.

use std::path::Path;
use std::process::Command;

use foxhunt_core::Ne;
use foxhunt_vehicle::copter::{Endpoint, SimVehicle, SimVehicleConfig};
use foxhunt_vehicle::mode::arducopter;
use foxhunt_vehicle::{LatLon, LocalFrame};
use serde_json::Value;

mod support;

use support::python;

fn home() -> LatLon {
    LatLon::new("home", 37.4275, -122.1697).unwrap()
}

/// One sample of the copter's position as the client saw it: client time, local position, phase.
struct Sample {
    t_s: f64,
    pos: Ne,
    speed_mps: f64,
    phase: String,
}

fn fly(mavlink20: bool) {
    let Some(python) = python() else { return };
    let mut config = SimVehicleConfig::new(Endpoint::parse("udpin:127.0.0.1:0").unwrap(), home());
    config.start_alt_m = 10.0;
    let copter = SimVehicle::spawn(config).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/copter_client.py");
    let mut cmd = Command::new(python);
    cmd.arg(script).arg(copter.peer_address()).args(["--vn", "2", "--ve", "1", "--seconds", "3"]);
    cmd.env_remove("MAVLINK20");
    if mavlink20 {
        cmd.env("MAVLINK20", "1");
    }
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "client failed: {stderr}");
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {stderr}"));

    // Every frame it heard was in the version it speaks: the copter answered in kind.
    let (protocol, magic) = if mavlink20 { ("2.0", 253) } else { ("1.0", 254) };
    assert_eq!(report["wire_protocol"], protocol);
    assert_eq!(report["magics"], serde_json::json!([magic]));

    // Modes, from the heartbeats: GUIDED (start), LOITER (SET_MODE), GUIDED (COMMAND_LONG), LOITER.
    let mut modes: Vec<u64> =
        report["heartbeats"].as_array().unwrap().iter().map(|h| h[1].as_u64().unwrap()).collect();
    modes.dedup();
    let want =
        [arducopter::GUIDED, arducopter::LOITER, arducopter::GUIDED, arducopter::LOITER].map(u64::from);
    assert_eq!(modes, want, "mode sequence");
    let set_mode_acks: Vec<&Value> =
        report["acks"].as_array().unwrap().iter().filter(|a| a[0] == 176).collect();
    assert_eq!(set_mode_acks.len(), 3, "{:?}", report["acks"]);
    assert!(set_mode_acks.iter().all(|a| a[1] == 0), "all MAV_RESULT_ACCEPTED: {set_mode_acks:?}");

    let frame = LocalFrame::new(home(), Ne::default());
    let samples: Vec<Sample> = report["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let lat_lon = LatLon::from_e7(
                "GLOBAL_POSITION_INT",
                p[1].as_i64().unwrap() as i32,
                p[2].as_i64().unwrap() as i32,
            )
            .unwrap();
            let (vx, vy) = (p[4].as_f64().unwrap() / 100.0, p[5].as_f64().unwrap() / 100.0);
            assert_eq!(p[3].as_i64().unwrap(), 10_000, "holds 10 m");
            Sample {
                t_s: p[0].as_f64().unwrap(),
                pos: frame.to_ne(lat_lon),
                speed_mps: vx.hypot(vy),
                phase: p[6].as_str().unwrap().to_string(),
            }
        })
        .collect();
    let phase = |name: &str| samples.iter().filter(|s| s.phase == name).collect::<Vec<_>>();
    let guided = phase("guided");
    let loiter = phase("loiter");
    assert!(
        guided.len() >= 20 && loiter.len() >= 15,
        "10 Hz: {} guided, {} loiter",
        guided.len(),
        loiter.len()
    );

    // GUIDED: it moved along (2, 1) m/s for about the time it was commanded, less the 3 m/s² ramp.
    let (first, last) = (guided[0], guided[guided.len() - 1]);
    let moved = last.pos - first.pos;
    let commanded = Ne::new(2.0, 1.0);
    let expected_m = commanded.norm_m() * (last.t_s - first.t_s) - commanded.norm_m().powi(2) / 6.0;
    assert!(
        (moved.norm_m() - expected_m).abs() < 0.25 * expected_m,
        "moved {moved:?} ({:.2} m) in {:.2} s, expected about {expected_m:.2} m",
        moved.norm_m(),
        last.t_s - first.t_s
    );
    let off_course_deg =
        (Ne::default().bearing_deg_to(moved) - Ne::default().bearing_deg_to(commanded)).abs();
    assert!(off_course_deg < 3.0, "direction {moved:?}");
    assert!((last.speed_mps - commanded.norm_m()).abs() < 0.05, "at speed: {}", last.speed_mps);

    // LOITER: setpoints still came, but it braked (about v²/2a = 0.8 m) and held.
    let end = loiter[loiter.len() - 1];
    assert!(end.speed_mps < 0.05, "stopped: {} m/s", end.speed_mps);
    let overrun = end.pos - last.pos;
    assert!(overrun.norm_m() < 2.0 && overrun.dot(commanded) > 0.0, "braking distance {overrun:?}");
    let held = loiter.iter().filter(|s| s.t_s > end.t_s - 0.8).map(|s| s.pos.distance_m(end.pos));
    assert!(held.fold(0.0, f64::max) < 0.05, "holding");

    // What pymavlink saw is where the copter is (no GPS noise configured).
    let truth = copter.status();
    assert!(truth.state.pos_ne.distance_m(end.pos) < 0.1, "{:?} vs {:?}", truth.state.pos_ne, end.pos);
    assert_eq!(truth.mode.custom_mode, arducopter::LOITER);
    let sent = report["setpoints_sent"].as_u64().unwrap();
    assert!(sent >= 20, "setpoints sent: {sent}");
    copter.shutdown().unwrap();
}

#[test]
fn pymavlink_flies_it_in_mavlink2() {
    fly(true);
}

#[test]
fn pymavlink_flies_it_in_mavlink1() {
    fly(false);
}
