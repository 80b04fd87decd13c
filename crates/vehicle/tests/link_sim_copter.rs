//! foxhunt's own link and streamer against foxhunt's own simulated copter, over real UDP on
//! 127.0.0.1: the pairing `foxhunt demo` runs.

use std::time::{Duration, Instant};

use foxhunt_core::{Action, Geofence, Ne};
use foxhunt_vehicle::copter::{Endpoint, SimVehicle, SimVehicleConfig};
use foxhunt_vehicle::{LatLon, Link, LinkOptions, LocalFrame, Plan, RadioState, Streamer, StreamerConfig};

fn home() -> LatLon {
    LatLon::new("home", 37.4275, -122.1697).unwrap()
}

fn airborne_copter() -> SimVehicle {
    let mut config = SimVehicleConfig::new(Endpoint::parse("udpin:127.0.0.1:0").unwrap(), home());
    config.start_alt_m = 10.0;
    SimVehicle::spawn(config).unwrap()
}

/// The sim copter answers in the version it last heard, as many peers do: a link that spoke
/// MAVLink 1 first would keep the whole session in 1. `ProtocolVersion::Auto` speaks 2 first, and
/// the session stays in 2.
#[test]
fn a_session_with_the_sim_copter_runs_in_mavlink2() {
    let copter = airborne_copter();
    let link = Link::open(&copter.peer_address(), LinkOptions::default()).unwrap();
    let vehicle = link.wait_for_vehicle(Duration::from_secs(5)).unwrap();
    assert_eq!(vehicle.mavlink_version, 2);
    let fix = link.wait_for_position(Duration::from_secs(5)).unwrap();
    let frame = LocalFrame::new(fix.lat_lon, Ne::new(100.0, 100.0));
    let area = Geofence::new(Ne::new(0.0, 0.0), Ne::new(200.0, 200.0));
    let streamer = Streamer::start(&link, frame, area, &StreamerConfig::default()).unwrap();
    let north = Action { velocity_mps: Ne::new(2.0, 0.0), yaw_rate_deg_s: 0.0 };
    streamer.update(RadioState::Observation, Plan::Command(north));
    // Until the copter has flown a couple of metres on our setpoints (or a generous deadline).
    let deadline = Instant::now() + Duration::from_secs(6);
    while copter.status().state.pos_ne.north_m < 2.0 && Instant::now() < deadline {
        link.next_event(Duration::from_millis(100));
    }
    let moved_m = copter.status().state.pos_ne.north_m;
    assert!(moved_m >= 2.0, "the copter flew {moved_m:.2} m north on our setpoints");
    let stats = link.snapshot().stats;
    println!("against the sim copter: {stats:?}, sending MAVLink {}", link.version_out());
    assert_eq!(link.version_out(), 2);
    assert_eq!(stats.vehicle_v1, 0, "the copter fell back to MAVLink 1: {stats:?}");
    assert!(stats.vehicle_v2 > 20 && streamer.sent() >= 5, "{stats:?}, {} setpoints", streamer.sent());
    streamer.shutdown();
}
