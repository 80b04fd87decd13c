//! foxhunt's own link and streamer against foxhunt's own simulated copter, over real UDP on
//! 127.0.0.1: the pairing `foxhunt demo` runs.

use std::time::{Duration, Instant};

use foxhunt_core::{Action, Geofence, Ne};
use foxhunt_vehicle::copter::{Endpoint, SimVehicle, SimVehicleConfig, Wind};
use foxhunt_vehicle::{
    FenceConfig, FenceGuard, LatLon, Link, LinkOptions, LocalFrame, Plan, RadioState, Streamer,
    StreamerConfig,
};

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

/// The fence holds with 5 m/s of gusting wind pushing outward, over real MAVLink: the copter starts
/// 25 m inside the fence's east edge with the wind blowing east, and the hunt asks for 5 m/s east,
/// straight at the fence, for 12 s. Every setpoint that went out must obey the 2 s rule against the
/// fix it was fenced against (from inside, 2 s of it stays inside; from outside, it heads back in),
/// and the copter's true position may go only a little beyond the fence.
#[test]
fn the_fence_holds_with_5_mps_of_wind_pushing_outward() {
    const AREA_M: f64 = 200.0;
    const FLY_S: f64 = 12.0;
    let mut config = SimVehicleConfig::new(Endpoint::parse("udpin:127.0.0.1:0").unwrap(), home());
    config.start_alt_m = 10.0;
    // From the west, so blowing east; gusts of 1 m/s (a fifth of the steady speed) lasting ~3 s.
    config.model.wind = Wind::new(5.0, 270.0);
    config.seed = 5;
    let copter = SimVehicle::spawn(config).unwrap();
    let link = Link::open(&copter.peer_address(), LinkOptions::default()).unwrap();
    link.wait_for_vehicle(Duration::from_secs(5)).unwrap();
    let first = link.wait_for_position(Duration::from_secs(5)).unwrap();
    let start = Ne::new(AREA_M / 2.0, AREA_M - 5.0);
    let frame = LocalFrame::new(first.lat_lon, start);
    let area = Geofence::new(Ne::new(0.0, 0.0), Ne::new(AREA_M, AREA_M));
    let fence = FenceGuard::new(area, &FenceConfig::default()).unwrap().fence();
    assert!((fence.north_east.east_m - start.east_m - 25.0).abs() < 1e-9);
    // The copter's own frame has home at its origin; the truth goes through WGS84 into the area's.
    let copter_frame = LocalFrame::new(home(), Ne::default());
    let truth = || frame.to_ne(copter_frame.to_lat_lon(copter.status().state.pos_ne));

    let streamer = Streamer::start(&link, frame, area, &StreamerConfig::default()).unwrap();
    let sent = streamer.subscribe_sent();
    let at_the_fence = Action { velocity_mps: Ne::new(0.0, 5.0), yaw_rate_deg_s: 0.0 };
    let begin = Instant::now();
    let mut next_decision = begin;
    let (mut checked, mut clipped, mut from_outside) = (0u32, 0u32, 0u32);
    let (mut worst_m, mut closest_m) = (f64::NEG_INFINITY, f64::INFINITY);
    while begin.elapsed() < Duration::from_secs_f64(FLY_S) {
        // The hunt's decision, once a second, as the fly loop makes it.
        if Instant::now() >= next_decision {
            streamer.update(RadioState::Observation, Plan::Command(at_the_fence));
            next_decision += Duration::from_secs(1);
        }
        let Ok(s) = sent.recv_timeout(next_decision.saturating_duration_since(Instant::now())) else {
            continue;
        };
        let east_of_fence_m = truth().east_m - fence.north_east.east_m;
        worst_m = worst_m.max(east_of_fence_m);
        closest_m = closest_m.min(-east_of_fence_m);
        let (_, pos) = s.fix.expect("every setpoint is fenced against a fix");
        let v = s.action.velocity_mps;
        assert!(!s.keepalive, "no keepalive for ArduPilot");
        if fence.contains(pos) {
            assert!(fence.contains(pos + v * 2.0), "{pos:?} + 2 s × {v:?} leaves the fence");
            clipped += u32::from(v.east_m < 5.0 - 1e-9);
        } else {
            let nearest = Ne::new(
                pos.north_m.clamp(fence.south_west.north_m, fence.north_east.north_m),
                fence.north_east.east_m,
            );
            assert!(v.dot(nearest - pos) > 0.0, "outside at {pos:?}, sent {v:?}");
            from_outside += 1;
        }
        checked += 1;
    }
    streamer.shutdown();
    println!(
        "5 m/s wind outward: {checked} setpoints checked, {clipped} clipped, {from_outside} from outside; \
         the copter came within {:.2} m of the fence and went at most {:.2} m beyond it",
        closest_m.max(0.0),
        worst_m.max(0.0)
    );
    assert!(checked as f64 >= 8.0 * (FLY_S - 1.0), "only {checked} setpoints in {FLY_S} s");
    assert!(clipped as f64 >= 5.0 * (FLY_S - 6.0), "the fence was not reached: {clipped} clipped");
    assert!(closest_m < 1.0, "the copter stayed {closest_m:.2} m inside: the test proves nothing");
    assert!(worst_m < 2.0, "the copter went {worst_m:.2} m beyond the fence");
}
